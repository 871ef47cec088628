#!/usr/bin/env bash
# Session 30, issue 13 (session 29's next step 1, its second half): session 29's Dyna loop from the shipped file
# (session29/dyna_new_file.sh: session 23's loop, store runs/s23/agentmix, seed and flags, every third epoch kept)
# with the crafting collector on (`--collect-craft-prob 1`, deltasim.data.tool_crafts): every epoch's 1 500 real
# steps make the wood tools wherever the game allows, so the store the world model trains on grows crafts each epoch.
# Control: session 29's run (runs/s29/dyna, the same loop without the crafting collector).
#   benchmarks/session30/dyna_crafts.sh RUN SEED EPOCHS [THREADS]   # the same RUN again resumes it
set -euo pipefail
cd "$(dirname "$0")/../.."
INIT=checkpoints/crafter-cpu.safetensors INIT_STORE=runs/s23/agentmix \
  EXTRA_FLAGS="--unlock-targets every --collect-fight-prob 1 --collect-craft-prob 1 --keep-every 3" \
  exec benchmarks/session15/dyna.sh "$@"
