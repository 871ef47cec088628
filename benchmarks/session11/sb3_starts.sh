#!/usr/bin/env bash
# Session 11, issue 13: SB3 PPO, 30k imagined steps from scratch, in the frozen dream of the newest-30 Dyna run's
# final checkpoint (epoch 30), dream episodes starting (a) only in the run's newest 30 episodes (the native
# agent's own play, where most achievements are still open), seeds 0 and 1, and (b) anywhere in its store (what
# agent_crafter.py does), seed 0; each scored over 96 real episodes (eval seed 1234).
set -euo pipefail
cd "$(dirname "$0")/../.."
PY=.venv/bin/python R=benchmarks/results RUN=runs/s11/newest30
for spec in newest30:0:30 newest30:1:30 all:0:0; do
  IFS=: read -r name seed newest <<< "$spec"
  uptime
  $PY benchmarks/sb3_frozen_dream.py --steps 30000 --seed "$seed" --ckpt $RUN/latest.safetensors \
    --store $RUN/store --starts-newest "$newest" --out $R/sb3_frozen_dream_session11_${name}_seed${seed}.json | tail -1 | cut -c1-300
done
echo "SB3 DONE $(date)"
