#!/usr/bin/env bash
# Session 27: the shipped world model fine-tuned UPDATES more updates (as session19/finetune_events.sh: `every`
# unlock targets, a quarter of each batch centred on an event, on runs/s23/agentmix) on the frames of a new decoder:
# BASE is the shipped checkpoint with a decoder fine-tuned by finetune_gates.sh (its tokens are the shipped ones,
# so the world model stays valid); half of the world model's I-tokens are that decoder's open-loop decodings.
# TOKENIZER_FLAGS repeats BASE's scroll-gate flags (default: mask7's, --tokenizer-scroll-skip 7). The shipped agent
# is put back beside it. Resumable: run it again after a kill. Out: runs/s27/NAME.safetensors.
#   BASE=CKPT [TOKENIZER_FLAGS="..."] [THREADS=N] benchmarks/session27/finetune_world_model.sh NAME [UPDATES]
set -euo pipefail
cd "$(dirname "$0")/../.."
NAME=$1 UPDATES=${2:-600}
OUT=runs/s27/$NAME
uptime
RESUME=()
if [ -d "$OUT.wm.safetensors.run" ]; then RESUME=(--resume); fi
# shellcheck disable=SC2086
.venv/bin/python train_world_model.py --data runs/s23/agentmix --preset cpu --achievement-memory --unlock-targets every \
  --init-from "$BASE" --init-components tokenizer world_model ${TOKENIZER_FLAGS:---tokenizer-scroll-skip 7} \
  --tokenizer-steps 0 --world-model-steps "$UPDATES" --event-fraction 0.25 --eval-every 300 \
  --out "$OUT.wm.safetensors" --threads "${THREADS:-1}" --no-progress "${RESUME[@]}"
.venv/bin/python benchmarks/session9/combine.py "$OUT.wm.safetensors" "$BASE" "$OUT.safetensors"
echo "$NAME DONE $(date)"
