#!/usr/bin/env bash
# Session 23, issue 13 (session 22's next step 2): session 22's fighting Dyna run continued from its last file, the
# shipped checkpoint, on session 23's store of the shipped agent's play (session23/collect.sh): the same loop
# (session15/dyna.sh via session22/dyna_every.sh: every event as unlock target, the collector fights adjacent
# zombies), a new seed, so 12 more epochs on new worlds.
#   benchmarks/session23/dyna_continue.sh RUN SEED EPOCHS [THREADS]   # the same RUN again resumes it
set -euo pipefail
cd "$(dirname "$0")/../.."
FIGHTS=1 INIT=checkpoints/crafter-cpu.safetensors INIT_STORE=runs/s23/agentmix \
  exec benchmarks/session22/dyna_every.sh "$@"
