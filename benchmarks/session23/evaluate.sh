#!/usr/bin/env bash
# Session 23: epoch files of session23/dyna_continue.sh scored as every agent since session 4: 96 real episodes per
# world set, eval seed 1234 (the agent figures' worlds) and 999 (the selection seed), one after the other (agent_eval.py
# runs on one thread) (the shipped file's own figures on the same worlds: session 22, 3.87% and 3.58%).
#   benchmarks/session23/evaluate.sh RUN EPOCH [EPOCH ...]      # skips files already scored
set -euo pipefail
cd "$(dirname "$0")/../.."
RUN=$1; shift
uptime
for E in "$@"; do
  for SEED in 1234 999; do
    OUT=benchmarks/results/agent_eval_session23_$(basename "$RUN")_e${E}_seed${SEED}.json
    [ -e "$OUT" ] || .venv/bin/python benchmarks/agent_eval.py --ckpts "$RUN/epoch_$E.safetensors" --seed $SEED \
      --out "$OUT"
  done
done
echo "evaluate DONE $(date)"
