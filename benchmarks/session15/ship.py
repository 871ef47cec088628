"""Session 15: the shipped checkpoint = the last checkpoint of the Dyna run of `benchmarks/session15/dyna.sh`
(tokenizer, world model, start bank and native agent, all from that run), with provenance naming the file it was
warm-started from (session 14's shipped checkpoint) and that file's own provenance. Session 16 reuses it for
the same run continued (and for its copy continued at another entropy weight), naming the commands that made it;
sessions 22 and 23 for their Dyna runs, naming their own warm start and store.

    .venv/bin/python benchmarks/session15/ship.py runs/s15/dyna/latest.safetensors OLD_SHIPPED OUT \
        [COMMAND [INIT_FROM [INIT_STORE]]]
"""
import sys

from deltasim.checkpoint import CheckpointError, load_checkpoint

run_path, old_path, out = sys.argv[1:4]
command = sys.argv[4] if len(sys.argv) > 4 else "benchmarks/session15/dyna.sh runs/s15/dyna 0 6"
init_from = sys.argv[5] if len(sys.argv) > 5 else "checkpoints/crafter-cpu.safetensors of session 14"
init_store = sys.argv[6] if len(sys.argv) > 6 else "runs/s14/mix"
run, old = load_checkpoint(run_path), load_checkpoint(old_path)
parts = {"tokenizer", "world_model", "actor_critic", "start_bank"}
if run.components() != parts:
    raise CheckpointError(f"{run_path}: holds {sorted(run.components())}, a shipped file holds {sorted(parts)}")
provenance = {**run.provenance, "command": command, "init_from": init_from, "init_store": init_store,
              "init_from_provenance": old.provenance}
run.save_as(out, provenance)
print("wrote", out)
