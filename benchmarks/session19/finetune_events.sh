#!/usr/bin/env bash
# Session 19: the shipped world model fine-tuned UPDATES more updates on DATA (the shipped agent's play with random
# bursts, collected by this version so its episodes record every achievement event), a quarter of each batch centred
# on an unlock or episode end as in the shipped recipe, its unlock head learning TARGETS: `first` (each first
# unlock, the shipped recipe: the control) or `every` (every step an achievement's count rose). The shipped agent
# is put back beside it. BASE (default the shipped file) is the checkpoint fine-tuned, THREADS (default 1) its
# threads, OUT_DIR (default runs/s19) where it writes NAME.*. Resumable: run it again after a kill.
#   [BASE=CKPT] [THREADS=N] [OUT_DIR=DIR] benchmarks/session19/finetune_events.sh NAME TARGETS [UPDATES] [DATA]
set -euo pipefail
cd "$(dirname "$0")/../.."
NAME=$1 TARGETS=$2 UPDATES=${3:-1200} DATA=${4:-runs/s19/agentmix}
PY=.venv/bin/python
BASE=${BASE:-checkpoints/crafter-cpu.safetensors} THREADS=${THREADS:-1}
OUT=${OUT_DIR:-runs/s19}/$NAME
uptime
RESUME=()
if [ -d "$OUT.wm.safetensors.run" ]; then RESUME=(--resume); fi
$PY train_world_model.py --data "$DATA" --preset cpu --achievement-memory --unlock-targets "$TARGETS" \
  --init-from "$BASE" --init-components tokenizer world_model \
  --tokenizer-steps 0 --world-model-steps "$UPDATES" --event-fraction 0.25 --eval-every 300 \
  --out "$OUT.wm.safetensors" --threads "$THREADS" --no-progress "${RESUME[@]}"
$PY benchmarks/session9/combine.py "$OUT.wm.safetensors" "$BASE" "$OUT.safetensors"
echo "$NAME DONE $(date)"
