#!/usr/bin/env bash
# Session 13, issue 12 item 4 / issue 13: the shipped world model fine-tuned on session 12's store
# (runs/s12/mix) for UPDATES more updates, with a share EVENTS of each batch centred on a recorded unlock or
# episode end (SamplerConfig.event_fraction; 0 = the control: the same updates, uniform batches); then the
# shipped agent is put back beside it (benchmarks/session9/combine.py).
#   benchmarks/session13/finetune_wm.sh NAME EVENTS [UPDATES]
set -euo pipefail
cd "$(dirname "$0")/../.."
NAME=$1 EVENTS=$2 UPDATES=${3:-1200}
PY=.venv/bin/python
uptime
$PY train_world_model.py --data runs/s12/mix --preset cpu --achievement-memory \
  --init-from checkpoints/crafter-cpu.safetensors --init-components tokenizer world_model \
  --tokenizer-steps 0 --world-model-steps "$UPDATES" --event-fraction "$EVENTS" --eval-every 400 \
  --out "runs/s13/$NAME.wm.safetensors" --threads 1 --no-progress
$PY benchmarks/session9/combine.py "runs/s13/$NAME.wm.safetensors" checkpoints/crafter-cpu.safetensors \
  "runs/s13/$NAME.safetensors"
echo "$NAME DONE $(date)"
