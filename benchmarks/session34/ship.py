"""Session 34: the shipped checkpoint = `runs/s33/crafts.safetensors`: session 28's shipped file with its world
model fine-tuned 600 more updates on session 33's craft-rich store (`runs/s33/craftmix`); its tokenizer and native
agent unchanged. The provenance gets the commands that made it and says which file
"checkpoints/crafter-cpu.safetensors" was when they ran.

    .venv/bin/python benchmarks/session34/ship.py runs/s33/crafts.safetensors checkpoints/crafter-cpu.safetensors
"""
import sys

from deltasim.checkpoint import CheckpointError, load_checkpoint

COMMAND = ("bash benchmarks/session23/collect.sh; bash benchmarks/session33/craftmix.sh; "
           "git show 81acd33:checkpoints/crafter-cpu.safetensors > runs/s28_shipped.safetensors; "
           "BASE=runs/s28_shipped.safetensors benchmarks/session33/finetune.sh crafts runs/s33/craftmix 600")

run_path, out = sys.argv[1:3]
run = load_checkpoint(run_path)
parts = {"tokenizer", "world_model", "actor_critic", "start_bank"}
if run.components() != parts:
    raise CheckpointError(f"{run_path}: holds {sorted(run.components())}, a shipped file holds {sorted(parts)}")
if not run.config.tokenizer.scroll_target_gate:
    raise CheckpointError(f"{run_path}: not session 28's target-factor decoder (scroll_target_gate is off)")
provenance = {**run.provenance, "command": COMMAND,
              "checkpoints/crafter-cpu.safetensors": ("in the command: the file shipped from session 28 to 33 "
                                                       "(`git show 81acd33:checkpoints/crafter-cpu.safetensors`)")}
run.save_as(out, provenance)
print("wrote", out)
