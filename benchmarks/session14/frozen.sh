#!/usr/bin/env bash
# Session 14, issue 13: the shipped agent warm-started in a frozen dream CKPT (finetune_wm.sh), starts anywhere
# in runs/s14/mix (session 12's store plus the agent's play with random bursts), 30-step rollouts at 10x the
# entropy weight (session 12's h30_ent01 flags), then 96 real episodes at eval seed 1234.
#   [SEED=N] benchmarks/session14/frozen.sh NAME CKPT [UPDATES] [THREADS]
set -euo pipefail
cd "$(dirname "$0")/../.."
NAME=$1 CKPT=$2 U=${3:-150} T=${4:-2}
PY=.venv/bin/python R=benchmarks/results
uptime
$PY benchmarks/agent_frozen_dream.py --ckpt "$CKPT" --init-from checkpoints/crafter-cpu.safetensors \
  --store runs/s14/mix --horizon 30 --updates "$U" --entropy-weight 0.01 --seed "${SEED:-0}" --curve-every $((U / 3)) \
  --threads "$T" --save "runs/s14/$NAME.agent.safetensors" --out "$R/agent_frozen_dream_session14_$NAME.json" 2>/dev/null
echo "$NAME DONE $(date)"
