#!/usr/bin/env bash
# Session 12, issue 13: can the native agent learn to sleep (wake up: random 95%, native 1-6%)? The shipped agent
# warm-started in the shipped (frozen) dream, imagination starting anywhere in a fresh store of shipped-agent and
# random play (runs/s12/mix, benchmarks/session12/collect.sh), 72k imagined steps as session 11's runs.
#   [SEED=N] benchmarks/session12/frozen_sleep.sh NAME HORIZON UPDATES ENTROPY_WEIGHT [INIT]
set -euo pipefail
cd "$(dirname "$0")/../.."
NAME=$1 H=$2 U=$3 ENT=$4 INIT=${5:-checkpoints/crafter-cpu.safetensors}
PY=.venv/bin/python R=benchmarks/results
uptime
INIT_ARGS=(--init-from "$INIT")
[ "$INIT" = scratch ] && INIT_ARGS=()
$PY benchmarks/agent_frozen_dream.py --ckpt checkpoints/crafter-cpu.safetensors "${INIT_ARGS[@]}" \
  --store runs/s12/mix --horizon "$H" --updates "$U" --entropy-weight "$ENT" --seed "${SEED:-0}" --curve-every $((U / 3)) \
  --threads 2 --save "runs/s12/$NAME.safetensors" --out "$R/agent_frozen_dream_session12_$NAME.json" 2>/dev/null
echo "$NAME DONE $(date)"
