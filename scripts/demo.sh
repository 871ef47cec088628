#!/usr/bin/env bash
# The main job on its embedded default (a few minutes on 2 CPU cores):
#   1. collect 2000 random steps of real Crafter into an episode store and print the Crafter-score report;
#   2. with the shipped checkpoint (checkpoints/crafter-cpu.safetensors): dream 16 episodes with the shipped
#      agent and report imagined returns and frames/s;
#   3. write a real-vs-dream video (same start and actions) to runs/demo/real_vs_dream.mp4.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
OUT=${OUT:-runs/demo}
mkdir -p "$OUT"
.venv/bin/python -m deltasim collect --env crafter --steps 2000 --num-envs 4 --out "$OUT/store"
if [ -f checkpoints/crafter-cpu.safetensors ]; then
  .venv/bin/python -m deltasim dream --num-envs 16 --steps 100 --agent
  .venv/bin/python -m deltasim video --kind compare --steps 60 --out "$OUT/real_vs_dream.mp4"
else
  echo "no shipped checkpoint at checkpoints/crafter-cpu.safetensors: skipping the dream part"
fi
