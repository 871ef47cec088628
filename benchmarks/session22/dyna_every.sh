#!/usr/bin/env bash
# Session 22, issue 13: the Dyna loop of session 15 (benchmarks/session15/dyna.sh: 1500 real steps per epoch with
# 30-step random bursts, 100 event-balanced world-model updates, 40 actor-critic updates with 30-step rollouts)
# warm-started from session 21's candidate (runs/s19/every_focus5.safetensors: every achievement event as unlock
# target, the player's tiles weighted 5x in the decoder; benchmarks/session21/build_candidate.sh) on its store
# (runs/s19/agentmix), with the unlock head trained on every event. FIGHTS=1 makes the collecting agent fight
# every zombie that stands next to it (session 17's lead: the dream did not pay fighting for lack of data).
# INIT and INIT_STORE override the warm start and its store (session23/dyna_continue.sh).
#   FIGHTS=0|1 benchmarks/session22/dyna_every.sh RUN SEED EPOCHS [THREADS]   # the same RUN again resumes it
set -euo pipefail
FLAGS="--unlock-targets every"
[ "${FIGHTS:-0}" = 1 ] && FLAGS="$FLAGS --collect-fight-prob 1"
INIT=${INIT:-runs/s19/every_focus5.safetensors} INIT_STORE=${INIT_STORE:-runs/s19/agentmix} EXTRA_FLAGS="$FLAGS" \
  exec "$(dirname "$0")/../session15/dyna.sh" "$@"
