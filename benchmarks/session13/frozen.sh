#!/usr/bin/env bash
# Session 13, issue 13: the shipped agent warm-started in a frozen dream CKPT (e.g. the event-sampled world
# model of finetune_wm.sh), starts anywhere in runs/s12/mix, 30-step rollouts at 10x the entropy weight
# (session 12's h30_ent01 flags), then 96 real episodes at eval seed 1234.
#   [SEED=N] [STORE=runs/s12/mix] [SESSION=13] benchmarks/session13/frozen.sh NAME CKPT [UPDATES] [THREADS]
# (STORE: where dream starts come from; SESSION: writes runs/s$SESSION/ and agent_frozen_dream_session$SESSION_*.)
set -euo pipefail
cd "$(dirname "$0")/../.."
NAME=$1 CKPT=$2 U=${3:-150} T=${4:-2}
PY=.venv/bin/python R=benchmarks/results STORE=${STORE:-runs/s12/mix} SESSION=${SESSION:-13}
uptime
$PY benchmarks/agent_frozen_dream.py --ckpt "$CKPT" --init-from checkpoints/crafter-cpu.safetensors \
  --store "$STORE" --horizon 30 --updates "$U" --entropy-weight 0.01 --seed "${SEED:-0}" --curve-every $((U / 3)) \
  --threads "$T" --save "runs/s$SESSION/$NAME.agent.safetensors" --out "$R/agent_frozen_dream_session${SESSION}_$NAME.json" 2>/dev/null
echo "$NAME DONE $(date)"
