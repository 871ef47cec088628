#!/usr/bin/env bash
# Session 36: the shipped world model fine-tuned UPDATES updates on the craft-rich store with session 33's recipe
# (finetune.sh), the whole world model learning, the reward and unlock heads reading POSITION (`outcome`: the
# transition's last Delta-token; `action`: the paper's, the control). Resumable: run it again after a kill.
#   [THREADS=N] [RUNS=DIR] [BASE=FILE] benchmarks/session36/finetune_outcome.sh NAME POSITION UPDATES [STORE]
set -euo pipefail
cd "$(dirname "$0")/../.."
NAME=$1 POSITION=$2 UPDATES=$3 STORE=${4:-runs/s33/craftmix}
RUNS=${RUNS:-runs/s36} BASE=${BASE:-checkpoints/crafter-cpu.safetensors} \
  exec benchmarks/session33/finetune.sh "$NAME" "$STORE" "$UPDATES" --reward-position "$POSITION"
