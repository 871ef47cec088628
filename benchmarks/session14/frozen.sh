#!/usr/bin/env bash
# Session 14, issue 13: session 13's frozen.sh (the shipped agent warm-started in a frozen dream CKPT, 30-step
# rollouts at 10x the entropy weight, 96 real episodes at eval seed 1234) with starts anywhere in runs/s14/mix
# (session 12's store plus the agent's play with random bursts), writing to runs/s14/ and *_session14_*.
#   [SEED=N] benchmarks/session14/frozen.sh NAME CKPT [UPDATES] [THREADS]
set -euo pipefail
STORE=runs/s14/mix SESSION=14 exec bash "$(dirname "$0")/../session13/frozen.sh" "$@"
