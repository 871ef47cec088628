"""Session 28: the shipped checkpoint = `runs/s27/wm_target7m.safetensors`: session 22's shipped file with session
27's target-factor decoder and its world model fine-tuned 600 updates on that decoder's frames; its native agent
unchanged. The provenance gets the commands that made it and says which file "checkpoints/crafter-cpu.safetensors"
was when they ran. `ship` is also session 34's (`session34/ship.py`).

    .venv/bin/python benchmarks/session28/ship.py runs/s27/wm_target7m.safetensors checkpoints/crafter-cpu.safetensors
"""
import sys

from deltasim.checkpoint import CheckpointError, load_checkpoint

COMMAND = (
    "STILL=1 TARGET=1 benchmarks/session27/finetune_gates.sh target7m 5; "
    "benchmarks/session19/swap_decoder.py runs/s27/target7m.tok.safetensors checkpoints/crafter-cpu.safetensors "
    "runs/s27/target7m.safetensors; BASE=runs/s27/target7m.safetensors TOKENIZER_FLAGS='--tokenizer-scroll-skip 7 "
    "--tokenizer-scroll-still --tokenizer-scroll-target' benchmarks/session27/finetune_world_model.sh wm_target7m 600"
)


def ship(run_path: str, out: str, command: str, shipped_then: str) -> None:
    """Write `run_path` (a whole shipped file's parts, the target-factor decoder) to `out` with `command` and what
    "checkpoints/crafter-cpu.safetensors" was when it ran (`shipped_then`) added to its provenance."""
    run = load_checkpoint(run_path)
    parts = {"tokenizer", "world_model", "actor_critic", "start_bank"}
    if run.components() != parts:
        raise CheckpointError(f"{run_path}: holds {sorted(run.components())}, a shipped file holds {sorted(parts)}")
    if not run.config.tokenizer.scroll_target_gate:
        raise CheckpointError(f"{run_path}: not a target-factor decoder (scroll_target_gate is off)")
    run.save_as(out, {**run.provenance, "command": command, "checkpoints/crafter-cpu.safetensors": shipped_then})
    print("wrote", out)


if __name__ == "__main__":
    ship(*sys.argv[1:3], COMMAND, "in the command: the file shipped from session 22 to 27")
