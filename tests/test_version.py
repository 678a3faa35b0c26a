"""The version is written once (``geql.__version__``) and ``geql --version`` prints it."""

from __future__ import annotations

import ast
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import geql
from geql.cli import main

ROOT = Path(__file__).resolve().parents[1]


def test_geql_version_prints_the_package_version(capsys) -> None:
    assert main(["--version"]) == 0
    assert capsys.readouterr().out == f"geql {geql.__version__}\n"
    assert geql.__version__ == "0.2.0"


def test_python_m_geql_version_is_one_line() -> None:
    done = subprocess.run(
        [sys.executable, "-m", "geql", "--version"], capture_output=True, text=True, check=True
    )
    assert done.stdout == f"geql {geql.__version__}\n" and not done.stderr


def test_pyproject_reads_the_version_from_the_package() -> None:
    """One source of truth: pyproject.toml's version is setuptools' dynamic ``geql.__version__``."""
    pyproject = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert "version" not in pyproject["project"], "write the version in src/geql/__init__.py"
    assert pyproject["project"]["dynamic"] == ["version"]
    assert pyproject["tool"]["setuptools"]["dynamic"]["version"] == {"attr": "geql.__version__"}
    # setuptools finds the attribute without importing geql only if it is a plain string
    # assignment at the module's top level.
    module = ast.parse((ROOT / "src" / "geql" / "__init__.py").read_text())
    written = [
        node.value.value
        for node in module.body
        if isinstance(node, ast.Assign)
        and [getattr(t, "id", None) for t in node.targets] == ["__version__"]
        and isinstance(node.value, ast.Constant)
    ]
    assert written == [geql.__version__]
    assert re.fullmatch(r"\d+\.\d+\.\d+", geql.__version__)
