#!/usr/bin/env bash
# Session 29: does the craft-rich store teach the world model to make tools? The shipped world model fine-tuned 600
# more updates on runs/s29/craftmix (wm_crafts) and, for control, the same 600 updates on runs/s23/agentmix alone
# (wm_more), each scored with head_diagnostics.py (the unlock head at the real crafts of the held-out craft episodes
# of craft_probe.sh, real and open-loop decoded frames).
#   benchmarks/session29/craft_finetunes.sh crafts|more
set -euo pipefail
cd "$(dirname "$0")/../.."
case $1 in crafts) STORE=runs/s29/craftmix ;; more) STORE=runs/s23/agentmix ;; *) exit 2 ;; esac
NAME=wm_$1
benchmarks/session29/finetune_crafts.sh "$NAME" "$STORE" 600
.venv/bin/python benchmarks/head_diagnostics.py "runs/s29/$NAME.safetensors" --store runs/s29/craftonly \
  --inputs real open_loop --threads 1 --out "benchmarks/results/head_diagnostics_session29_craft_$NAME.json"
echo "craft_finetunes $1 DONE $(date)"
