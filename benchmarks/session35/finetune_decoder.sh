#!/usr/bin/env bash
# Session 35: the shipped decoder fine-tuned as the dream uses it, over long segments (encoder and codebook frozen:
# every transition keeps its tokens, so the shipped world model stays valid): 16-frame segments, 4 per batch,
# FRACTION of them decoded from the decoder's own previous frames; the shipped file's scroll gates; the player's
# 3x3 tiles weighted FOCUS; tiles where a zombie is drawn weighted ZOMBIE (`--tokenizer-zombie-weight`).
# Run on runs/s33/craftmix (benchmarks/session33/craftmix.sh). Resumable: run it again after a kill.
# Out: runs/s35/NAME.tok.safetensors (tokenizer + the shipped world model, no agent). Session 35's runs:
#   benchmarks/session35/finetune_decoder.sh ol16 400                 # open loop only
#   ZOMBIE=20 benchmarks/session35/finetune_decoder.sh olzombie 400   # and the zombie tiles x20
#   LR=1e-3 FOCUS=20 FRACTION=1 benchmarks/session35/finetune_decoder.sh olstrong 600   # stopped after 400
#   [LR=3e-4] [FOCUS=5] [FRACTION=0.75] [ZOMBIE=1] [STORE=runs/s33/craftmix] benchmarks/session35/finetune_decoder.sh NAME UPDATES
set -euo pipefail
cd "$(dirname "$0")/../.."
NAME=$1 UPDATES=$2
OUT=runs/s35/$NAME
mkdir -p runs/s35
RESUME=()
if [ -d "$OUT.tok.safetensors.run" ]; then RESUME=(--resume); fi
.venv/bin/python train_world_model.py --data "${STORE:-runs/s33/craftmix}" --preset cpu --achievement-memory --unlock-targets every \
  --init-from checkpoints/crafter-cpu.safetensors --init-components tokenizer world_model \
  --freeze-encoder --tokenizer-lr "${LR:-3e-4}" --tokenizer-focus-weight "${FOCUS:-5}" --tokenizer-zombie-weight "${ZOMBIE:-1}" \
  --tokenizer-scroll-skip 7 --tokenizer-scroll-still --tokenizer-scroll-target \
  --tokenizer-seq-len 16 --tokenizer-batch-size 4 --tokenizer-open-loop-fraction "${FRACTION:-0.75}" \
  --tokenizer-steps "$UPDATES" --world-model-steps 0 --eval-every 200 --out "$OUT.tok.safetensors" \
  --threads "${THREADS:-1}" --no-progress "${RESUME[@]}"
echo "$NAME DONE $(date)"
