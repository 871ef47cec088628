#!/usr/bin/env bash
# Session 32: the shipped world model fine-tuned UPDATES more updates (finetune.sh) with a context of BLOCKS frames
# (training segments as long; the file's 21 positions kept, each new block starting as its last one; BLOCKS=21: the
# control with the shipped context). Out: runs/s32/NAME.safetensors.
#   [THREADS=N] benchmarks/session32/finetune_context.sh NAME BLOCKS [UPDATES]
set -euo pipefail
exec "$(dirname "$0")/finetune.sh" "$1" "${3:-600}" --context-blocks "$2"
