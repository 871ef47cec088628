#!/usr/bin/env bash
# Session 16, issue 13: session 15's Dyna run (benchmarks/session15/dyna.sh, 6 epochs) continued for 6 more
# epochs with 3x its entropy weight (0.03), against the same continuation at 0.01: in session 15's frozen dream a
# larger bonus made the agent sleep more (wake up 12% -> 29% at 0.05) but drink less; in the loop its
# more varied play also becomes world-model data. RUN is a copy of runs/s15/dyna after epoch 6.
#   benchmarks/session16/dyna_entropy.sh RUN WEIGHT EPOCHS [THREADS]
set -euo pipefail
cd "$(dirname "$0")/../.."
RUN=$1 W=$2 EPOCHS=$3 T=${4:-1}
uptime
.venv/bin/python train_agent.py --resume "$RUN" --epochs "$EPOCHS" --entropy-weight "$W" --threads "$T" --no-progress
echo "$RUN DONE $(date)"
