#!/usr/bin/env bash
# Session 29: the shipped (session 28) world model fine-tuned UPDATES more updates on STORE, as session 28 made it
# (session27/finetune_world_model.sh: `every` unlock targets, a quarter of each batch centred on an event, half the
# I-tokens from the decoder's open-loop decodings), with the shipped decoder's scroll-gate flags. STORE is
# runs/s29/craftmix (runs/s23/agentmix + 60 000 frames of the shipped agent collected with `--craft-prob 1`,
# `deltasim.data.tool_crafts`) or, for the control, runs/s23/agentmix itself. Resumable. Out: runs/s29/NAME.safetensors.
#   benchmarks/session29/finetune_crafts.sh NAME STORE [UPDATES]
set -euo pipefail
cd "$(dirname "$0")/../.."
NAME=$1 STORE=$2 UPDATES=${3:-600}
BASE=checkpoints/crafter-cpu.safetensors OUT=runs/s29/$NAME
uptime
RESUME=()
if [ -d "$OUT.wm.safetensors.run" ]; then RESUME=(--resume); fi
.venv/bin/python train_world_model.py --data "$STORE" --preset cpu --achievement-memory --unlock-targets every \
  --init-from "$BASE" --init-components tokenizer world_model \
  --tokenizer-scroll-skip 7 --tokenizer-scroll-still --tokenizer-scroll-target \
  --tokenizer-steps 0 --world-model-steps "$UPDATES" --event-fraction 0.25 --eval-every 300 \
  --out "$OUT.wm.safetensors" --threads 1 --no-progress "${RESUME[@]}"
.venv/bin/python benchmarks/session9/combine.py "$OUT.wm.safetensors" "$BASE" "$OUT.safetensors"
echo "$NAME DONE $(date)"
