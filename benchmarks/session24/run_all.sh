#!/usr/bin/env bash
# Session 24, issue 13: every figure of benchmarks/README.md's session-24 section, one after the other (the session
# ran them two at a time on one thread each). Needs runs/s23/agentmix (benchmarks/session23/collect.sh, ~3 min).
# Skips results that exist; prints the SB3 table at the end.
#   benchmarks/session24/run_all.sh
set -euo pipefail
cd "$(dirname "$0")/../.."
R=benchmarks/results
for S in 0 1 2 3 4 5 6 7; do
  [ -e $R/sb3_frozen_dream_session23_seed$S.json ] || bash benchmarks/session23/sb3.sh $S 1
  [ -e $R/ppo_real_session24_seed$S.json ] || .venv/bin/python benchmarks/session24/ppo_real.py --seed $S
done
for S in 0 1; do
  [ -e $R/sb3_frozen_dream_session24_ent0.01_seed$S.json ] || bash benchmarks/session24/sb3_entropy.sh $S 0.01 1
  [ -e $R/sb3_frozen_dream_session24_unlocked_seed$S.json ] || bash benchmarks/session24/sb3.sh $S 1
done
[ -e $R/ppo_real_session24_seed0_60000.json ] || .venv/bin/python benchmarks/session24/ppo_real.py --seed 0 --steps 60000
[ -e $R/sb3_frozen_dream_session24_60k_seed0.json ] || .venv/bin/python benchmarks/sb3_frozen_dream.py --steps 60000 --seed 0 \
  --ckpt checkpoints/crafter-cpu.safetensors --store runs/s23/agentmix --threads 1 --out $R/sb3_frozen_dream_session24_60k_seed0.json
[ -e $R/agent_eval_session24_shipped_288_seed2024.json ] || .venv/bin/python benchmarks/agent_eval.py \
  --ckpts checkpoints/crafter-cpu.safetensors --episodes 288 --seed 2024 --out $R/agent_eval_session24_shipped_288_seed2024.json
.venv/bin/python benchmarks/session24/table.py
