#!/usr/bin/env bash
# Session 11, issue 13: a longer imagination horizon for delayed pay (waking up needs ~11 sleeping steps per
# missing energy point). As frozen_budget.sh's batch-16 run (same warm start, dream and starts, 72k imagined
# steps), but 150 updates of 16 rollouts of 30 steps instead of 300 of 15.
set -euo pipefail
cd "$(dirname "$0")/../.."
PY=.venv/bin/python R=benchmarks/results RUN=runs/s11/newest30
uptime
$PY benchmarks/agent_frozen_dream.py --ckpt $RUN/latest.safetensors --init-from $RUN/latest.safetensors \
  --store $RUN/store --starts-newest 30 --horizon 30 --updates 150 --curve-every 50 \
  --threads 2 --out $R/agent_frozen_dream_session11_horizon30.json 2>/dev/null | cut -c1-400
echo "HORIZON DONE $(date)"
