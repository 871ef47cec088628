#!/usr/bin/env bash
# Session 13, issue 13: session 12's suggestion run as the Dyna loop. The shipped checkpoint (world model with
# achievement memory + shipped agent) warm-starts the loop on session 12's store (runs/s12/mix,
# benchmarks/session12/collect.sh); every epoch collects 1500 real agent steps with 10% uniform random actions,
# makes 100 world-model updates (the world model is corrected where the agent goes) and 40 actor-critic updates
# with 30-step rollouts, 10x the entropy bonus and the unlocked-achievement input. Two seeds run side by side,
# one thread each. Session 13 started both and stopped them in epoch 2 (after ~25 min; epoch 1 took ~19 min
# while the token and decoded-frame caches filled) to free the cores for option_pay.py and the event-balanced world
# models; run again with the same RUN to resume.
#   benchmarks/session13/dyna.sh RUN SEED EPOCHS      # run again with the same RUN to resume it
set -euo pipefail
cd "$(dirname "$0")/../.."
RUN=$1 SEED=$2 EPOCHS=$3
PY=.venv/bin/python
uptime
if [ -f "$RUN/config.json" ]; then
  $PY train_agent.py --resume "$RUN" --epochs "$EPOCHS" --threads 1 --no-progress
else
  $PY train_agent.py --init-from checkpoints/crafter-cpu.safetensors --init-store runs/s12/mix --run-dir "$RUN" \
    --seed "$SEED" --collect-steps 1500 --tokenizer-steps 0 --world-model-steps 100 --agent-updates 40 \
    --agent-horizon 30 --entropy-weight 0.01 --agent-unlocked-input --collect-epsilon 0.1 \
    --eval-every 3 --eval-episodes 24 --epochs "$EPOCHS" --threads 1 --no-progress
fi
echo "$RUN DONE $(date)"
