#!/usr/bin/env bash
# Session 36: the shipped world model's reward, termination and unlock heads fine-tuned UPDATES updates on the
# craft-rich store with everything else frozen (`--world-model-heads-only`), the reward and unlock heads reading
# POSITION (`action`: the paper's, the control; `outcome`: the transition's last Delta-token, after the next frame is
# drawn). The Delta-token predictions, hence the dream's frames, stay exactly the shipped file's. Session 33's
# recipe otherwise (finetune.sh: `every` unlock targets, a quarter of each batch centred on an event, half the
# I-tokens from decoded frames). Resumable: run it again after a kill.
#   [THREADS=N] [RUNS=DIR] [BASE=FILE] benchmarks/session36/finetune_heads.sh NAME POSITION UPDATES [STORE]
set -euo pipefail
cd "$(dirname "$0")/../.."
NAME=$1 POSITION=$2 UPDATES=$3 STORE=${4:-runs/s33/craftmix}
RUNS=${RUNS:-runs/s36} BASE=${BASE:-checkpoints/crafter-cpu.safetensors} \
  exec benchmarks/session33/finetune.sh "$NAME" "$STORE" "$UPDATES" --reward-position "$POSITION" \
  --world-model-heads-only
