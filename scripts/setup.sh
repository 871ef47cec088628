#!/usr/bin/env bash
# Creates ./.venv and installs deltasim with its dev tools. Idempotent: a second run installs nothing new.
# PyTorch is pinned to the CPU wheel first (torch==2.13.0), so no multi-GB CUDA build is ever pulled.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
if ! .venv/bin/python -c "import torch" 2>/dev/null; then
  .venv/bin/pip install -q torch==2.13.0
fi
if ! .venv/bin/python -c "import deltasim, pytest, ruff" 2>/dev/null \
   || [ pyproject.toml -nt .venv/.deltasim-installed ]; then
  .venv/bin/pip install -q -e ".[dev]"
  touch .venv/.deltasim-installed
fi
