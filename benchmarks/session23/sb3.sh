#!/usr/bin/env bash
# Session 23, issue 13 item 2: SB3 PPO from scratch, 30 000 imagined steps in the shipped (session 22) dream, starts
# anywhere in runs/s23/agentmix (session23/collect.sh), 96 real episodes at eval seed 1234 — session 14's protocol
# (session14/sb3.sh: 2.50% in session 14's dream, the best dream-trained SB3 so far), on the new dream.
#   benchmarks/session23/sb3.sh SEED [THREADS]
set -euo pipefail
cd "$(dirname "$0")/../.."
uptime
.venv/bin/python benchmarks/sb3_frozen_dream.py --steps 30000 --seed "$1" --ckpt checkpoints/crafter-cpu.safetensors \
  --store runs/s23/agentmix --threads "${2:-1}" --out "benchmarks/results/sb3_frozen_dream_session23_seed$1.json"
echo "SB3 seed $1 DONE $(date)"
