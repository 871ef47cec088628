#!/usr/bin/env bash
# Session 26, issue 13 item 3: the equal-steps control for session 25's dream recipe. SB3 PPO with the recipe's
# settings (128 steps x 8 envs per update, batch 256, entropy 0.01) trained on the real game for as many real
# steps as the dream runs imagine, scored on the same 96 episodes (eval seed 1234).
#   benchmarks/session26/ppo_real_recipe.sh SEED [THREADS] [STEPS]
set -euo pipefail
cd "$(dirname "$0")/../.."
uptime
steps="${3:-90000}"
.venv/bin/python benchmarks/session24/ppo_real.py --seed "$1" --threads "${2:-1}" --steps "$steps" \
  --n-steps 128 --batch-size 256 --ent-coef 0.01 \
  --out "benchmarks/results/ppo_real_session26_ent0.01_n128_b256_seed$1_${steps}.json"
echo "PPO real recipe seed $1 DONE $(date)"
