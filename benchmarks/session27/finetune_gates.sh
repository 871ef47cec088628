#!/usr/bin/env bash
# Session 27: session 26's decoder-only fine-tune (finetune_scroll.sh: the shipped tokenizer, encoder and codebook
# frozen so the tokens and the world model stay valid, 600 updates at peak lr 3e-4 on runs/s23/agentmix) with
# the masked scroll gates (`deltasim.models.scroll_gates`, 7 px) and the focus box weighted FOCUS (session 26: 5);
# STILL=1 adds the fifth gate, the previous frame unmoved (`--tokenizer-scroll-still`); TARGET=1 the target term
# (`--tokenizer-scroll-target`: the tiles next to the player).
# Resumable: run it again after a kill. Out: runs/s27/NAME.tok.safetensors.
#   [THREADS=N] [STILL=1] [TARGET=1] benchmarks/session27/finetune_gates.sh NAME FOCUS [UPDATES]
set -euo pipefail
cd "$(dirname "$0")/../.."
NAME=$1 FOCUS=$2 UPDATES=${3:-600}
OUT=runs/s27/$NAME
mkdir -p runs/s27
uptime
RESUME=()
EXTRA=()
if [ "${STILL:-0}" = 1 ]; then EXTRA+=(--tokenizer-scroll-still); fi
if [ "${TARGET:-0}" = 1 ]; then EXTRA+=(--tokenizer-scroll-target); fi
if [ -d "$OUT.tok.safetensors.run" ]; then RESUME=(--resume); fi
.venv/bin/python train_world_model.py --data runs/s23/agentmix --preset cpu --achievement-memory \
  --init-from checkpoints/crafter-cpu.safetensors --init-components tokenizer world_model \
  --freeze-encoder --tokenizer-lr 3e-4 --tokenizer-focus-weight "$FOCUS" --tokenizer-scroll-skip 7 \
  --tokenizer-steps "$UPDATES" --world-model-steps 0 --eval-every 300 --out "$OUT.tok.safetensors" \
  --threads "${THREADS:-1}" --no-progress "${RESUME[@]}" "${EXTRA[@]}"
echo "$NAME DONE $(date)"
