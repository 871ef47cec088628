#!/usr/bin/env bash
# Session 29 (session 28's next step 2): what the dream loses at the real craft steps, for the shipped (session 28)
# file and session 22's (CKPT_OLD): the table and the wood in its decoded frames (craft_frames.py) and the unlock
# head's probability there with real and with decoded frames (head_diagnostics.py), on the test episodes with a
# craft of 80 000 fresh frames of the shipped agent's play (seeds 90 000, 91 000; craft_store.py).
#   CKPT_OLD=runs/s28/shipped_session22.safetensors benchmarks/session29/craft_probe.sh
set -euo pipefail
cd "$(dirname "$0")/../.."
PY=.venv/bin/python S=runs/s29 R=benchmarks/results
OLD=${CKPT_OLD:-runs/s28/shipped_session22.safetensors}
uptime
if [ ! -e $S/craftonly/deltasim-store.json ]; then
  a=(--env crafter --agent-ckpt checkpoints/crafter-cpu.safetensors --epsilon 0 --threads 1 --burst-length 30
     --burst-rate 0.0333 --no-progress --split test)
  $PY -m deltasim collect "${a[@]}" --out $S/crafttest --steps 20000 --seed 90000
  $PY -m deltasim collect "${a[@]}" --out $S/crafttest_b --steps 60000 --seed 91000
  $PY benchmarks/session29/craft_store.py $S/craftonly $S/crafttest $S/crafttest_b
fi
for pair in "shipped checkpoints/crafter-cpu.safetensors" "session22 $OLD"; do
  set -- $pair
  $PY benchmarks/session29/craft_frames.py "$2" --store $S/craftonly --png $R/craft_frames_session29_$1.png
  $PY benchmarks/head_diagnostics.py "$2" --store $S/craftonly --inputs real open_loop --threads 1 \
    --out $R/head_diagnostics_session29_craft.json
done
echo "craft probe DONE $(date)"
