#!/usr/bin/env bash
# Session 25, issue 13 item 2: sb3_horizon.sh with PPO's entropy bonus (SB3's ent_coef; PPO's default is 0), to see
# whether it keeps PPO improving in the dream past the 30-60k imagined steps where it falls without one.
#   benchmarks/session25/sb3_horizon_entropy.sh HORIZON ENT_COEF SEED [THREADS] [STEPS]
set -euo pipefail
cd "$(dirname "$0")/../.."
uptime
steps="${5:-90000}"
.venv/bin/python benchmarks/sb3_frozen_dream.py --steps "$steps" --seed "$3" --ckpt checkpoints/crafter-cpu.safetensors \
  --store runs/s23/agentmix --threads "${4:-1}" --dream-horizon "$1" --ent-coef "$2" --curve-every 15000 \
  --curve-episodes 32 --out "benchmarks/results/sb3_frozen_dream_session25_h$1_ent$2_seed$3_${steps}.json"
echo "SB3 horizon $1 entropy $2 seed $3 DONE $(date)"
