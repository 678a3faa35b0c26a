#!/usr/bin/env bash
# The test suite: sets up .venv if needed, checks style with ruff, then runs pytest.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
.venv/bin/ruff check src tests benchmarks
.venv/bin/python -m pytest "$@"
