#!/usr/bin/env bash
# Session 26: the shipped tokenizer's decoder side fine-tuned UPDATES more updates on runs/s23/agentmix with its
# encoder and codebook frozen (the tokens, and so the world model, stay valid), as session 19's finetune_decoder.sh
# (peak lr 3e-4, the player's 3x3 tiles weighted 5x), with the scrolled previous frames as an extra decoder input
# (SCROLL px each way, `--tokenizer-scroll-skip`; 0: the control without it). Resumable: run it again after a kill.
#   [THREADS=N] benchmarks/session26/finetune_scroll.sh NAME SCROLL [UPDATES]
set -euo pipefail
cd "$(dirname "$0")/../.."
NAME=$1 SCROLL=$2 UPDATES=${3:-600}
OUT=runs/s26/$NAME
uptime
RESUME=()
if [ -d "$OUT.tok.safetensors.run" ]; then RESUME=(--resume); fi
.venv/bin/python train_world_model.py --data runs/s23/agentmix --preset cpu --achievement-memory \
  --init-from checkpoints/crafter-cpu.safetensors --init-components tokenizer world_model \
  --freeze-encoder --tokenizer-lr 3e-4 --tokenizer-focus-weight 5 --tokenizer-scroll-skip "$SCROLL" \
  --tokenizer-steps "$UPDATES" --world-model-steps 0 --eval-every 300 --out "$OUT.tok.safetensors" \
  --threads "${THREADS:-1}" --no-progress "${RESUME[@]}"
echo "$NAME DONE $(date)"
