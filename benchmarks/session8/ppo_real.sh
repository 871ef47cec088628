#!/usr/bin/env bash
# Session 8 (run from the repo root): agent_crafter.py's ppo_real part, started early (1 thread) beside the Dyna run; frames = seeded + 22 x 1500.
set -euo pipefail
cd /work/main/benchmarks
FRAMES=$(( $(python3 -c "import json;print(json.load(open('../runs/s8/dyna/store/seeded_from.json'))['frames'])") + 22 * 1500 ))
../.venv/bin/python -c "
import json, sys
from agent_crafter import ppo_real
r = ppo_real($FRAMES, 96, 5, threads=1)
open('../runs/s8/dyna/agent_crafter/ppo_real.json', 'w').write(json.dumps(r, indent=1))
print('done', r['crafter_score'], r['crafter_score_ci95'])
"
