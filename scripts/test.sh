#!/usr/bin/env bash
# The test suite: sets up .venv if needed, checks style with ruff, then runs pytest.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh compare
.venv/bin/ruff check src tests benchmarks scripts docs/images
.venv/bin/ruff format --check src tests benchmarks scripts docs/images
.venv/bin/python -m pytest "$@"
