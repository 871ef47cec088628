#!/usr/bin/env bash
# Session 15, issue 13 item 2 (session 14's suggestion 3): SB3 PPO from scratch in the shipped (session 14) dream for
# 80 000 imagined steps (session 14: 30 000), starts anywhere in runs/s14/mix, a 32-episode real-score point every
# 20 000 steps (eval seed 4321), then 96 real episodes at eval seed 1234. One thread.
#   benchmarks/session15/sb3_long.sh [SEED]
set -euo pipefail
cd "$(dirname "$0")/../.."
S=${1:-0}
uptime
.venv/bin/python benchmarks/sb3_frozen_dream.py --steps 80000 --seed "$S" --ckpt checkpoints/crafter-cpu.safetensors \
  --store runs/s14/mix --threads 1 --curve-every 20000 --curve-episodes 32 \
  --curve-png "benchmarks/results/sb3_frozen_dream_session15_80k_seed$S.png" \
  --out "benchmarks/results/sb3_frozen_dream_session15_80k_seed$S.json"
echo "DONE $(date)"
