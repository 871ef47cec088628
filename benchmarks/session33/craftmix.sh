#!/usr/bin/env bash
# Session 33: session 29's craft-rich store rebuilt (runs/s29 did not survive): runs/s23/agentmix
# (benchmarks/session23/collect.sh) plus 60 000 training frames of the shipped agent's play with 30-step random
# bursts and the crafting collector (`--craft-prob 1`, `deltasim.data.tool_crafts`; seed 96 000, as session 29).
# Skipped when runs/s33/craftmix.done exists. Out: runs/s33/craftmix.
#   benchmarks/session33/craftmix.sh
set -euo pipefail
cd "$(dirname "$0")/../.."
PY=.venv/bin/python S=runs/s33
mkdir -p $S
[ -e $S/craftmix.done ] && exit 0
uptime
rm -rf $S/craftmix $S/crafts
$PY -m deltasim collect --env crafter --agent-ckpt checkpoints/crafter-cpu.safetensors --epsilon 0 --threads 1 \
  --burst-length 30 --burst-rate 0.0333 --craft-prob 1 --no-progress --out $S/crafts --steps 60000 --seed 96000
cp -r runs/s23/agentmix $S/craftmix
$PY benchmarks/session21/merge_stores.py $S/craftmix $S/crafts && touch $S/craftmix.done
echo "craftmix DONE $(date)"
