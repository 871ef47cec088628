#!/usr/bin/env bash
# Session 15, issue 13: session 14's suggestion 1. The Dyna loop warm-started from the shipped checkpoint (session
# 14's event-balanced world model and its agent) on session 14's store (runs/s14/mix,
# benchmarks/session14/collect_bursts.sh). Every epoch collects 1500 real steps of the agent interrupted by 30-step
# uniform random bursts at rate 1/30 (about half the actions, as in session 14's collection), makes 100 world-model
# updates with a quarter of each batch on recorded events (the readout's event prior set from the grown store) and
# 40 actor-critic updates with 30-step rollouts, 10x the entropy weight and the unlocked-achievement input.
#   benchmarks/session15/dyna.sh RUN SEED EPOCHS [THREADS]   # run again with the same RUN to resume it
# INIT (default the shipped checkpoint), INIT_STORE (default runs/s14/mix) and EXTRA_FLAGS (more train_agent.py flags) let variants reuse it
# (session17/dyna_fights.sh, session22/dyna_every.sh).
set -euo pipefail
cd "$(dirname "$0")/../.."
RUN=$1 SEED=$2 EPOCHS=$3 T=${4:-1}
INIT=${INIT:-checkpoints/crafter-cpu.safetensors} INIT_STORE=${INIT_STORE:-runs/s14/mix} EXTRA_FLAGS=${EXTRA_FLAGS:-}
PY=.venv/bin/python
uptime
if [ -f "$RUN/config.json" ]; then
  $PY train_agent.py --resume "$RUN" --epochs "$EPOCHS" --threads "$T" --no-progress
else
  $PY train_agent.py --init-from "$INIT" --init-store "$INIT_STORE" --run-dir "$RUN" \
    --seed "$SEED" --collect-steps 1500 --tokenizer-steps 0 --world-model-steps 100 --agent-updates 40 \
    --agent-horizon 30 --entropy-weight 0.01 --agent-unlocked-input --collect-epsilon 0 \
    --collect-burst-length 30 --collect-burst-rate 0.0333 --event-fraction 0.25 \
    --eval-every 3 --eval-episodes 24 --epochs "$EPOCHS" --threads "$T" --no-progress $EXTRA_FLAGS
fi
echo "$RUN DONE $(date)"
