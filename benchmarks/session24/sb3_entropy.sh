#!/usr/bin/env bash
# Session 24, issue 13 item 2: SB3 PPO from scratch in the shipped dream, session 23's protocol (session23/sb3.sh:
# 30 000 imagined steps, starts anywhere in runs/s23/agentmix, 96 real episodes at eval seed 1234, frames only),
# with an entropy bonus (--ent-coef; SB3's PPO default is 0).
#   benchmarks/session24/sb3_entropy.sh SEED ENT_COEF [THREADS]
set -euo pipefail
cd "$(dirname "$0")/../.."
uptime
.venv/bin/python benchmarks/sb3_frozen_dream.py --steps 30000 --seed "$1" --ckpt checkpoints/crafter-cpu.safetensors \
  --store runs/s23/agentmix --threads "${3:-1}" --ent-coef "$2" \
  --out "benchmarks/results/sb3_frozen_dream_session24_ent$2_seed$1.json"
echo "SB3 ent $2 seed $1 DONE $(date)"
