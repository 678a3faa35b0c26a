"""This checkout's training speed against another git revision's, the two running at once.

On a shared machine one run's time drifts by a third within minutes, so timing one version after
the other says little about a change of a few percent. This script checks the other revision out
into a temporary git worktree and runs the same training (the default agent on a Gymnasium task
for a budget of env steps, after an untimed warm-up that loads numba's kernels) in two processes
at once, one per core: this checkout on one, the other revision on the other, the cores swapped
every pair and the seed cycled over 0, 1, 2. Each pair is timed under the same load. It prints
each pair's CPU seconds, the mean of each side and their ratio, and whether the two revisions
trained the same model (a digest of its arrays): a speed change that must not move any number
should print "same" on every pair.

    python benchmarks/bench_versions.py --ref da50cd9 [--task CartPole-v1] [--budget 30000]
        [--pairs 10] [--json PATH]

It ends with a one-row summary table, the row of docs/benchmarks/performance.md's version
tables; ``--json PATH`` also writes that table for docs/data/ (``table_json.py``; a docs table of
several tasks joins the rows of one run per task).
"""

from __future__ import annotations

import argparse
import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
WARM_UP = 2048


def _child(task: str, seed: int, budget: int) -> None:
    """Train once untimed, then once timed; print CPU seconds, the model's digest and where the
    geql that ran lives (imported from ``PYTHONPATH``: this child runs for either revision)."""
    import time

    import gymnasium as gym

    import geql
    import geql.envs  # noqa: F401  (registers the geql/ ids)

    def train(seed: int, budget: int):
        agent = geql.make_agent(gym.make(task), "booster", "uniform", seed=seed)
        steps = [0]

        def stop(record) -> bool:
            steps[0] += record.length
            return steps[0] < budget

        began = time.process_time()
        agent.learn(10**9, callback=stop)
        return time.process_time() - began, agent

    train(seed, min(WARM_UP, budget))
    seconds, agent = train(seed, budget)
    digest = hashlib.sha256()
    for key, array in sorted(agent.q_function.to_arrays().items()):
        digest.update(key.encode() + np.ascontiguousarray(array).tobytes())
    print(f"{seconds:.6f} {digest.hexdigest()[:16]} {Path(geql.__file__).resolve()}")


def _git(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["git", "-C", str(ROOT), *args], capture_output=True, text=True)


def _fail(message: str) -> None:
    print(f"bench_versions.py: error: {message}", file=sys.stderr)
    raise SystemExit(2)


def _check(args: argparse.Namespace) -> str:
    """Every input checked before any work; returns the revision's full commit id."""
    import gymnasium as gym

    import geql.envs  # noqa: F401

    if shutil.which("git") is None:
        _fail("git is not installed")
    found = _git("rev-parse", "--verify", "--quiet", f"{args.ref}^{{commit}}")
    if found.returncode != 0:
        _fail(f"--ref {args.ref!r} is not a commit of {ROOT}")
    try:
        gym.spec(args.task)
    except gym.error.Error:
        _fail(f"--task {args.task!r} is not a registered Gymnasium id")
    return found.stdout.strip()


def _start(python_path: str | None, core: int | None, args: argparse.Namespace, seed: int):
    env = dict(os.environ)
    env.pop("PYTHONPATH", None)
    if python_path:
        env["PYTHONPATH"] = python_path
    command = [sys.executable, __file__, "--child", args.task, str(seed), str(args.budget)]
    if core is not None:
        command = ["taskset", "-c", str(core), *command]
    return subprocess.Popen(command, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)


def _finish(process: subprocess.Popen, side: str, tree: Path, inside: bool) -> tuple[float, str]:
    out, err = process.communicate()
    if process.returncode != 0:
        raise SystemExit(f"{side} failed:\n{err.decode()[-2000:]}")
    seconds, digest, where = out.decode().split()[-3:]
    if Path(where).is_relative_to(tree) != inside:
        raise SystemExit(f"{side} ran the geql at {where}: not the revision meant")
    return float(seconds), digest


def main() -> None:
    if len(sys.argv) == 5 and sys.argv[1] == "--child":
        _child(sys.argv[2], int(sys.argv[3]), int(sys.argv[4]))
        return
    # Here, not at the top: a child runs under the other revision's geql, which may predate
    # what table_json imports.
    import table_json

    from geql.cli.types import positive_int

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ref", required=True, help="the git revision to compare against")
    parser.add_argument("--task", default="CartPole-v1", help="a Gymnasium id")
    parser.add_argument("--budget", type=positive_int, default=30_000, help="env steps per run")
    parser.add_argument("--pairs", type=positive_int, default=10)
    table_json.add_option(parser)
    args = parser.parse_args()
    table_json.check(parser, args.json)
    commit = _check(args)
    pinned = shutil.which("taskset") is not None and (os.cpu_count() or 1) >= 2
    rows, ours, theirs, same = [], [], [], 0
    with tempfile.TemporaryDirectory(prefix="geql-ref-") as scratch:
        tree = (Path(scratch) / "tree").resolve()
        added = _git("worktree", "add", "--detach", "--quiet", str(tree), commit)
        if added.returncode != 0:
            _fail(f"cannot check {args.ref} out: {added.stderr.strip()}")
        try:
            for pair in range(args.pairs):
                seed, core = pair % 3, pair % 2
                mine = _start(None, core if pinned else None, args, seed)
                other = _start(str(tree / "src"), 1 - core if pinned else None, args, seed)
                a, digest_a = _finish(mine, "this checkout", tree, inside=False)
                b, digest_b = _finish(other, args.ref, tree, inside=True)
                ours.append(a)
                theirs.append(b)
                same += digest_a == digest_b
                match = "same" if digest_a == digest_b else "different"
                rows.append(f"| {pair + 1} | {seed} | {a:.2f} | {b:.2f} | {a / b:.3f} | {match} |")
        finally:
            _git("worktree", "remove", "--force", str(tree))
    print(
        f"{args.task}, {args.budget:,} env steps, default booster; this checkout against "
        f"{args.ref} ({commit[:10]}), run at once{', one per core' if pinned else ''}\n"
    )
    print("| pair | seed | this (CPU s) | ref (CPU s) | this / ref | model |")
    print("|---:|---:|---:|---:|---:|---|")
    print("\n".join(rows))
    faster = sum(a < b for a, b in zip(ours, theirs, strict=True))
    mean_a, mean_b = np.mean(ours), np.mean(theirs)
    out = table_json.Recorder(args.json, "benchmarks/bench_versions.py")
    out(f"\n| task (default booster) | this / {args.ref}, mean CPU time | faster in | same model |")
    out("|---|---:|---:|---:|")
    out(
        f"| {args.task}, {args.budget:,} env steps | {mean_a / mean_b:.3f} ({mean_a:.2f} s / "
        f"{mean_b:.2f} s) | {faster} of {args.pairs} pairs | {same} of {args.pairs} |"
    )
    out.write()


if __name__ == "__main__":
    main()
