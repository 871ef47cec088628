#!/usr/bin/env bash
# Session 19: the shipped world model fine-tuned UPDATES more updates on DATA (the shipped agent's play with random
# bursts, collected by this version so its episodes record every achievement event), a quarter of each batch centred
# on an unlock or episode end as in the shipped recipe, its unlock head learning TARGETS: `first` (each first
# unlock, the shipped recipe: the control) or `every` (every step an achievement's count rose). The shipped agent
# is put back beside it. Resumable: run it again after a kill.
#   benchmarks/session19/finetune_events.sh NAME TARGETS [UPDATES] [DATA]
set -euo pipefail
cd "$(dirname "$0")/../.."
NAME=$1 TARGETS=$2 UPDATES=${3:-1200} DATA=${4:-runs/s19/agentmix}
PY=.venv/bin/python
OUT=runs/s19/$NAME
uptime
RESUME=()
if [ -d "$OUT.wm.safetensors.run" ]; then RESUME=(--resume); fi
$PY train_world_model.py --data "$DATA" --preset cpu --achievement-memory --unlock-targets "$TARGETS" \
  --init-from checkpoints/crafter-cpu.safetensors --init-components tokenizer world_model \
  --tokenizer-steps 0 --world-model-steps "$UPDATES" --event-fraction 0.25 --eval-every 300 \
  --out "$OUT.wm.safetensors" --threads 1 --no-progress "${RESUME[@]}"
$PY benchmarks/session9/combine.py "$OUT.wm.safetensors" checkpoints/crafter-cpu.safetensors "$OUT.safetensors"
echo "$NAME DONE $(date)"
