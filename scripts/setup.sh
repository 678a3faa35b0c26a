#!/usr/bin/env bash
# Create (or reuse) the project's virtual environment in .venv and install geql with its
# development and Ray extras; `setup.sh compare` adds the `compare` extra (Stable-Baselines3 and
# a CPU build of torch), the `docs` extra (MkDocs), the `tune` extra (Optuna), the `minatar`
# extra (MinAtar's games) and the `minigrid` extra (the sparse suite's MiniGrid tasks), which the
# test suite needs. Re-running is cheap: it reinstalls only when
# pyproject.toml changed.
set -euo pipefail
cd "$(dirname "$0")/.."
PYTHON="${PYTHON:-python3.11}"
command -v "$PYTHON" >/dev/null 2>&1 || PYTHON=python3
if [ ! -x .venv/bin/python ]; then
  "$PYTHON" -m venv .venv
fi
full="dev,ray,compare,docs,tune,minatar,minigrid"  # what `setup.sh compare` installs
extras="dev,ray"
if [ "${1:-}" = "compare" ]; then
  extras="$full"
  # A CPU build of torch first (pinned: the one this machine keeps on disk), so that the extra's
  # torch>=2.2 is already satisfied and pip never fetches a multi-GB CUDA build.
  if ! .venv/bin/python -c "import torch" 2>/dev/null; then
    .venv/bin/python -m pip install --quiet torch==2.13.0
  fi
fi
stamp=.venv/.geql-installed
want="$(sha256sum pyproject.toml | cut -d' ' -f1) $extras"
have="$(cat "$stamp" 2>/dev/null || true)"
# An install with the compare extra also serves a plain setup.
if [ "$have" = "$(sha256sum pyproject.toml | cut -d' ' -f1) $full" ]; then want="$have"; fi
if [ "$have" != "$want" ] || ! .venv/bin/python -c "import geql" 2>/dev/null; then
  .venv/bin/python -m pip install --quiet --upgrade pip
  .venv/bin/python -m pip install --quiet -e ".[$extras]"
  echo "$want" > "$stamp"
fi
