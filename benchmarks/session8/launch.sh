#!/usr/bin/env bash
# Session 8, issue 13: the Dyna loop warm-started from the s7 world model + shipped agent, seeded with runs/mix,
# small alternating chunks (1500 real agent steps -> 100 WM updates -> 40 AC updates per epoch).
set -euo pipefail
cd /work/main
PY=.venv/bin/python
RUN=runs/s8/dyna
if [ -f $RUN/config.json ]; then
  $PY train_agent.py --resume $RUN --threads 2 --no-progress
else
  $PY train_agent.py --init-from runs/s8/init.safetensors --init-store runs/mix --run-dir $RUN \
    --collect-steps 1500 --tokenizer-steps 0 --world-model-steps 100 --agent-updates 40 \
    --eval-every 3 --eval-episodes 24 --epochs 22 --threads 2 --no-progress
fi
