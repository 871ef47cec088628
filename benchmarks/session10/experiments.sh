#!/usr/bin/env bash
# Session 10, issue 13: SB3 PPO from scratch in the final frozen dream of the extended Dyna run scored 2.38% in
# agent_crafter.py (seed 0); two more seeds of the same (30k imagined steps), then the native actor-critic from
# scratch in the same frozen dream (300 updates) to see whether a fresh native agent escapes the shipped lineage's
# sapling-and-plant policy.
set -euo pipefail
cd "$(dirname "$0")/../.."
PY=.venv/bin/python R=benchmarks/results CKPT=runs/s10/final_epoch22.safetensors STORE=runs/s9/dyna/store
while pgrep -f "session10/post.sh" > /dev/null; do sleep 15; done
for seed in 1 2; do
  $PY benchmarks/sb3_frozen_dream.py --ckpt $CKPT --store $STORE --steps 30000 --seed $seed --episodes 96 \
    --threads 2 --out $R/sb3_frozen_dream_session10_seed$seed.json
  echo "SB3 SEED $seed DONE $(date)"
done
$PY benchmarks/agent_frozen_dream.py --seed 0 --updates 300 --ckpt $CKPT --store $STORE --threads 2 \
  --out $R/agent_frozen_dream_session10_scratch.json
echo "NATIVE SCRATCH DONE $(date)"
