"""The documentation site builds with `mkdocs build --strict`: a broken link, anchor, include or
API reference fails it."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
WHY = "the docs extra is not installed: pip install -e '.[docs]'"


def test_the_docs_site_builds_strictly(tmp_path) -> None:
    for module in ("mkdocs", "material", "mkdocstrings_handlers.python"):
        if os.environ.get("CI"):  # CI installs the extra: a skip there would hide a broken site
            __import__(module)
        else:
            pytest.importorskip(module, reason=WHY)
    env = dict(os.environ, NO_MKDOCS_2_WARNING="1")
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT / "src"), env.get("PYTHONPATH")]))
    done = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(tmp_path / "site")],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    assert (tmp_path / "site" / "index.html").exists()
    assert (tmp_path / "site" / "api" / "geql" / "index.html").exists()


def test_the_preset_guide_names_every_registered_preset_and_no_other() -> None:
    """docs/guide/presets.md against the registry, the one list: the decision table names the
    public presets, the "Earlier defaults" table the archived ones, each exactly."""
    import re

    from geql import registry

    text = (ROOT / "docs" / "guide" / "presets.md").read_text()

    def first_column(header: str) -> set[str]:
        table = text.split(header, 1)[1].split("\n\n", 1)[0]
        return set(re.findall(r"^\| `([a-z0-9-]+)`", table, re.M))

    assert first_column("| preset | use it when |") == set(registry.names("preset"))
    earlier = text.split("\n## Earlier defaults\n", 1)[1]
    assert first_column("| archived preset |") == set(registry.archived("preset"))
    assert "| archived preset |" in earlier
