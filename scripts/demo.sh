#!/usr/bin/env bash
# The main job on its embedded default: collect random Crafter steps into an episode store and print
# the Crafter-score report. Extra arguments go to `python -m deltasim collect`.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
OUT=${OUT:-runs/demo-store}
.venv/bin/python -m deltasim collect --env crafter --steps 4000 --num-envs 4 --out "$OUT" "$@"
