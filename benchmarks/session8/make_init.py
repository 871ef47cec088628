"""Session 8: the init checkpoint = session-7 world model (tokenizer + world model + its start bank) + shipped agent."""
from pathlib import Path

from deltasim.checkpoint import load_checkpoint, save_checkpoint
from deltasim.models.actor_critic import ActorCritic
from deltasim.models.build import build_components

Path("runs/s8").mkdir(parents=True, exist_ok=True)
wm = load_checkpoint("runs/s7/wm.safetensors")  # benchmarks/README.md, "Under the agent's own actions" (launch.sh of session 7)
ag = load_checkpoint("checkpoints/crafter-cpu.safetensors")
cfg = wm.config
assert cfg.actor_critic == ag.config.actor_critic, "actor-critic configs differ"
comps = build_components(cfg)
for n in ("tokenizer", "world_model"):
    wm.load_into(n, comps.modules()[n])
net = ActorCritic(cfg.actor_critic)
ag.load_into("actor_critic", net)
bank = {k: v for k, v in wm.tensors.items() if k.startswith("start_bank.")}
save_checkpoint("runs/s8/init.safetensors", cfg, {**comps.modules(), "actor_critic": net}, extra_tensors=bank,
                provenance={"tokenizer+world_model": "runs/s7/wm.safetensors", "actor_critic": "checkpoints/crafter-cpu.safetensors"})
print("ok")
