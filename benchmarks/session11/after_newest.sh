#!/usr/bin/env bash
# Session 11, issue 13: once the Dyna run resumed with imagination starts from only the newest 30 episodes
# (a copy of runs/s9/dyna, epochs 23..30, `--agent-starts-newest 30`) has finished: its final agent over 96 real
# episodes (eval seed 1234, the protocol's test worlds), the real actions it took (episodes >= 649 are this
# resume's; 561..648 the 84 the loop collected last before it), and what its dream pays from its own starts.
set -euo pipefail
cd "$(dirname "$0")/../.."
RUN=${RUN:-runs/s11/newest30}
PY=.venv/bin/python R=benchmarks/results
while pgrep -f "train_agent.py --resume $RUN" > /dev/null; do sleep 20; done
uptime
$PY benchmarks/agent_eval.py --ckpts "$RUN/latest.safetensors" --episodes 96 --out $R/agent_newest30_session11.json
$PY benchmarks/action_shares.py "$RUN/store" --ids 462 560 --ids 561 648 --ids 649 99999 \
  --out $R/action_shares_session11.json
$PY benchmarks/dream_unlocks.py "$RUN/latest.safetensors" --store "$RUN/store" --first-id 649 --segments 512 \
  --out $R/dream_unlocks_session11_newest30.json > /dev/null
echo "AFTER DONE $(date)"
