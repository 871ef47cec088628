#!/usr/bin/env bash
# Session 12: a fresh store (session 11's runs/ did not survive): session 9's recipe, same seeds, with unlock steps.
set -e
cd "$(dirname "$0")/../.."
P=.venv/bin/python
$P -m deltasim collect --env crafter --steps 40000 --num-envs 8 --seed 3000 --epsilon 0 --agent-ckpt checkpoints/crafter-cpu.safetensors --out runs/s12/mix --no-progress
$P -m deltasim collect --env crafter --steps 6000 --num-envs 8 --seed 2000 --split test --epsilon 0 --agent-ckpt checkpoints/crafter-cpu.safetensors --out runs/s12/mix --no-progress
$P -m deltasim collect --env crafter --steps 40000 --num-envs 8 --seed 0 --out runs/s12/mix --no-progress
echo DONE
