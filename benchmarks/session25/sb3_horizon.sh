#!/usr/bin/env bash
# Session 25, issue 13 item 2: SB3 PPO from scratch in the shipped dream (session 23/24's protocol: starts anywhere
# in runs/s23/agentmix, 96 real episodes at eval seed 1234) with a given dream horizon (imagined steps before an
# episode is cut and restarted from a real start; the cpu preset's is 50), scored in the real game every 15 000
# imagined steps on 32 episodes at eval seed 4321, with what the dream paid (imagined unlocks per 1 000 steps).
#   benchmarks/session25/sb3_horizon.sh HORIZON SEED [THREADS] [STEPS]
set -euo pipefail
cd "$(dirname "$0")/../.."
steps="${4:-60000}"
OUT="benchmarks/results/sb3_frozen_dream_session25_h$1_seed$2_${steps}.json" \
  bash benchmarks/session26/sb3_dream.sh "$1" 0 32 64 "$2" "${3:-1}" "$steps"  # 0 / 32 / 64: the shipped config's
