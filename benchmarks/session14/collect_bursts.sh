#!/usr/bin/env bash
# Session 14, issue 13 / issue 12 item 4: more first tables in the data. Session 12's store (runs/s12/mix,
# benchmarks/session12/collect.sh) copied to runs/s14/mix, plus 60k training frames of the shipped agent
# interrupted by 30-step uniform random bursts (about half the actions; `collect --burst-length`).
set -euo pipefail
cd "$(dirname "$0")/../.."
[ -d runs/s12/mix ] || bash benchmarks/session12/collect.sh
mkdir -p runs/s14
[ -d runs/s14/mix ] || cp -r runs/s12/mix runs/s14/mix
uptime
.venv/bin/python -m deltasim collect --env crafter --steps 60000 --num-envs 8 --seed 4000 --epsilon 0 \
  --agent-ckpt checkpoints/crafter-cpu.safetensors --burst-length 30 --burst-rate 0.0333 \
  --out runs/s14/mix --no-progress --threads 2 --report-json runs/s14/bursts_report.json
echo "DONE $(date)"
