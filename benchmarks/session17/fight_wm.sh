#!/usr/bin/env bash
# Session 17: the shipped world model fine-tuned UPDATES more updates on STORE (a quarter of each batch centred on
# an unlock or episode end, as it was trained), put beside the shipped agent (runs/s17/NAME.safetensors); then
# whether its dream pays fighting a zombie (zombie_fight_pay.py), and the shipped agent trained AGENT_UPDATES more
# updates in it, scored at eval seeds 999 and 1234 (agent_frozen_dream.py; AGENT_UPDATES 0: no agent).
#   benchmarks/session17/fight_wm.sh NAME STORE [UPDATES] [AGENT_UPDATES] [THREADS]
set -euo pipefail
cd "$(dirname "$0")/../.."
NAME=$1 STORE=$2 UPDATES=${3:-600} AGENT_UPDATES=${4:-150} THREADS=${5:-1}
PY=.venv/bin/python
uptime
$PY train_world_model.py --data "$STORE" --preset cpu --achievement-memory \
  --init-from checkpoints/crafter-cpu.safetensors --init-components tokenizer world_model \
  --tokenizer-steps 0 --world-model-steps "$UPDATES" --event-fraction 0.25 --eval-every 300 \
  --out "runs/s17/$NAME.wm.safetensors" --threads "$THREADS" --no-progress
$PY benchmarks/session9/combine.py "runs/s17/$NAME.wm.safetensors" checkpoints/crafter-cpu.safetensors \
  "runs/s17/$NAME.safetensors"
$PY benchmarks/session17/zombie_fight_pay.py "runs/s17/$NAME.safetensors" --threads "$THREADS" \
  --out "benchmarks/results/zombie_fight_pay_session17_$NAME.json"
[ "$AGENT_UPDATES" -gt 0 ] && $PY benchmarks/agent_frozen_dream.py --ckpt "runs/s17/$NAME.safetensors" --init-from checkpoints/crafter-cpu.safetensors \
  --store "$STORE" --updates "$AGENT_UPDATES" --eval-seeds 999 1234 --threads "$THREADS" \
  --save "runs/s17/$NAME.agent.safetensors" --out "benchmarks/results/agent_frozen_dream_session17_$NAME.json"
echo "$NAME DONE $(date)"
