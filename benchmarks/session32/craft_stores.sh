#!/usr/bin/env bash
# Session 32: runs/ did not survive, so new craft stores for session 30's table probe (table_probe.py): the shipped
# agent's play with 30-step random bursts (as session 29's craft_probe.sh), test splits; the episodes holding a table
# or a wood tool copied out by session29/craft_store.py: runs/s32/craftonly (seeds 90 000 + 91 000, 20 000 + 30 000
# frames: the probes' test set) and runs/s32/crafttrain (seed 92 000, 40 000 frames: the probes' training set).
#   benchmarks/session32/craft_stores.sh
set -euo pipefail
cd "$(dirname "$0")/../.."
PY=.venv/bin/python S=runs/s32
a=(--env crafter --agent-ckpt checkpoints/crafter-cpu.safetensors --epsilon 0 --threads 1 --burst-length 30
   --burst-rate 0.0333 --no-progress --split test)
if [ ! -e $S/craftonly/deltasim-store.json ]; then
  rm -rf $S/crafttest_a $S/crafttest_b
  $PY -m deltasim collect "${a[@]}" --out $S/crafttest_a --steps 20000 --seed 90000
  $PY -m deltasim collect "${a[@]}" --out $S/crafttest_b --steps 30000 --seed 91000
  $PY benchmarks/session29/craft_store.py $S/craftonly $S/crafttest_a $S/crafttest_b
fi
if [ ! -e $S/crafttrain/deltasim-store.json ]; then
  rm -rf $S/crafttrain_a
  $PY -m deltasim collect "${a[@]}" --out $S/crafttrain_a --steps 40000 --seed 92000
  $PY benchmarks/session29/craft_store.py $S/crafttrain $S/crafttrain_a
fi
echo "craft stores DONE $(date)"
