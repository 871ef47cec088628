"""Session 34: the shipped checkpoint = `runs/s33/crafts.safetensors`: session 28's shipped file with its world
model fine-tuned 600 more updates on session 33's craft-rich store (`runs/s33/craftmix`); its tokenizer and native
agent unchanged. The provenance gets the commands that made it and says which file
"checkpoints/crafter-cpu.safetensors" was when they ran (session 28's `ship`).

    .venv/bin/python benchmarks/session34/ship.py runs/s33/crafts.safetensors checkpoints/crafter-cpu.safetensors
"""
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "session28"))
from ship import ship  # noqa: E402

COMMAND = ("bash benchmarks/session23/collect.sh; bash benchmarks/session33/craftmix.sh; "
           "git show 81acd33:checkpoints/crafter-cpu.safetensors > runs/s28_shipped.safetensors; "
           "BASE=runs/s28_shipped.safetensors benchmarks/session33/finetune.sh crafts runs/s33/craftmix 600")

if __name__ == "__main__":
    ship(*sys.argv[1:3], COMMAND, "in the command: the file shipped from session 28 to 33 "
         "(`git show 81acd33:checkpoints/crafter-cpu.safetensors`)")
