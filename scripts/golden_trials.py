"""Pin the reproduction's numbers: the first trials of every shipped spec config, as a digest.

``python scripts/golden_trials.py write`` records, for the first two trials of every config of
the Blackjack and n-Chain specs (60 and 30 episodes), each trial's per-episode returns as a
SHA-256 digest and a sum; ``check`` recomputes them and fails on any difference. The digests in
``tests/data/golden_trials.json`` were written before the registry redesign, so the test that
runs ``check`` shows a refactor left the results under ``docs/results/`` as they were: same seeds,
same trials, bit for bit. The four ``booster-geql-*`` Blackjack entries were rewritten, on
purpose, when geql's defaults gained the frozen target and again when they gained the
L2-penalized leaves (the paper-preset entries did not move).
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import numpy as np

from geql.experiments.runner import RunPlan
from geql.experiments.specs import load_spec
from geql.experiments.trials import run_trial

GOLDEN = Path(__file__).resolve().parent.parent / "tests" / "data" / "golden_trials.json"
EPISODES = {"blackjack": 60, "nchain": 30}
TRIALS = 2


def digests() -> dict[str, str]:
    """``"<spec>/<config>/<trial>" -> "<sha256 of the returns> <sum>"``."""
    out = {}
    for name, episodes in EPISODES.items():
        plan = RunPlan(load_spec(name), "quick", TRIALS, episodes)
        for job in plan.jobs():
            returns = np.asarray(run_trial(job)["return"], dtype=np.float64)
            digest = hashlib.sha256(returns.tobytes()).hexdigest()[:16]
            out[f"{name}/{job.config}/{job.trial}"] = f"{digest} {returns.sum():.6f}"
    return out


def main(argv: list[str]) -> int:
    if argv[1:] == ["write"]:
        GOLDEN.write_text(json.dumps(digests(), indent=1, sort_keys=True) + "\n")
        return 0
    if argv[1:] == ["check"]:
        expected, actual = json.loads(GOLDEN.read_text()), digests()
        changed = sorted(k for k in expected if actual.get(k) != expected[k])
        for key in changed:
            print(f"changed: {key}: {expected[key]} -> {actual.get(key)}")
        return 1 if changed or set(actual) != set(expected) else 0
    print("usage: golden_trials.py write|check", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main(sys.argv))
