"""Session 9: a checkpoint = one checkpoint's tokenizer, world model and start bank + another's actor-critic.
The provenance says where each part came from, with both checkpoints' own provenance (session 10 ships one;
`deltasim.checkpoint_combine.combine_checkpoints` since session 22).

    .venv/bin/python benchmarks/session9/combine.py WORLD_MODEL_CKPT AGENT_CKPT OUT
"""
import sys

from deltasim.checkpoint_combine import combine_checkpoints

wm_path, agent_path, out = sys.argv[1:4]
print("wrote", combine_checkpoints(out, wm_path, actor_critic=agent_path))
