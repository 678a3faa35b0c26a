"""Stand-in seed functions for geql tune's tests: a value from the parameters, no learning.

Each takes a log file first (bind it with ``functools.partial``) and appends a line to it per
call, so a test counts every (parameters, seed) computation, workers included.
"""

from __future__ import annotations

import json
import os
import time

from geql.tuning.worker import SeedTask


def _log(path: str, task: SeedTask, event: str) -> None:
    if path:
        line = json.dumps(
            {"event": event, "seed": task.seed, "params": task.params}, sort_keys=True
        )
        with open(path, "a", encoding="utf-8") as handle:
            handle.write(line + "\n")


def by_depth(log: str, task: SeedTask) -> float:
    """Deeper is better, plus a little per seed: the best trial is the deepest."""
    _log(log, task, "run")
    return float(task.params.get("max_depth", 2)) * 10 + (task.seed % 7) * 0.1


def slow_by_depth(log: str, task: SeedTask) -> float:
    """:func:`by_depth`, a third of a second later (a kill then lands mid-study)."""
    time.sleep(0.3)
    return by_depth(log, task)


def fails_when_deep(log: str, task: SeedTask) -> float:
    """Raises for max_depth 3 (every attempt), else :func:`by_depth`."""
    if task.params.get("max_depth") == 3:
        _log(log, task, "fail")
        raise RuntimeError("depth 3 always fails")
    return by_depth(log, task)


def flaky(log: str, task: SeedTask) -> float:
    """Fails the first attempt of every (parameters, seed), then succeeds."""
    mine = json.dumps({"event": "fail", "seed": task.seed, "params": task.params}, sort_keys=True)
    if os.path.exists(log) and mine in open(log, encoding="utf-8").read().splitlines():
        return by_depth(log, task)
    _log(log, task, "fail")
    raise RuntimeError("first attempt fails")


def preset_best(log: str, base_json: str, task: SeedTask) -> float:
    """Minus the number of parameters that differ from ``base_json``'s: the preset is best."""
    _log(log, task, "run")
    base = json.loads(base_json)
    return -float(sum(1 for name, value in task.params.items() if base.get(name) != value))
