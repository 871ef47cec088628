#!/usr/bin/env bash
# Session 37: finetune_inventory.sh with the tokenizer's encoder and codebook learning too (FREEZE=0): the inventory
# strip weighted INVENTORY times, otherwise session 35's decoder recipe; the tokens change, so the world model must
# learn them again (finetune_pay.sh with BASE=runs/s37/NAME.tok.safetensors). Resumable: run it again after a kill.
# Out: runs/s37/NAME.tok.safetensors.
#   [INVENTORY=10] [THREADS=1] benchmarks/session37/finetune_inventory_tokens.sh NAME UPDATES
set -euo pipefail
FREEZE=0 exec "$(dirname "$0")/finetune_inventory.sh" "$@"
