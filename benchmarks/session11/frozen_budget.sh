#!/usr/bin/env bash
# Session 11, issue 13: does the native actor-critic still improve in its own dream with more budget? The epoch-30
# agent of the newest-30 run, warm-started in that run's frozen epoch-30 dream (starts in the newest 30 episodes
# of its store, as in the run), for 72k more imagined steps: (a) 300 updates of 16 rollouts (the run's batch),
# (b) 99 updates of 48; imagined return per update, real score every ~24k imagined steps on 16 episodes (eval
# seed 4321) and at the end over 96 (eval seed 1234; the epoch-30 agent itself: 1.93% [1.61, 2.11]).
set -euo pipefail
cd "$(dirname "$0")/../.."
PY=.venv/bin/python R=benchmarks/results RUN=runs/s11/newest30
for spec in 16:300:100 48:99:33; do
  IFS=: read -r batch updates every <<< "$spec"
  uptime
  $PY benchmarks/agent_frozen_dream.py --ckpt $RUN/latest.safetensors --init-from $RUN/latest.safetensors \
    --store $RUN/store --starts-newest 30 --batch "$batch" --updates "$updates" --curve-every "$every" \
    --threads 2 --out $R/agent_frozen_dream_session11_batch$batch.json 2>/dev/null | cut -c1-400
done
echo "FROZEN DONE $(date)"
