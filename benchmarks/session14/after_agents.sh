#!/usr/bin/env bash
# Session 14, after after_finetune.sh: open-loop rollout fidelity on random play (runs/s13/random, test split;
# issue 12 item 4) for both fine-tuned world models, then the frozen-dream agents again at seed 1.
set -uo pipefail
cd "$(dirname "$0")/../.."
PY=.venv/bin/python R=benchmarks/results S=benchmarks/session14
until grep -q "ALL DONE" runs/s14/after.log; do sleep 20; done
uptime
for n in uniform events_shift; do
  $PY benchmarks/rollout_fidelity.py runs/s14/wm_$n.safetensors --store runs/s13/random --threads 1 \
    --out $R/rollout_fidelity_random_data_s14_$n.json --png $R/rollout_fidelity_random_data_s14_$n.png \
    > runs/s14/rf_$n.log 2>&1 &
done
wait; echo "rollout fidelity done $(date)"
SEED=1 $S/frozen.sh uniform_seed1 runs/s14/wm_uniform.safetensors 150 1 > runs/s14/frozen_uniform_seed1.log 2>&1 &
SEED=1 $S/frozen.sh events_shift_seed1 runs/s14/wm_events_shift.safetensors 150 1 > runs/s14/frozen_events_shift_seed1.log 2>&1 &
wait; echo "ALL DONE $(date)"
