#!/usr/bin/env bash
# Session 32: the shipped world model fine-tuned UPDATES more updates with the tile target at weight WEIGHT (the
# action-position state reconstructs the player's 3x3 tiles through a training-only head, `--tile-target-weight`) on
# runs/s23/agentmix with session 27's recipe, exactly as finetune_context.sh's control `ctx21` (21 blocks) but for
# that loss. The shipped tokenizer and agent are kept. Resumable: run it again after a kill.
# TARGET=materials: the head names the ground material of the 8 tiles around the player instead (`--tile-target`).
# Out: runs/s32/NAME.safetensors.
#   [TARGET=pixels|materials] [THREADS=N] benchmarks/session32/finetune_tiles.sh NAME WEIGHT [UPDATES]
set -euo pipefail
cd "$(dirname "$0")/../.."
NAME=$1 WEIGHT=$2 UPDATES=${3:-600}
BASE=checkpoints/crafter-cpu.safetensors
OUT=runs/s32/$NAME
mkdir -p runs/s32
uptime
RESUME=()
if [ -d "$OUT.wm.safetensors.run" ]; then RESUME=(--resume); fi
.venv/bin/python train_world_model.py --data runs/s23/agentmix --preset cpu --achievement-memory --unlock-targets every \
  --init-from "$BASE" --init-components tokenizer world_model \
  --tokenizer-scroll-skip 7 --tokenizer-scroll-still --tokenizer-scroll-target --tile-target-weight "$WEIGHT" --tile-target "${TARGET:-pixels}" \
  --tokenizer-steps 0 --world-model-steps "$UPDATES" --event-fraction 0.25 --eval-every 300 \
  --out "$OUT.wm.safetensors" --threads "${THREADS:-1}" --no-progress "${RESUME[@]}"
.venv/bin/python benchmarks/session9/combine.py "$OUT.wm.safetensors" "$BASE" "$OUT.safetensors"
echo "$NAME DONE $(date)"
