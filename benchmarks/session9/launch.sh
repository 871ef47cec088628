#!/usr/bin/env bash
# Session 9, issue 13: the Dyna loop warm-started from the achievement-memory world model + shipped agent
# (combine.py -> runs/s9/init.safetensors), seeded with runs/s9/mix, small alternating chunks as in session 8
# (1500 real agent steps -> 100 WM updates -> 40 AC updates per epoch).
#   .venv/bin/python benchmarks/session9/combine.py runs/s9/wm.safetensors checkpoints/crafter-cpu.safetensors \
#       runs/s9/init.safetensors
#   benchmarks/session9/launch.sh runs/s9/dyna 12
# Run again with the same RUN to resume it.
set -euo pipefail
cd "$(dirname "$0")/../.."
RUN=$1 EPOCHS=$2 FLOOR=${3:-0}
PY=.venv/bin/python
if [ -f "$RUN/config.json" ]; then
  $PY train_agent.py --resume "$RUN" --threads 2 --no-progress
else
  $PY train_agent.py --init-from runs/s9/init.safetensors --init-store runs/s9/mix --run-dir "$RUN" \
    --collect-steps 1500 --tokenizer-steps 0 --world-model-steps 100 --agent-updates 40 \
    --eval-every 3 --eval-episodes 24 --epochs "$EPOCHS" --imagined-gain-floor "$FLOOR" --threads 2 --no-progress
fi
