#!/usr/bin/env bash
# Session 23, issue 12 item 4 (session 22's next step 1): the every-event world model finds fewer health losses
# (agent play: negative-reward recall 0.30 -> 0.16). Is it the every-event unlock targets, or the fine-tuning on
# agent-only play? Session 15's file (shipped until session 22, trained with `first` targets on random-burst
# mixes) fine-tuned 1 200 more updates on session 23's store of the shipped agent's play (runs/s23/agentmix,
# session23/collect.sh) twice, with `first` targets (the control) and with `every` targets, side by side on one
# thread each (session19/finetune_events.sh); then all three files' dreams on the same store's held-out test
# episodes (rollout_fidelity.py, 512 segments). Resumable: run it again after a kill.
#   benchmarks/session23/event_control.sh [first|every|measure|all]
set -euo pipefail
cd "$(dirname "$0")/../.."
PY=.venv/bin/python S=runs/s23 R=benchmarks/results
[ -e $S/session15.safetensors ] || git show f45e2b7:checkpoints/crafter-cpu.safetensors > $S/session15.safetensors
finetune() { [ -e $S/$1.safetensors ] || BASE=$S/session15.safetensors OUT_DIR=$S \
  benchmarks/session19/finetune_events.sh "$1" "$1" 1200 runs/s23/agentmix > $S/$1.log 2>&1; }
measure() {
  for f in session15 first every; do
    [ -e $R/rollout_fidelity_agent_data_s23_$f.json ] || $PY benchmarks/rollout_fidelity.py $S/$f.safetensors \
      --store runs/s23/agentmix --threads "${THREADS:-1}" --out $R/rollout_fidelity_agent_data_s23_$f.json \
      --png $R/rollout_fidelity_agent_data_s23_$f.png
  done
}
case "${1:-all}" in
  first|every) finetune "$1" ;;
  measure) measure ;;
  all) finetune first & finetune every; wait; measure ;;
esac
echo "event_control ${1:-all} DONE $(date)"
