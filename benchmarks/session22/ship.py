"""Session 22: the shipped checkpoint = a Dyna run's checkpoint as it is (tokenizer, world model, start bank and
native agent, all from the run), its provenance extended with the command that made it, the file it was
warm-started from, the store it was seeded with, and that file's own provenance (as session 15's ship.py did).

    .venv/bin/python benchmarks/session22/ship.py RUN_CKPT INIT_CKPT INIT_STORE OUT "COMMAND"
"""
import sys

from deltasim.checkpoint import load_checkpoint, save_checkpoint
from deltasim.models.actor_critic import ActorCritic
from deltasim.models.build import build_components

run_path, init_path, init_store, out, command = sys.argv[1:6]
run, init = load_checkpoint(run_path), load_checkpoint(init_path)
components = build_components(run.config)
for name in ("tokenizer", "world_model"):
    run.load_into(name, components.modules()[name])
net = ActorCritic(run.config.actor_critic)
run.load_into("actor_critic", net)
bank = {k: v for k, v in run.tensors.items() if k.startswith("start_bank.")}
provenance = {**run.provenance, "command": command, "init_from": init_path, "init_store": init_store,
              "init_from_provenance": init.provenance}
save_checkpoint(out, run.config, {**components.modules(), "actor_critic": net}, extra_tensors=bank,
                provenance=provenance)
print("wrote", out)
