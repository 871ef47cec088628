#!/usr/bin/env bash
# Session 15, issue 13: SB3 PPO in the shipped dream learns to sleep (wake up in 99% of real episodes) while the
# native agent does not (6%); a first table pays within ~10 steps but a sleeper two points short is paid after
# ~22, so: the shipped agent warm-started in its own frozen dream (session 14's world model) with 50-step
# rollouts (session 14: 30), 10x the entropy weight, starts anywhere in runs/s14/mix, then 96 real episodes at
# eval seed 1234. One thread.
#   benchmarks/session15/frozen_h50.sh [UPDATES] [SEED]
set -euo pipefail
cd "$(dirname "$0")/../.."
U=${1:-100} S=${2:-0}
uptime
.venv/bin/python benchmarks/agent_frozen_dream.py --ckpt checkpoints/crafter-cpu.safetensors \
  --init-from checkpoints/crafter-cpu.safetensors --store runs/s14/mix --horizon 50 --updates "$U" \
  --entropy-weight 0.01 --seed "$S" --curve-every $((U / 2)) --threads 1 \
  --save "runs/s15/h50_seed$S.agent.safetensors" \
  --out "benchmarks/results/agent_frozen_dream_session15_h50_seed$S.json" 2>/dev/null
echo "DONE $(date)"
