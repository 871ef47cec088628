#!/bin/bash
# Session 9: the session-7 data again (same seeds), now with unlock steps recorded.
set -e
cd "$(dirname "$0")/../.."
P=.venv/bin/python
$P -m deltasim collect --env crafter --steps 40000 --num-envs 8 --seed 3000 --epsilon 0 --agent-ckpt checkpoints/crafter-cpu.safetensors --out runs/s9/mix
$P -m deltasim collect --env crafter --steps 6000 --num-envs 8 --seed 2000 --split test --epsilon 0 --agent-ckpt checkpoints/crafter-cpu.safetensors --out runs/s9/mix
$P -m deltasim collect --env crafter --steps 40000 --num-envs 8 --seed 0 --out runs/s9/mix
$P -m deltasim collect --env crafter --steps 6000 --num-envs 8 --seed 1000 --split test --out runs/s9/random_test
echo DONE
