#!/usr/bin/env bash
# The main job: a quick reproduction of the paper's results (every figure at reduced scale),
# written to results/ with plots and reports. Pass --scale paper for the paper's trial counts.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
.venv/bin/geql reproduce --scale quick "$@"
