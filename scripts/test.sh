#!/usr/bin/env bash
# The test suite: sets up .venv if needed, checks style with ruff, then runs pytest.
#
#   ./scripts/test.sh                   everything, the slow tests too (what CI runs)
#   ./scripts/test.sh --fast            the fast lane: pytest -m "not slow" on two workers
#                                       (pytest-xdist; the edit-test loop)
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
  # Two workers, one per core: the fast tests are independent. The full run stays in one
  # process: its kill, SIGTERM and resume tests start worker pools of their own and wait for
  # them against deadlines.
  lane=(-m "not slow" -n 2)
fi
bash scripts/setup.sh compare
.venv/bin/ruff check src tests benchmarks scripts docs/images
.venv/bin/ruff format --check src tests benchmarks scripts docs/images
status=0
.venv/bin/python -m pytest "${lane[@]}" "$@" || status=$?
if [ "$status" -eq 5 ] && [ "$args_given" -gt 0 ]; then
  echo "test.sh: no test matches the selection" >&2
  status=0
fi
exit "$status"
