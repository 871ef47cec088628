#!/usr/bin/env bash
# Session 22: session 15's file (shipped until this session; `git show f45e2b7:checkpoints/crafter-cpu.safetensors`)
# re-scored beside the Dyna runs at eval seeds 1234 and 999, both it and the fighting run's last file on a fresh
# world set (seed 4321, scored after that file was chosen), then that file's open loop on fresh random play
# (runs/s19/random, benchmarks/session21/build_candidate.sh). Two evaluations at a time, one thread each.
#   benchmarks/session22/confirm.sh
set -euo pipefail
cd "$(dirname "$0")/../.."
PY=.venv/bin/python R=benchmarks/results OLD=runs/s22/session15.safetensors NEW=runs/s22/fights/epoch_12.safetensors
[ -e $OLD ] || git show f45e2b7:checkpoints/crafter-cpu.safetensors > $OLD
uptime
$PY benchmarks/agent_eval.py --ckpts $OLD --seed 1234 --out $R/agent_eval_session22_session15file_seed1234.json &
$PY benchmarks/agent_eval.py --ckpts $OLD --seed 999 --out $R/agent_eval_session22_session15file_seed999.json
wait
$PY benchmarks/agent_eval.py --ckpts $OLD --seed 4321 --out $R/agent_eval_session22_session15file_seed4321.json &
$PY benchmarks/agent_eval.py --ckpts $NEW --seed 4321 --out $R/agent_eval_session22_fights_e12_seed4321.json
wait
$PY benchmarks/rollout_fidelity.py $NEW --store runs/s19/random --out $R/rollout_fidelity_random_data_s22_fights_e12.json \
  --png $R/rollout_fidelity_random_data_s22_fights_e12.png
