#!/usr/bin/env bash
# Session 32: the shipped world model fine-tuned UPDATES more updates on runs/s23/agentmix
# (benchmarks/session23/collect.sh) with session 27's recipe (`every` unlock targets, a quarter of each batch centred
# on an event, half the I-tokens from the shipped decoder's open-loop frames), as session 31's finetune_fovea.sh, plus
# EXTRA train_world_model.py flags (finetune_context.sh, finetune_tiles.sh). The shipped tokenizer and agent are kept.
# Resumable: run it again after a kill. Out: runs/s32/NAME.safetensors.
#   [THREADS=N] benchmarks/session32/finetune.sh NAME UPDATES [EXTRA ...]
set -euo pipefail
NAME=$1 UPDATES=$2
shift 2
RUNS=runs/s32 exec "$(dirname "$0")/../session33/finetune.sh" "$NAME" runs/s23/agentmix "$UPDATES" "$@"
