#!/usr/bin/env bash
# Session 9, issue 13: session 8's Dyna schedule (benchmarks/session8/launch.sh) from the achievement-memory world
# model + shipped agent, seeded with runs/s9/mix:
#   .venv/bin/python benchmarks/session9/combine.py runs/s9/wm.safetensors checkpoints/crafter-cpu.safetensors \
#       runs/s9/init.safetensors
#   benchmarks/session9/launch.sh runs/s9/dyna 12
set -euo pipefail
cd "$(dirname "$0")/../.."
INIT=runs/s9/init.safetensors STORE=runs/s9/mix exec benchmarks/session8/launch.sh "$@"
