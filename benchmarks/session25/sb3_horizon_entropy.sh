#!/usr/bin/env bash
# Session 25, issue 13 item 2: sb3_horizon.sh with PPO's entropy bonus (SB3's ent_coef; PPO's default is 0), to see
# whether it keeps PPO improving in the dream past the 30-60k imagined steps where it falls without one.
#   benchmarks/session25/sb3_horizon_entropy.sh HORIZON ENT_COEF SEED [THREADS] [STEPS]
set -euo pipefail
cd "$(dirname "$0")/../.."
steps="${5:-90000}"
OUT="benchmarks/results/sb3_frozen_dream_session25_h$1_ent$2_seed$3_${steps}.json" \
  bash benchmarks/session26/sb3_dream.sh "$1" "$2" 32 64 "$3" "${4:-1}" "$steps"  # 32 / 64: the shipped config's
