#!/usr/bin/env bash
# Session 25, issue 13 item 2: sb3_horizon_entropy.sh with longer PPO rollouts between updates (--n-steps per env,
# 8 envs; the cpu preset's are 32 steps, 256 samples per update, batch 64) and a larger minibatch, as SB3's Atari
# PPO settings do (128 steps x 8 envs, batch 256), against the noise of imagined rewards.
#   benchmarks/session25/sb3_rollouts.sh HORIZON ENT_COEF N_STEPS BATCH SEED [THREADS] [STEPS]
set -euo pipefail
cd "$(dirname "$0")/../.."
steps="${7:-90000}"
OUT="benchmarks/results/sb3_frozen_dream_session25_h$1_ent$2_n$3_b$4_seed$5_${steps}.json" \
  bash benchmarks/session26/sb3_dream.sh "$1" "$2" "$3" "$4" "$5" "${6:-1}" "$steps"
