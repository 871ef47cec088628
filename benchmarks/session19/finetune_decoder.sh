#!/usr/bin/env bash
# Session 19: the shipped tokenizer's decoder side fine-tuned UPDATES more updates on DATA with its encoder and
# codebook frozen (every transition keeps its tokens, so any world model trained on them stays valid), peak
# learning rate 3e-4 in the preset's schedule, the loss on the player's 3x3 tiles weighted FOCUS times the rest
# (1: the plain loss, the control), on THREADS threads (default 1). Resumable: run it again after a kill.
#   [THREADS=N] benchmarks/session19/finetune_decoder.sh NAME FOCUS [UPDATES] [DATA]
set -euo pipefail
cd "$(dirname "$0")/../.."
NAME=$1 FOCUS=$2 UPDATES=${3:-1500} DATA=${4:-runs/s19/agentmix}
PY=.venv/bin/python
THREADS=${THREADS:-1}
OUT=runs/s19/$NAME
uptime
RESUME=()
if [ -d "$OUT.tok.safetensors.run" ]; then RESUME=(--resume); fi
$PY train_world_model.py --data "$DATA" --preset cpu --achievement-memory \
  --init-from checkpoints/crafter-cpu.safetensors --init-components tokenizer world_model \
  --freeze-encoder --tokenizer-lr 3e-4 --tokenizer-focus-weight "$FOCUS" --tokenizer-steps "$UPDATES" --world-model-steps 0 \
  --eval-every 500 --out "$OUT.tok.safetensors" --threads "$THREADS" --no-progress "${RESUME[@]}"
echo "$NAME DONE $(date)"
