#!/usr/bin/env bash
# Sessions 8 and 9, issue 13: the Dyna loop warm-started from an init checkpoint (world model + shipped agent,
# benchmarks/session9/combine.py), seeded with a store, small alternating chunks (1500 real agent steps -> 100 WM
# updates -> 40 AC updates per epoch). INIT and STORE default to session 8's:
#   .venv/bin/python benchmarks/session9/combine.py runs/s7/wm.safetensors checkpoints/crafter-cpu.safetensors \
#       runs/s8/init.safetensors
#   benchmarks/session8/launch.sh runs/s8/dyna 22            # no floor (stopped after 6 epochs)
#   benchmarks/session8/launch.sh runs/s8/dyna_floor 21 0.3  # imagined gains < 0.3 paid as 0 (stopped after 7)
# Run again with the same RUN to resume it.
set -euo pipefail
cd "$(dirname "$0")/../.."
RUN=$1 EPOCHS=$2 FLOOR=${3:-0}
INIT=${INIT:-runs/s8/init.safetensors} STORE=${STORE:-runs/mix}
PY=.venv/bin/python
if [ -f "$RUN/config.json" ]; then
  $PY train_agent.py --resume "$RUN" --threads 2 --no-progress
else
  $PY train_agent.py --init-from "$INIT" --init-store "$STORE" --run-dir "$RUN" \
    --collect-steps 1500 --tokenizer-steps 0 --world-model-steps 100 --agent-updates 40 \
    --eval-every 3 --eval-episodes 24 --epochs "$EPOCHS" --imagined-gain-floor "$FLOOR" --threads 2 --no-progress
fi
