#!/usr/bin/env bash
# Session 23: runs/s19 did not survive, so a new store for what builds on the shipped file: runs/s23/agentmix, the
# shipped (session 22) agent with 30-step random bursts at rate 1/30 as in session 21's store (build_candidate.sh),
# 2 x 25 000 training frames (seeds 2000, 3000) and 2 x 2 000 test frames (seeds 72 000, 73 000), collected side by
# side (one thread each) into two stores and merged. Skipped when runs/s23/agentmix.done exists.
#   benchmarks/session23/collect.sh
set -euo pipefail
cd "$(dirname "$0")/../.."
PY=.venv/bin/python S=runs/s23
mkdir -p $S
[ -e $S/agentmix.done ] && exit 0
collect() {  # OUT TRAIN_SEED TEST_SEED
  local a=(--env crafter --agent-ckpt checkpoints/crafter-cpu.safetensors --epsilon 0 --out "$1" --threads 1
           --burst-length 30 --burst-rate 0.0333 --no-progress)
  $PY -m deltasim collect "${a[@]}" --steps 25000 --seed "$2"
  $PY -m deltasim collect "${a[@]}" --steps 2000 --seed "$3" --split test
}
rm -rf $S/agentmix $S/agentmix_b
uptime
collect $S/agentmix 2000 72000 > $S/collect_a.log 2>&1 &
collect $S/agentmix_b 3000 73000 > $S/collect_b.log 2>&1
wait
$PY benchmarks/session21/merge_stores.py $S/agentmix $S/agentmix_b && touch $S/agentmix.done
echo "store done $(date)"
