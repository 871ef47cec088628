#!/usr/bin/env bash
# Session 8, issue 13: as launch.sh, with the imagined-gain floor 0.3 (imagined positive rewards < 0.3 paid as 0).
set -euo pipefail
cd /work/main
PY=.venv/bin/python
RUN=runs/s8/dyna_floor
if [ -f $RUN/config.json ]; then
  $PY train_agent.py --resume $RUN --threads 2 --no-progress
else
  $PY train_agent.py --init-from runs/s8/init.safetensors --init-store runs/mix --run-dir $RUN \
    --collect-steps 1500 --tokenizer-steps 0 --world-model-steps 100 --agent-updates 40 \
    --eval-every 3 --eval-episodes 24 --epochs 21 --imagined-gain-floor 0.3 --threads 2 --no-progress
fi
