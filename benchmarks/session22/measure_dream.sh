#!/usr/bin/env bash
# Session 22: the shipped file's dream (session 22's fighting Dyna run) on held-out agent play (runs/s19/agentmix
# test: session 15's agent with random bursts), and from live states of 64 unseen worlds played by its own agent
# beside session 15's file's dream from the very same states and actions (event_ceiling.py; paired by
# session21/paired_recall.py on the arrays).
#   benchmarks/session22/measure_dream.sh      # after confirm.sh (which extracts runs/s22/session15.safetensors)
set -euo pipefail
cd "$(dirname "$0")/../.."
PY=.venv/bin/python R=benchmarks/results
uptime
$PY benchmarks/rollout_fidelity.py checkpoints/crafter-cpu.safetensors --store runs/s19/agentmix \
  --out $R/rollout_fidelity_agent_data_s22_shipped.json --png $R/rollout_fidelity_agent_data_s22_shipped.png
$PY benchmarks/rollout_fidelity.py runs/s22/session15.safetensors --store runs/s19/agentmix \
  --out $R/rollout_fidelity_agent_data_s22_session15file.json --png $R/rollout_fidelity_agent_data_s22_session15file.png
uptime
$PY benchmarks/event_ceiling.py checkpoints/crafter-cpu.safetensors --envs 64 --extra-ckpts runs/s22/session15.safetensors \
  --arrays runs/s22_arrays --out $R/event_ceiling_session22.json
$PY benchmarks/session21/paired_recall.py runs/s22_arrays --out $R/event_ceiling_session22_paired.json
echo "DONE $(date)"; uptime
