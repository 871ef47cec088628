#!/usr/bin/env bash
# Session 31: the shipped world model fine-tuned UPDATES more updates with a fovea of width FOVEA (the player's 3x3
# tiles at full resolution, added to each I-token, starting at zero; FOVEA=0: the control without one), on STORE
# (default runs/s23/agentmix; runs/s29/craftmix: its control is session 29's wm_crafts) with session 27's recipe (`every` unlock targets, a quarter of each batch centred on an event,
# half the I-tokens from the shipped decoder's open-loop frames). The shipped tokenizer (its scroll-gate flags
# repeated) and agent are kept. Resumable: run it again after a kill. Out: runs/s31/NAME.safetensors.
# LR_SCALE (default 1): the fovea's learning-rate multiplier (`--fovea-lr-scale`).
#   [STORE=DIR] [LR_SCALE=X] [THREADS=N] benchmarks/session31/finetune_fovea.sh NAME FOVEA [UPDATES]
set -euo pipefail
cd "$(dirname "$0")/../.."
NAME=$1 FOVEA=$2 UPDATES=${3:-600}
BASE=checkpoints/crafter-cpu.safetensors
OUT=runs/s31/$NAME
mkdir -p runs/s31
uptime
RESUME=()
if [ -d "$OUT.wm.safetensors.run" ]; then RESUME=(--resume); fi
.venv/bin/python train_world_model.py --data "${STORE:-runs/s23/agentmix}" --preset cpu --achievement-memory --unlock-targets every \
  --init-from "$BASE" --init-components tokenizer world_model \
  --tokenizer-scroll-skip 7 --tokenizer-scroll-still --tokenizer-scroll-target --fovea-dim "$FOVEA" --fovea-lr-scale "${LR_SCALE:-1}" \
  --tokenizer-steps 0 --world-model-steps "$UPDATES" --event-fraction 0.25 --eval-every 300 \
  --out "$OUT.wm.safetensors" --threads "${THREADS:-1}" --no-progress "${RESUME[@]}"
.venv/bin/python benchmarks/session9/combine.py "$OUT.wm.safetensors" "$BASE" "$OUT.safetensors"
echo "$NAME DONE $(date)"
