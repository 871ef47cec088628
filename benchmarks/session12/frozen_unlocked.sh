#!/usr/bin/env bash
# Session 12, issue 13: frozen_sleep.sh's run (horizon 30, entropy weight 0.01, 150 updates, shipped warm start and
# dream, runs/s12/mix starts) with the policy also reading the episode's unlocked achievements (--unlocked-input:
# the dream's achievement memory in training, the real env's info in evaluation; gained at zero by the warm start).
# Input weights learn at ActorCriticConfig.unlocked_lr_scale (100) x the base lr (the first run, before that field, had 1x).
#   benchmarks/session12/frozen_unlocked.sh NAME [SEED]
set -euo pipefail
cd "$(dirname "$0")/../.."
NAME=$1 SEED=${2:-0}
PY=.venv/bin/python R=benchmarks/results
uptime
$PY benchmarks/agent_frozen_dream.py --ckpt checkpoints/crafter-cpu.safetensors \
  --init-from checkpoints/crafter-cpu.safetensors --store runs/s12/mix --horizon 30 --updates 150 \
  --entropy-weight 0.01 --unlocked-input --seed "$SEED" --curve-every 50 --threads 2 \
  --save "runs/s12/$NAME.safetensors" --out "$R/agent_frozen_dream_session12_$NAME.json" 2>/dev/null
echo "$NAME DONE $(date)"
