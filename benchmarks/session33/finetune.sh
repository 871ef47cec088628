#!/usr/bin/env bash
# Session 33: the shipped world model fine-tuned UPDATES more updates on STORE with session 27's recipe (`every`
# unlock targets, a quarter of each batch centred on an event, half the I-tokens from the shipped decoder's open-loop
# frames), as session 32's finetune.sh but for the store, plus EXTRA train_world_model.py flags (a tile or inventory
# target). The shipped tokenizer and agent are kept. Resumable: run it again after a kill.
# Out: RUNS/NAME.safetensors (RUNS default runs/s33; session 32's finetune.sh calls this with runs/s32 and agentmix).
# BASE (default the shipped file) is the warm start; sessions 32 and 33 ran on session 28's, shipped until session 33
# (`git show 81acd33:checkpoints/crafter-cpu.safetensors > FILE`; session 34 shipped `crafts` in its place).
#   [THREADS=N] [RUNS=DIR] [BASE=FILE] benchmarks/session33/finetune.sh NAME STORE UPDATES [EXTRA ...]
set -euo pipefail
cd "$(dirname "$0")/../.."
NAME=$1 STORE=$2 UPDATES=$3
shift 3
BASE=${BASE:-checkpoints/crafter-cpu.safetensors}
RUNS=${RUNS:-runs/s33}
OUT=$RUNS/$NAME
mkdir -p "$RUNS"
uptime
RESUME=()
if [ -d "$OUT.wm.safetensors.run" ]; then RESUME=(--resume); fi
.venv/bin/python train_world_model.py --data "$STORE" --preset cpu --achievement-memory --unlock-targets every \
  --init-from "$BASE" --init-components tokenizer world_model \
  --tokenizer-scroll-skip 7 --tokenizer-scroll-still --tokenizer-scroll-target "$@" \
  --tokenizer-steps 0 --world-model-steps "$UPDATES" --event-fraction 0.25 --eval-every 300 \
  --out "$OUT.wm.safetensors" --threads "${THREADS:-1}" --no-progress "${RESUME[@]}"
.venv/bin/python benchmarks/session9/combine.py "$OUT.wm.safetensors" "$BASE" "$OUT.safetensors"
echo "$NAME DONE $(date)"
