#!/usr/bin/env bash
# Session 22: the Dyna runs of dyna_every.sh scored as every agent since session 4: 96 real episodes at eval
# seed 1234 (the agent figures' worlds) and at the selection seed 999 (session 16 on), one thread each, the two
# seeds side by side (the epoch files are copies of RUN/latest.safetensors taken as each epoch finished).
#   benchmarks/session22/evaluate.sh NAME CKPT
set -euo pipefail
cd "$(dirname "$0")/../.."
NAME=$1 CKPT=$2 PY=.venv/bin/python
uptime
for SEED in 1234 999; do
  $PY benchmarks/agent_eval.py --ckpts "$CKPT" --seed $SEED \
    --out "benchmarks/results/agent_eval_session22_${NAME}_seed${SEED}.json" &
done
wait
