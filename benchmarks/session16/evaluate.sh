#!/usr/bin/env bash
# Session 16: score a Dyna run's last checkpoint on 96 real episodes at the selection seed (999, used to choose
# between runs) and at the evaluation seed of every agent figure since session 4 (1234). One thread.
#   benchmarks/session16/evaluate.sh RUN NAME
set -euo pipefail
cd "$(dirname "$0")/../.."
RUN=$1 NAME=$2
uptime
for SEED in 999 1234; do
  .venv/bin/python benchmarks/agent_eval.py --ckpts "$RUN/latest.safetensors" --seed "$SEED" \
    --out "benchmarks/results/agent_eval_session16_${NAME}_seed$SEED.json"
done
echo "DONE $(date)"
