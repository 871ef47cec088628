#!/usr/bin/env bash
# Session 10, issue 13: once the extended Dyna run (runs/s9/dyna, resumed to 22 epochs with 80 agent updates per
# epoch) has finished, score it by benchmarks/agent_crafter.py's protocol and measure its world model's open-loop
# fidelity on held-out agent episodes. The real-env PPO and random parts are session 8's (runs/s8/dyna_floor:
# the same protocol, seeds and test worlds, PPO at 111 616 real frames; this run's checkpoint: 111 627), copied
# in instead of retrained (~25 min).
set -euo pipefail
cd "$(dirname "$0")/../.."
RUN=${RUN:-runs/s9/dyna}
PY=.venv/bin/python R=benchmarks/results
while pgrep -f "train_agent.py --resume $RUN" > /dev/null; do sleep 20; done
mkdir -p "$RUN/agent_crafter"
for part in ppo_real random; do
  [ -f "$RUN/agent_crafter/$part.json" ] || cp "runs/s8/dyna_floor/agent_crafter/$part.json" "$RUN/agent_crafter/"
done
uptime
$PY benchmarks/agent_crafter.py --run-dir "$RUN" --episodes 96 --sb3-dream-steps 30000 --threads 2 \
  --out $R/agent_crafter_session10
echo "AGENT_CRAFTER DONE $(date)"
uptime
$PY benchmarks/rollout_fidelity.py "$RUN/latest.safetensors" --store runs/s9/mix --segments 512 --threads 2 \
  --out $R/rollout_fidelity_agent_data_s10.json --png $R/rollout_fidelity_agent_data_s10.png
echo "FIDELITY DONE $(date)"
