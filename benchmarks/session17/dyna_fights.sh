#!/usr/bin/env bash
# Session 17, issue 13: session 15's Dyna recipe (benchmarks/session15/dyna.sh: warm start from the shipped
# checkpoint, 1500 real steps per epoch with 30-step random bursts, 100 event-balanced world-model updates, 40
# actor-critic updates with 30-step rollouts) on session 17's fight store (runs/s17/fightstore: session 15's run
# store plus 48 000 steps of fights, collect_fights.py), and its collection fights every zombie that stands next to
# the agent (--collect-fight-prob 1), so that each epoch's world model sees more kills.
#   benchmarks/session17/dyna_fights.sh RUN SEED EPOCHS [THREADS]   # run again with the same RUN to resume it
set -euo pipefail
cd "$(dirname "$0")/../.."
RUN=$1 SEED=$2 EPOCHS=$3 T=${4:-1}
PY=.venv/bin/python
uptime
if [ -f "$RUN/config.json" ]; then
  $PY train_agent.py --resume "$RUN" --epochs "$EPOCHS" --threads "$T" --no-progress
else
  $PY train_agent.py --init-from checkpoints/crafter-cpu.safetensors --init-store runs/s17/fightstore \
    --run-dir "$RUN" --seed "$SEED" --collect-steps 1500 --tokenizer-steps 0 --world-model-steps 100 \
    --agent-updates 40 --agent-horizon 30 --entropy-weight 0.01 --agent-unlocked-input --collect-epsilon 0 \
    --collect-burst-length 30 --collect-burst-rate 0.0333 --collect-fight-prob 1 --event-fraction 0.25 \
    --eval-every 3 --eval-episodes 24 --epochs "$EPOCHS" --threads "$T" --no-progress
fi
echo "$RUN DONE $(date)"
