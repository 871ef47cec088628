#!/usr/bin/env bash
# Session 10, after after_dyna.sh: the epoch-12 agent of the extended run over 96 episodes (the best of its
# 24-episode evaluations after epoch 9), and what the dream pays by achievement (dream_unlocks.py) from the run's
# own episodes (ids >= 462: the loop's collections; the seeded ones are 0..461) for the final checkpoint and the
# shipped one (epoch 9 of the same run).
set -euo pipefail
cd "$(dirname "$0")/../.."
PY=.venv/bin/python R=benchmarks/results
while pgrep -f "after_dyna.sh" > /dev/null; do sleep 15; done
$PY benchmarks/agent_eval.py --ckpts runs/s10/ckpts/epoch_12.safetensors --episodes 96 --out $R/agent_dyna_session10_epoch12.json
for name in final:runs/s9/dyna/latest.safetensors shipped:checkpoints/crafter-cpu.safetensors; do
  $PY benchmarks/dream_unlocks.py "${name#*:}" --store runs/s9/dyna/store --first-id 462 --segments 512 \
    --out $R/dream_unlocks_session10_${name%%:*}.json > /dev/null
done
echo "POST DONE $(date)"
