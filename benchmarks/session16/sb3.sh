#!/usr/bin/env bash
# Session 16, issue 13 item 2: SB3 PPO from scratch for STEPS imagined steps in the dream of CKPT (session 14's
# best SB3 figure, 2.50%, was at 30 000 steps in session 14's dream; this is the session-15 dream), starts anywhere
# in runs/s14/mix, then 96 real episodes at eval seed 1234. One thread.
#   benchmarks/session16/sb3.sh CKPT NAME [STEPS] [SEED]
set -euo pipefail
cd "$(dirname "$0")/../.."
CKPT=$1 NAME=$2 STEPS=${3:-30000} S=${4:-0}
uptime
.venv/bin/python benchmarks/sb3_frozen_dream.py --steps "$STEPS" --seed "$S" --ckpt "$CKPT" \
  --store runs/s14/mix --threads 1 \
  --out "benchmarks/results/sb3_frozen_dream_session16_${NAME}_seed$S.json"
echo "DONE $(date)"
