#!/usr/bin/env bash
# Session 26, issue 13 item 2: SB3 PPO trained in the shipped dream (`sb3_frozen_dream.py`, starts anywhere in
# runs/s23/agentmix, 8 dream envs, 96 real episodes at eval seed 1234, a 32-episode curve every 15 000 steps) with
# every PPO setting session 25 varied on the command line: more seeds of its recipe (15 / 0.01 / 128 / 256) and the
# ablations that say which of its three changes matters.
#   [OUT=path.json] [CKPT=file] benchmarks/session26/sb3_dream.sh HORIZON ENT_COEF N_STEPS BATCH SEED [THREADS] [STEPS]
# CKPT (default the shipped file) is the dream's checkpoint (session 27: the shipped one with a new decoder).
# (session 25's sb3_horizon.sh, sb3_horizon_entropy.sh and sb3_rollouts.sh call it with their own OUT names).
set -euo pipefail
cd "$(dirname "$0")/../.."
uptime
steps="${7:-90000}"
.venv/bin/python benchmarks/sb3_frozen_dream.py --steps "$steps" --seed "$5" --ckpt "${CKPT:-checkpoints/crafter-cpu.safetensors}" \
  --store runs/s23/agentmix --threads "${6:-1}" --dream-horizon "$1" --ent-coef "$2" --n-steps "$3" --batch-size "$4" \
  --curve-every 15000 --curve-episodes 32 \
  --out "${OUT:-benchmarks/results/sb3_frozen_dream_session26_h$1_ent$2_n$3_b$4_seed$5_${steps}.json}"
echo "SB3 in the dream: horizon $1 entropy $2 n_steps $3 batch $4 seed $5 DONE $(date)"
