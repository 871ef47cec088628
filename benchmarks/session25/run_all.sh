#!/usr/bin/env bash
# Session 25: every figure of benchmarks/README.md "SB3 in the dream past 30 000 steps" (two jobs at a time, one
# thread each; ~20-40 min per pair on 2 cores), then the table.
set -euo pipefail
cd "$(dirname "$0")/../.."
s=benchmarks/session25
bash $s/sb3_horizon.sh 15 0 1 60000 & bash $s/sb3_horizon.sh 50 0 1 60000; wait
bash $s/sb3_horizon.sh 15 0 1 120000 & bash $s/sb3_horizon.sh 15 1 1 120000; wait
bash $s/sb3_horizon_entropy.sh 15 0.01 0 1 90000 & bash $s/sb3_horizon_entropy.sh 15 0.01 1 1 90000; wait
bash $s/sb3_rollouts.sh 15 0.01 128 256 0 1 90000 & bash $s/sb3_rollouts.sh 15 0.01 128 256 1 1 90000; wait
bash $s/sb3_rollouts.sh 15 0.01 128 256 2 1 90000 & bash $s/sb3_rollouts.sh 15 0.01 128 256 3 1 90000; wait
.venv/bin/python $s/random_in_dream.py --horizon 15 --steps 8000 --out benchmarks/results/random_in_dream_session25_h15.json
.venv/bin/python $s/table.py
