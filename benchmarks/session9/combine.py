"""Session 9: a checkpoint = one checkpoint's tokenizer, world model and start bank + another's actor-critic.
The provenance says where each part came from, with both checkpoints' own provenance (session 10 ships one).

    .venv/bin/python benchmarks/session9/combine.py WORLD_MODEL_CKPT AGENT_CKPT OUT
"""
import sys

from deltasim.checkpoint import load_checkpoint, save_checkpoint
from deltasim.models.actor_critic import ActorCritic
from deltasim.models.build import build_components

wm_path, agent_path, out = sys.argv[1:4]
wm, agent = load_checkpoint(wm_path), load_checkpoint(agent_path)
config = wm.config
config.actor_critic = agent.config.actor_critic  # the agent's own sizes and budgets
components = build_components(config)
for name in ("tokenizer", "world_model"):
    wm.load_into(name, components.modules()[name])
net = ActorCritic(config.actor_critic)
agent.load_into("actor_critic", net)
bank = {k: v for k, v in wm.tensors.items() if k.startswith("start_bank.")}
save_checkpoint(out, config, {**components.modules(), "actor_critic": net}, extra_tensors=bank,
                provenance={"tokenizer+world_model": wm_path, "actor_critic": agent_path,
                            "train_frames": wm.provenance.get("train_frames"),
                            "world_model_provenance": wm.provenance, "actor_critic_provenance": agent.provenance})
print("wrote", out)
