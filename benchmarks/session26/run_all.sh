#!/usr/bin/env bash
# Session 26: every figure of benchmarks/README.md "session 26" (two jobs at a time, one thread each; ~25 min per
# dream run, ~12 min per real run, ~12 min per decoder fine-tune on 2 cores), then the tables. Seeds 0-3 of the
# recipe in the dream are session 25's (session25/run_all.sh).
set -euo pipefail
cd "$(dirname "$0")/../.."
s=benchmarks/session26
bash $s/sb3_dream.sh 50 0 128 256 0 & { bash $s/ppo_real_recipe.sh 0; bash $s/ppo_real_recipe.sh 1; }; wait
bash $s/sb3_dream.sh 15 0.01 128 256 4 & bash $s/sb3_dream.sh 15 0.01 128 256 5; wait
bash $s/sb3_dream.sh 15 0.01 128 256 7
.venv/bin/python $s/table.py
bash $s/finetune_scroll.sh control 0 600 & bash $s/finetune_scroll.sh gatec7 7 600; wait
for name in shipped control gatec7; do  # skipinput7: the same with commit 57f8f7e
  ckpt=runs/s26/$name.tok.safetensors; [ "$name" = shipped ] && ckpt=checkpoints/crafter-cpu.safetensors
  .venv/bin/python $s/wood_frames.py "$ckpt" --store runs/s23/agentmix --png "benchmarks/results/wood_frames_session26_$name.png"
done
.venv/bin/python $s/wood_table.py
