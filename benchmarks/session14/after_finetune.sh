#!/usr/bin/env bash
# Session 14: the two fine-tuned world models of finetune_wm.sh (wm_uniform: uniform batches; wm_events_undone:
# event-balanced batches, prior undone), both on runs/s14/mix, two jobs at a time (one thread each):
#   1. game against dream from the same live states (option_pay.py): does the dream now pay a first table?
#   2. the shipped agent trained in each frozen dream (frozen.sh; 96 real episodes each).
set -uo pipefail
cd "$(dirname "$0")/../.."
PY=.venv/bin/python R=benchmarks/results S=benchmarks/session14
until [ -f runs/s14/wm_uniform.safetensors ] && [ -f runs/s14/wm_events_undone.safetensors ]; do sleep 20; done
echo "fine-tunes done $(date)"; uptime
for n in uniform events_undone; do
  $PY benchmarks/option_pay.py runs/s14/wm_$n.safetensors --samples 2 --threads 1 \
    --out $R/option_pay_session14_wm_$n.json > runs/s14/option_pay_$n.log 2>&1 &
done
wait; echo "option pay done $(date)"
$S/frozen.sh uniform runs/s14/wm_uniform.safetensors 150 1 > runs/s14/frozen_uniform.log 2>&1 &
$S/frozen.sh events_undone runs/s14/wm_events_undone.safetensors 150 1 > runs/s14/frozen_events_undone.log 2>&1 &
wait; echo "ALL DONE $(date)"
