#!/usr/bin/env bash
# Session 8, issue 13: the Dyna loop warm-started from the s7 world model + shipped agent (make_init.py), seeded
# with runs/mix, small alternating chunks (1500 real agent steps -> 100 WM updates -> 40 AC updates per epoch).
#   benchmarks/session8/launch.sh runs/s8/dyna 22            # no floor (stopped after 6 epochs)
#   benchmarks/session8/launch.sh runs/s8/dyna_floor 21 0.3  # imagined gains < 0.3 paid as 0 (stopped after 7)
# Run again with the same RUN to resume it.
set -euo pipefail
cd "$(dirname "$0")/../.."
RUN=$1 EPOCHS=$2 FLOOR=${3:-0}
PY=.venv/bin/python
if [ -f "$RUN/config.json" ]; then
  $PY train_agent.py --resume "$RUN" --threads 2 --no-progress
else
  $PY train_agent.py --init-from runs/s8/init.safetensors --init-store runs/mix --run-dir "$RUN" \
    --collect-steps 1500 --tokenizer-steps 0 --world-model-steps 100 --agent-updates 40 \
    --eval-every 3 --eval-episodes 24 --epochs "$EPOCHS" --imagined-gain-floor "$FLOOR" --threads 2 --no-progress
fi
