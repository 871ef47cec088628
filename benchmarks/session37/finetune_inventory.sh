#!/usr/bin/env bash
# Session 37: the shipped decoder fine-tuned with session 35's recipe (finetune_decoder.sh `ol16`: encoder and
# codebook frozen, so every transition keeps its tokens and the shipped world model stays valid; 16-frame segments,
# 4 per batch, 3/4 of them decoded from the decoder's own previous frames; the player's tiles x5) and the inventory
# strip weighted INVENTORY times (`--tokenizer-inventory-weight`): session 35's `ol16` (runs/s35/ol16.tok.safetensors)
# is the control. FREEZE=0 lets the encoder and codebook learn too (finetune_inventory_tokens.sh). Resumable: run it
# again after a kill. Out: runs/s37/NAME.tok.safetensors.
#   [INVENTORY=10] [FREEZE=1] [THREADS=1] benchmarks/session37/finetune_inventory.sh NAME UPDATES
set -euo pipefail
cd "$(dirname "$0")/../.."
NAME=$1 UPDATES=$2
OUT=runs/s37/$NAME
mkdir -p runs/s37
uptime
RESUME=()
if [ -d "$OUT.tok.safetensors.run" ]; then RESUME=(--resume); fi
FROZEN=(--freeze-encoder)
if [ "${FREEZE:-1}" = 0 ]; then FROZEN=(); fi
.venv/bin/python train_world_model.py --data runs/s33/craftmix --preset cpu --achievement-memory --unlock-targets every \
  --init-from checkpoints/crafter-cpu.safetensors --init-components tokenizer world_model \
  "${FROZEN[@]}" --tokenizer-lr 3e-4 --tokenizer-focus-weight 5 --tokenizer-inventory-weight "${INVENTORY:-10}" \
  --tokenizer-scroll-skip 7 --tokenizer-scroll-still --tokenizer-scroll-target \
  --tokenizer-seq-len 16 --tokenizer-batch-size 4 --tokenizer-open-loop-fraction 0.75 \
  --tokenizer-steps "$UPDATES" --world-model-steps 0 --eval-every 200 --out "$OUT.tok.safetensors" \
  --threads "${THREADS:-1}" --no-progress "${RESUME[@]}"
echo "$NAME DONE $(date)"
