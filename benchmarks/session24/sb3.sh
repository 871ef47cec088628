#!/usr/bin/env bash
# Session 24, issue 13 item 2: SB3 PPO from scratch in the shipped dream, session 23's protocol (session23/sb3.sh:
# 30 000 imagined steps, starts anywhere in runs/s23/agentmix, 96 real episodes at eval seed 1234), with the policy
# also observing the achievements unlocked so far (--unlocked-input: MultiInputPolicy).
#   benchmarks/session24/sb3.sh SEED [THREADS] [STEPS]
set -euo pipefail
cd "$(dirname "$0")/../.."
uptime
steps="${3:-30000}"
suffix=$([ "$steps" = 30000 ] && echo "" || echo "_${steps}")
.venv/bin/python benchmarks/sb3_frozen_dream.py --steps "$steps" --seed "$1" --ckpt checkpoints/crafter-cpu.safetensors \
  --store runs/s23/agentmix --threads "${2:-1}" --unlocked-input \
  --out "benchmarks/results/sb3_frozen_dream_session24_unlocked_seed$1${suffix}.json"
echo "SB3 unlocked seed $1 DONE $(date)"
