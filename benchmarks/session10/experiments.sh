#!/usr/bin/env bash
# Session 10, issue 13: SB3 PPO from scratch in the final frozen dream of the extended Dyna run scored 2.38% in
# agent_crafter.py (seed 0); two more seeds of the same (30k imagined steps). (A native actor-critic from scratch
# in the same dream, `agent_frozen_dream.py --updates 300`, was planned after them and not run, for time.)
set -euo pipefail
cd "$(dirname "$0")/../.."
PY=.venv/bin/python R=benchmarks/results CKPT=runs/s10/final_epoch22.safetensors STORE=runs/s9/dyna/store
while pgrep -f "session10/post.sh" > /dev/null; do sleep 15; done
for seed in 1 2; do
  $PY benchmarks/sb3_frozen_dream.py --ckpt $CKPT --store $STORE --steps 30000 --seed $seed --episodes 96 \
    --threads 2 --out $R/sb3_frozen_dream_session10_seed$seed.json
  echo "SB3 SEED $seed DONE $(date)"
done
