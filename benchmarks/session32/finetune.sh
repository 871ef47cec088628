#!/usr/bin/env bash
# Session 32: the shipped world model fine-tuned UPDATES more updates on runs/s23/agentmix
# (benchmarks/session23/collect.sh) with session 27's recipe (`every` unlock targets, a quarter of each batch centred
# on an event, half the I-tokens from the shipped decoder's open-loop frames), as session 31's finetune_fovea.sh, plus
# EXTRA train_world_model.py flags (finetune_context.sh, finetune_tiles.sh). The shipped tokenizer and agent are kept.
# Resumable: run it again after a kill. Out: runs/s32/NAME.safetensors.
#   [THREADS=N] benchmarks/session32/finetune.sh NAME UPDATES [EXTRA ...]
set -euo pipefail
cd "$(dirname "$0")/../.."
NAME=$1 UPDATES=$2
shift 2
BASE=checkpoints/crafter-cpu.safetensors
OUT=runs/s32/$NAME
mkdir -p runs/s32
uptime
RESUME=()
if [ -d "$OUT.wm.safetensors.run" ]; then RESUME=(--resume); fi
.venv/bin/python train_world_model.py --data runs/s23/agentmix --preset cpu --achievement-memory --unlock-targets every \
  --init-from "$BASE" --init-components tokenizer world_model \
  --tokenizer-scroll-skip 7 --tokenizer-scroll-still --tokenizer-scroll-target "$@" \
  --tokenizer-steps 0 --world-model-steps "$UPDATES" --event-fraction 0.25 --eval-every 300 \
  --out "$OUT.wm.safetensors" --threads "${THREADS:-1}" --no-progress "${RESUME[@]}"
.venv/bin/python benchmarks/session9/combine.py "$OUT.wm.safetensors" "$BASE" "$OUT.safetensors"
echo "$NAME DONE $(date)"
