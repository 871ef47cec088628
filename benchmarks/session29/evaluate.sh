#!/usr/bin/env bash
# Session 29: the epoch files of session29/dyna_new_file.sh scored as every agent since session 4 (and session 23's
# control run, session23/evaluate.sh): 96 real episodes per world set, eval seed 1234 (the agent figures' worlds)
# and 999 (the selection seed), one after the other on one thread. Skips files already scored. SESSION (default
# session29) names the result files, agent_eval_SESSION_<basename RUN>_eEPOCH_seedSEED.json (session 30's runs);
# EPOCH_FMT (default %04d, printf) spells the epoch in the file's name (session23/evaluate.sh: %s, epoch_12).
#   [SESSION=session30] benchmarks/session29/evaluate.sh RUN EPOCH [EPOCH ...]  # EPOCH as in RUN/epoch_NNNN.safetensors
set -euo pipefail
cd "$(dirname "$0")/../.."
RUN=$1; shift
uptime
for E in "$@"; do
  for SEED in 1234 999; do
    OUT=benchmarks/results/agent_eval_${SESSION:-session29}_$(basename "$RUN")_e${E}_seed${SEED}.json
    [ -e "$OUT" ] || .venv/bin/python benchmarks/agent_eval.py --ckpts "$RUN/epoch_$(printf "${EPOCH_FMT:-%04d}" "$E").safetensors" \
      --seed $SEED --out "$OUT"
  done
done
echo "evaluate DONE $(date)"
