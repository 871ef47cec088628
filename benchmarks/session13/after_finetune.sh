#!/usr/bin/env bash
# Session 13: everything measured on the two fine-tuned world models of finetune_wm.sh (wm_events: event-balanced
# batches; wm_uniform: the control), two jobs at a time on the two cores (one thread each):
#   1. the shipped agent trained in each frozen dream (frozen.sh; 96 real episodes each);
#   2. game against dream from the same live states (option_pay.py, the shipped file's states and seed);
#   3. open-loop rollout fidelity on random play (runs/s13/random, test split), shipped beside wm_events.
set -uo pipefail
cd "$(dirname "$0")/../.."
PY=.venv/bin/python R=benchmarks/results S=benchmarks/session13
until [ -f runs/s13/wm_events.safetensors ] && [ -f runs/s13/wm_uniform.safetensors ]; do sleep 20; done
echo "fine-tunes done $(date)"; uptime
$S/frozen.sh events runs/s13/wm_events.safetensors 150 1 > runs/s13/frozen_events.log 2>&1 &
$S/frozen.sh uniform runs/s13/wm_uniform.safetensors 150 1 > runs/s13/frozen_uniform.log 2>&1 &
wait; echo "agents done $(date)"
for n in events uniform; do
  $PY benchmarks/option_pay.py runs/s13/wm_$n.safetensors --samples 2 --threads 1 \
    --out $R/option_pay_session13_wm_$n.json > runs/s13/option_pay_$n.log 2>&1 &
done
wait; echo "option pay done $(date)"
$PY benchmarks/rollout_fidelity.py checkpoints/crafter-cpu.safetensors --store runs/s13/random --threads 1 \
  --out $R/rollout_fidelity_random_data_s13_shipped.json --png $R/rollout_fidelity_random_data_s13_shipped.png \
  > runs/s13/rf_shipped.log 2>&1 &
$PY benchmarks/rollout_fidelity.py runs/s13/wm_events.safetensors --store runs/s13/random --threads 1 \
  --out $R/rollout_fidelity_random_data_s13_events.json --png $R/rollout_fidelity_random_data_s13_events.png \
  > runs/s13/rf_events.log 2>&1 &
wait; echo "ALL DONE $(date)"
