"""Pin the reproduction's numbers: the first trials of every shipped spec config, as a digest.

``python scripts/golden_trials.py write`` records, for the first two trials of every config of
the Blackjack and n-Chain specs (60 and 30 episodes), each trial's per-episode returns as a
SHA-256 digest and a sum; ``check`` recomputes them and fails on any difference. The digests in
``tests/data/golden_trials.json`` were written before the registry redesign, so the test that
runs ``check`` shows a refactor left the results under ``docs/results/`` as they were: same seeds,
same trials, bit for bit. The four ``booster-geql-*`` Blackjack entries were rewritten, on
purpose, when geql's defaults gained the frozen target and again when they gained the
L2-penalized leaves (the paper-preset entries did not move).

``write --visual`` / ``check --visual`` do the same for Visual Hill Climbing
(``tests/data/golden_visual_trials.json``), outside the tests: see :func:`visual_digests`.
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
GOLDEN_VISUAL = GOLDEN.with_name("golden_visual_trials.json")
VISUAL_SPEC = "hill-climbing"
VISUAL_EPISODES = 10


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


def visual_digests() -> dict[str, str]:
    """The same for Visual Hill Climbing: its shared visual system, then one trial per config.

    Ten episodes of the first trial of each config, on the visual system the spec's seed fits
    (the bytes' SHA-256 is the first entry). Not run by the tests: these trials go through the
    renderer, ORB and k-means, whose last bits can differ across installs and processors (see
    geql.experiments.provenance), so the digests are a check for a change of the code on one
    machine, made before and after it.
    """
    import tempfile

    from geql.experiments.shared import VISUAL_SYSTEM, prepare_shared
    from geql.experiments.store import ResultStore

    spec = load_spec(VISUAL_SPEC)
    out = {}
    with tempfile.TemporaryDirectory() as folder:
        store = ResultStore(Path(folder) / VISUAL_SPEC)
        store.run_dir.mkdir()
        shared = prepare_shared(spec, store)
        out[f"{VISUAL_SPEC}/{VISUAL_SYSTEM}"] = shared[VISUAL_SYSTEM][:16]
        for job in RunPlan(spec, "quick", 1, VISUAL_EPISODES).jobs():
            returns = np.asarray(
                run_trial(job.with_shared(store.run_dir, shared))["return"], dtype=np.float64
            )
            digest = hashlib.sha256(returns.tobytes()).hexdigest()[:16]
            out[f"{VISUAL_SPEC}/{job.config}/{job.trial}"] = f"{digest} {returns.sum():.6f}"
    return out


def main(argv: list[str]) -> int:
    args = argv[1:]
    visual = "--visual" in args
    args = [a for a in args if a != "--visual"]
    path, compute = (GOLDEN_VISUAL, visual_digests) if visual else (GOLDEN, digests)
    if args == ["write"]:
        path.write_text(json.dumps(compute(), indent=1, sort_keys=True) + "\n")
        return 0
    if args == ["check"]:
        expected, actual = json.loads(path.read_text()), compute()
        changed = sorted(k for k in expected if actual.get(k) != expected[k])
        for key in changed:
            print(f"changed: {key}: {expected[key]} -> {actual.get(key)}")
        return 1 if changed or set(actual) != set(expected) else 0
    print("usage: golden_trials.py write|check [--visual]", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main(sys.argv))
