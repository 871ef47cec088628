#!/bin/bash
# Session 9: the session-7 world model + achievement memory, 1500 updates on the re-collected mix.
cd "$(dirname "$0")/../.."
.venv/bin/python train_world_model.py --data runs/s9/mix --preset cpu --out runs/s9/wm.safetensors --tokenizer-steps 0 \
    --world-model-steps 1500 --eval-every 500 --select best --threads 2 --init-from runs/s7/wm.safetensors \
    --init-components tokenizer world_model --achievement-memory --run-dir runs/s9/wm_run
echo TRAINED
