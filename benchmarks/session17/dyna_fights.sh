#!/usr/bin/env bash
# Session 17, issue 13: session 15's Dyna recipe (benchmarks/session15/dyna.sh: warm start from the shipped
# checkpoint, 1500 real steps per epoch with 30-step random bursts, 100 event-balanced world-model updates, 40
# actor-critic updates with 30-step rollouts) on session 17's fight store (runs/s17/fightstore: session 15's run
# store plus 48 000 steps of fights, collect_fights.py), and its collection fights every zombie that stands next to
# the agent (--collect-fight-prob 1), so that each epoch's world model sees more kills.
#   benchmarks/session17/dyna_fights.sh RUN SEED EPOCHS [THREADS]   # run again with the same RUN to resume it
set -euo pipefail
INIT_STORE=runs/s17/fightstore EXTRA_FLAGS="--collect-fight-prob 1" exec "$(dirname "$0")/../session15/dyna.sh" "$@"
