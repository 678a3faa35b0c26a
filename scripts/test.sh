#!/usr/bin/env bash
# The test suite: sets up .venv if needed, checks style with ruff, then runs pytest.
#
#   ./scripts/test.sh                   everything, the slow tests too (what CI runs)
#   ./scripts/test.sh --fast            the fast lane: pytest -m "not slow" (the edit-test loop)
#
# pytest runs on two workers (pytest-xdist), one per core of the machines we test on; a worker
# that runs out of tests takes queued ones from the other (--dist worksteal), so the suite's
# minute-long tests do not leave one core idle at the end. The slowest tests are listed last.
#   ./scripts/test.sh [--fast] ARGS...  pytest ARGS on top: -m slow, -k NAME, a test file, ...
#
# With arguments (a lane, a marker or name expression, a file), no test collected (pytest's exit
# code 5) means the selection is empty and is not a failure; the whole suite, run without
# arguments as CI does, collecting nothing is one.
set -euo pipefail
cd "$(dirname "$0")/.."
lane=()
args_given=$#
if [ "${1:-}" = "--fast" ]; then
  shift
  lane=(-m "not slow")
fi
bash scripts/setup.sh compare
.venv/bin/ruff check src tests benchmarks scripts docs/images examples
.venv/bin/ruff format --check src tests benchmarks scripts docs/images examples
status=0
# Every test is independent of the others; the kill, SIGTERM and resume tests, which start
# worker pools of their own, wait for them against deadlines that hold on a loaded machine.
.venv/bin/python -m pytest -n 2 --dist worksteal --durations=15 "${lane[@]}" "$@" || status=$?
if [ "$status" -eq 5 ] && [ "$args_given" -gt 0 ]; then
  echo "test.sh: no test matches the selection" >&2
  status=0
fi
exit "$status"
