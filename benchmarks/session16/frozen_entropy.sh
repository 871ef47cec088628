#!/usr/bin/env bash
# Session 16, issue 13: session 15's suggestion 1. The shipped agent presses sleep in ~0.4% of its awake steps
# (benchmarks/session16/sleep_and_deaths.py) and wakes up in 15% of real episodes, while SB3 PPO in the same
# dream wakes in 99%.
# Does a larger entropy bonus let it find sleep? The shipped agent warm-started in its own frozen dream (the
# session-15 world model), 30-step rollouts, starts anywhere in runs/s14/mix, UPDATES updates at each entropy
# weight, then 96 real episodes at eval seed 1234. One thread.
#   benchmarks/session16/frozen_entropy.sh UPDATES SEED WEIGHT [WEIGHT ...]
set -euo pipefail
cd "$(dirname "$0")/../.."
U=$1 S=$2; shift 2
for W in "$@"; do
  uptime
  .venv/bin/python benchmarks/agent_frozen_dream.py --ckpt checkpoints/crafter-cpu.safetensors \
    --init-from checkpoints/crafter-cpu.safetensors --store runs/s14/mix --horizon 30 --updates "$U" \
    --entropy-weight "$W" --unlocked-input --seed "$S" --threads 1 \
    --save "runs/s16/ent${W}_seed$S.agent.safetensors" \
    --out "benchmarks/results/agent_frozen_dream_session16_ent${W}_seed$S.json" 2>/dev/null
  echo "W=$W DONE $(date)"
done
