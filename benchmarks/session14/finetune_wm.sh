#!/usr/bin/env bash
# Session 14: the shipped world model fine-tuned UPDATES more updates on runs/s14/mix (session 12's store plus
# the shipped agent's play with random bursts, collect_bursts.sh), a share EVENTS of each batch centred on an
# unlock or episode end (0: uniform batches); EVENTS > 0 also writes NAME_undone (the batches' prior shift
# undone in the heads, benchmarks/session13/undo_event_prior.py). The shipped agent is put back beside it.
#   benchmarks/session14/finetune_wm.sh NAME EVENTS [UPDATES] [DATA]
set -euo pipefail
cd "$(dirname "$0")/../.."
NAME=$1 EVENTS=$2 UPDATES=${3:-1200} DATA=${4:-runs/s14/mix}
PY=.venv/bin/python
uptime
$PY train_world_model.py --data "$DATA" --preset cpu --achievement-memory \
  --init-from checkpoints/crafter-cpu.safetensors --init-components tokenizer world_model \
  --tokenizer-steps 0 --world-model-steps "$UPDATES" --event-fraction "$EVENTS" --eval-every 400 \
  --out "runs/s14/$NAME.wm.safetensors" --threads 1 --no-progress
$PY benchmarks/session9/combine.py "runs/s14/$NAME.wm.safetensors" checkpoints/crafter-cpu.safetensors \
  "runs/s14/$NAME.safetensors"
if [ "$EVENTS" != 0 ]; then
  $PY benchmarks/session13/undo_event_prior.py "runs/s14/$NAME.safetensors" "runs/s14/${NAME}_undone.safetensors" \
    --store "$DATA"
fi
echo "$NAME DONE $(date)"
