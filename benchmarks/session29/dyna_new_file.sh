#!/usr/bin/env bash
# Session 29, issue 13 (session 28's next step 1): the native agent's Dyna loop from session 28's shipped file (the
# target-factor decoder, its world model fine-tuned on its frames, session 22's agent). The same loop, store and seed
# as session 23's continuation of session 22's file (session23/dyna_continue.sh runs/s23/dyna 2 12 1: 12 epochs of
# 1 500 real steps, 100 world-model and 40 actor-critic updates, every event as unlock target, the collector fights
# adjacent zombies, warm start on runs/s23/agentmix), which is this run's control; every third epoch's file is kept.
#   benchmarks/session29/dyna_new_file.sh RUN SEED EPOCHS [THREADS]   # the same RUN again resumes it
set -euo pipefail
cd "$(dirname "$0")/../.."
INIT=checkpoints/crafter-cpu.safetensors INIT_STORE=runs/s23/agentmix \
  EXTRA_FLAGS="--unlock-targets every --collect-fight-prob 1 --keep-every 3" \
  exec benchmarks/session15/dyna.sh "$@"
