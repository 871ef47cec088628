#!/bin/bash
# Session 9: everything measured on the achievement-memory world model (runs/s9/wm.safetensors), in order.
# Expects runs/s9/mix (benchmarks/session9/collect.sh), runs/s7/wm.safetensors and runs/s8/dyna_floor (session 8).
set -e
cd "$(dirname "$0")/../.."
P=.venv/bin/python; R=benchmarks/results
AGENT=runs/s8/dyna_floor/latest.safetensors   # session 8's floor-run agent: it farms place_plant in its dream
$P benchmarks/session9/combine.py runs/s9/wm.safetensors $AGENT runs/s9/pay_s9.safetensors
$P benchmarks/session9/combine.py runs/s7/wm.safetensors $AGENT runs/s9/pay_s7.safetensors
$P benchmarks/dream_pay_by_action.py runs/s9/pay_s9.safetensors --store runs/s9/mix --threads 2 \
    --out $R/dream_pay_by_action_s9memory.json
$P benchmarks/dream_pay_by_action.py runs/s9/pay_s7.safetensors --store runs/s9/mix --threads 2 \
    --out $R/dream_pay_by_action_s7_same_agent.json
$P benchmarks/rollout_fidelity.py runs/s9/wm.safetensors --store runs/s9/mix \
    --out $R/rollout_fidelity_agent_data_s9memory.json --png $R/rollout_fidelity_agent_data_s9memory.png
$P benchmarks/rollout_fidelity.py runs/s7/wm.safetensors --store runs/s9/mix \
    --out $R/rollout_fidelity_agent_data_s9data_s7wm.json --png runs/s9/rollout_s7wm.png
$P benchmarks/sb3_frozen_dream.py --ckpt runs/s9/wm.safetensors --store runs/s9/mix --steps 30000 \
    --curve-every 10000 --curve-episodes 16 --out $R/sb3_frozen_dream_session9.json --curve-png $R/sb3_curve_session9.png
$P benchmarks/agent_frozen_dream.py --ckpt runs/s9/wm.safetensors --store runs/s9/mix --updates 200 --threads 2 \
    --seed 0 --init-from checkpoints/crafter-cpu.safetensors --curve-every 100 --curve-episodes 16 \
    --curve-png $R/agent_curve_session9.png --out $R/agent_frozen_dream_session9.json --save runs/s9/agent.safetensors
echo EVALS DONE
