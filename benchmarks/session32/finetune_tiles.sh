#!/usr/bin/env bash
# Session 32: the shipped world model fine-tuned UPDATES more updates (finetune.sh) with the tile target at weight
# WEIGHT (the action-position state reconstructs the player's 3x3 tiles through a training-only head,
# `--tile-target-weight`), exactly as finetune_context.sh's control `ctx21` (21 blocks) but for that loss.
# TARGET=materials: the head names the ground material of the 8 tiles around the player instead (`--tile-target`).
# Out: runs/s32/NAME.safetensors.
#   [TARGET=pixels|materials] [THREADS=N] benchmarks/session32/finetune_tiles.sh NAME WEIGHT [UPDATES]
set -euo pipefail
exec "$(dirname "$0")/finetune.sh" "$1" "${3:-600}" --tile-target-weight "$2" --tile-target "${TARGET:-pixels}"
