"""The reproduction's numbers do not move under refactoring: the first trials of every shipped
spec config match digests recorded before the registry redesign (``scripts/golden_trials.py``)."""

from __future__ import annotations

import runpy
from pathlib import Path


def test_first_trials_of_every_spec_config_match_the_recorded_digests(capsys) -> None:
    script = Path(__file__).resolve().parent.parent / "scripts" / "golden_trials.py"
    golden = runpy.run_path(str(script), run_name="golden_trials")
    code = golden["main"](["golden_trials.py", "check"])
    assert code == 0, capsys.readouterr().out
