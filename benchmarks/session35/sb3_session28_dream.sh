#!/usr/bin/env bash
# Session 35 (session 34's next step 2): SB3 PPO in session 28's dream again, session 25's recipe, now with the
# per-episode records that pair it with the shipped dream's seeds (`session34/sb3_pooled.py --against`).
# S28 is session 28's shipped file (`git show 81acd33:checkpoints/crafter-cpu.safetensors > FILE`).
#   S28=runs/s34/s28_shipped.safetensors benchmarks/session35/sb3_session28_dream.sh SEED [SEED ...]
set -euo pipefail
cd "$(dirname "$0")/../.."
for s in "$@"; do
  CKPT=$S28 OUT=benchmarks/results/sb3_frozen_dream_session35_s28_h15_ent0.01_n128_b256_seed${s}_90000.json \
    benchmarks/session26/sb3_dream.sh 15 0.01 128 256 "$s" 1
done
