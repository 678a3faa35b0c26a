"""The declared defaults of every registered component are pinned.

A results identity (the spec hash) leaves out the parameters at their declared defaults, so
that a new parameter whose default keeps the old behaviour does not refuse every stored result.
The price is that a declared default must never change silently: this test fails when one does.
Adding a parameter: add it to the snapshot (``python tests/test_declared_defaults.py``). Changing
a default: also bump ``RESULTS_FORMAT`` in ``geql/experiments/specs.py``, so old results are
refused, and rewrite the snapshot.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

from geql import registry
from geql.config import defaults
from geql.experiments.specs import RESULTS_FORMAT

SNAPSHOT = Path(__file__).parent / "data" / "declared_defaults.json"
KINDS = ("featurizer", "agent", "approximator", "explorer")


def declared() -> dict[str, Any]:
    """``kind/name`` -> every parameter's declared default, as JSON stores it."""
    table = {}
    for kind in KINDS:
        for name in registry.names(kind):
            cls = registry.get(kind, name).params_class()
            if cls is not None:
                table[f"{kind}/{name}"] = json.loads(json.dumps(defaults(cls), default=str))
    return table


def test_declared_defaults_are_pinned() -> None:
    pinned = json.loads(SNAPSHOT.read_text())
    now = declared()
    changed = sorted(
        f"{component}.{param}"
        for component, params in pinned["defaults"].items()
        for param, value in params.items()
        if component in now and param in now[component] and now[component][param] != value
    )
    assert not changed or pinned["results_format"] != RESULTS_FORMAT, (
        f"declared defaults changed: {changed}; bump RESULTS_FORMAT and rewrite the snapshot"
    )
    assert now == pinned["defaults"], (
        "the registered parameters differ from tests/data/declared_defaults.json; a new "
        "parameter's default must keep the old behaviour: rewrite the snapshot with "
        "`python tests/test_declared_defaults.py`"
    )


if __name__ == "__main__":
    text = json.dumps({"results_format": RESULTS_FORMAT, "defaults": declared()}, indent=1)
    SNAPSHOT.write_text(text + "\n")
    print(f"wrote {SNAPSHOT}", file=sys.stderr)
