#!/usr/bin/env bash
# Session 21: the whole candidate of sessions 19-21 from scratch (~45 min on this machine, both cores):
#  1. session 20's store runs/s19/agentmix: the shipped agent with 30-step random bursts at rate 1/30, 2 x 30 000
#     training frames (seeds 0 and 1000) and 3 000 + 6 000 test frames (seeds 70 000, 71 000), collected side by
#     side into two stores and merged; and 4 000 random-play test frames (seed 80 000) in
#     runs/s19/random, and 4 000 training ones (seed 81 000) for rollout_fidelity's mean frame;
#  2. focus5: 1 200 decoder-only updates with the player's tiles weighted 5x (finetune_decoder.sh), swapped into
#     the shipped file (runs/s19/focus5.safetensors);
#  3. every: 1 200 world-model updates from the shipped file with every event as unlock target;
#     every_focus5: the same from focus5 (its decoded frames as inputs). 2 and 3's `every` run side by side.
# Each step is skipped when its output exists; the trainers resume after a kill.
#   benchmarks/session21/build_candidate.sh
set -euo pipefail
cd "$(dirname "$0")/../.."
PY=.venv/bin/python S=runs/s19
mkdir -p $S
collect() {  # OUT TRAIN_SEED TEST_STEPS TEST_SEED
  local a=(--env crafter --agent-ckpt checkpoints/crafter-cpu.safetensors --epsilon 0 --out "$1" --threads 1
           --burst-length 30 --burst-rate 0.0333 --no-progress)
  $PY -m deltasim collect "${a[@]}" --steps 30000 --seed "$2"
  $PY -m deltasim collect "${a[@]}" --steps "$3" --seed "$4" --split test
}
if [ ! -e $S/agentmix.done ]; then
  rm -rf $S/agentmix $S/agentmix_b $S/random
  collect $S/agentmix 0 3000 70000 > $S/collect_a.log 2>&1 &
  collect $S/agentmix_b 1000 6000 71000 > $S/collect_b.log 2>&1
  wait
  $PY -m deltasim collect --env crafter --steps 4000 --split test --seed 80000 --out $S/random --no-progress
  $PY -m deltasim collect --env crafter --steps 4000 --seed 81000 --out $S/random --no-progress  # its mean frame
  $PY benchmarks/session21/merge_stores.py $S/agentmix $S/agentmix_b && touch $S/agentmix.done
fi
[ -e $S/every.safetensors ] || benchmarks/session19/finetune_events.sh every every 1200 > $S/every.log 2>&1 &
[ -e $S/focus5.tok.safetensors ] || benchmarks/session19/finetune_decoder.sh focus5 5 1200
[ -e $S/focus5.safetensors ] || $PY benchmarks/session19/swap_decoder.py $S/focus5.tok.safetensors \
  checkpoints/crafter-cpu.safetensors $S/focus5.safetensors
wait
[ -e $S/every_focus5.safetensors ] || BASE=$S/focus5.safetensors THREADS=2 \
  benchmarks/session19/finetune_events.sh every_focus5 every 1200
echo "candidate built: $S/every_focus5.safetensors ($(date))"
