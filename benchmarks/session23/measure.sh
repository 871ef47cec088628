#!/usr/bin/env bash
# Session 23: the dreams of the shipped file and of the continued Dyna run's epochs 4 and 12
# (session23/dyna_continue.sh runs/s23/dyna 2 12 1, its epoch files copied as each epoch finished) on the same 512
# held-out segments of runs/s23/agentmix's test episodes, and the shipped file re-scored on 96 real episodes at
# eval seeds 1234 and 999 (side by side; agent_eval.py runs on one thread). Skips results that exist.
#   benchmarks/session23/measure.sh
set -euo pipefail
cd "$(dirname "$0")/../.."
PY=.venv/bin/python R=benchmarks/results
uptime
rollout() {  # CKPT NAME
  [ -e $R/rollout_fidelity_agent_data_s23_$2.json ] || $PY benchmarks/rollout_fidelity.py "$1" --store runs/s23/agentmix \
    --threads 1 --out $R/rollout_fidelity_agent_data_s23_$2.json --png $R/rollout_fidelity_agent_data_s23_$2.png
}
rollout checkpoints/crafter-cpu.safetensors shipped
for E in 12 4; do rollout runs/s23/dyna/epoch_$E.safetensors dyna_e$E; done
for SEED in 1234 999; do
  [ -e $R/agent_eval_session23_shipped_seed$SEED.json ] || $PY benchmarks/agent_eval.py \
    --ckpts checkpoints/crafter-cpu.safetensors --seed $SEED --out $R/agent_eval_session23_shipped_seed$SEED.json &
done
wait
echo "measure DONE $(date)"
