#!/usr/bin/env bash
# Session 14, issue 13 item 2: SB3 PPO from scratch, 30 000 imagined steps in the shipped (session 14) dream, starts
# anywhere in runs/s14/mix, seeds 0 and 1 side by side (one thread each), 96 real episodes at eval seed 1234.
set -uo pipefail
cd "$(dirname "$0")/../.."
uptime
for s in 0 1; do
  .venv/bin/python benchmarks/sb3_frozen_dream.py --steps 30000 --seed $s --ckpt checkpoints/crafter-cpu.safetensors \
    --store runs/s14/mix --threads 1 --out benchmarks/results/sb3_frozen_dream_session14_seed$s.json \
    > runs/s14/sb3_seed$s.log 2>&1 &
done
wait; echo "DONE $(date)"
