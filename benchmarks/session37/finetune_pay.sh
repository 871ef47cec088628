#!/usr/bin/env bash
# Session 37: the shipped world model fine-tuned UPDATES updates on the craft-rich store with session 33's recipe
# (finetune.sh), the whole world model learning, its Δ-tokens drawn given the pay (`--frames-given-pay`: a zero pay
# input at the start). Its control is session 36's `full_action` (the same recipe and updates without the pay input).
# Resumable: run it again after a kill.
#   [THREADS=N] [RUNS=DIR] [BASE=FILE] benchmarks/session37/finetune_pay.sh NAME UPDATES [STORE]
set -euo pipefail
cd "$(dirname "$0")/../.."
NAME=$1 UPDATES=$2 STORE=${3:-runs/s33/craftmix}
RUNS=${RUNS:-runs/s37} BASE=${BASE:-checkpoints/crafter-cpu.safetensors} \
  exec benchmarks/session33/finetune.sh "$NAME" "$STORE" "$UPDATES" --frames-given-pay
