#!/usr/bin/env bash
# Session 37: the shipped tokenizer fine-tuned UPDATES updates WITH its encoder and codebook learning, the inventory
# strip weighted INVENTORY times (`--tokenizer-inventory-weight`), otherwise session 35's decoder recipe
# (finetune_inventory.sh): the tokens change, so the world model must learn them again (finetune_pay.sh with
# BASE=runs/s37/NAME.tok.safetensors). Resumable: run it again after a kill. Out: runs/s37/NAME.tok.safetensors.
#   [INVENTORY=10] [THREADS=1] benchmarks/session37/finetune_inventory_tokens.sh NAME UPDATES
set -euo pipefail
cd "$(dirname "$0")/../.."
NAME=$1 UPDATES=$2
OUT=runs/s37/$NAME
mkdir -p runs/s37
uptime
RESUME=()
if [ -d "$OUT.tok.safetensors.run" ]; then RESUME=(--resume); fi
.venv/bin/python train_world_model.py --data runs/s33/craftmix --preset cpu --achievement-memory --unlock-targets every \
  --init-from checkpoints/crafter-cpu.safetensors --init-components tokenizer world_model \
  --tokenizer-lr 3e-4 --tokenizer-focus-weight 5 --tokenizer-inventory-weight "${INVENTORY:-10}" \
  --tokenizer-scroll-skip 7 --tokenizer-scroll-still --tokenizer-scroll-target \
  --tokenizer-seq-len 16 --tokenizer-batch-size 4 --tokenizer-open-loop-fraction 0.75 \
  --tokenizer-steps "$UPDATES" --world-model-steps 0 --eval-every 200 --out "$OUT.tok.safetensors" \
  --threads "${THREADS:-1}" --no-progress "${RESUME[@]}"
echo "$NAME DONE $(date)"
