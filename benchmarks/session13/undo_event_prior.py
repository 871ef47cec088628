"""Session 13: a world model trained on event-balanced batches, with the batches' prior shift undone in its heads.

    .venv/bin/python benchmarks/session13/undo_event_prior.py IN OUT --store STORE [--event-fraction 0.25]

With a share F of each batch centred on an event (`SamplerConfig.event_fraction`), kind k (22 unlocks, the end)
appears at a batch position r_k = 1 + F q_k / (T p_k) times as often as in the data
(`EventIndex.batch_rate_ratios`), so the heads learn odds r_k times too high. Subtracting log r_k from the bias of the unlock head's logit k and of the end head's `end`
class undoes that for rare events (odds ~ probability), without retraining. A test of the idea for the next
session (a readout option would be the proper form), measured by `benchmarks/option_pay.py`.
"""

import argparse
import json
import math
from pathlib import Path

import numpy as np
import torch

from deltasim.checkpoint import load_checkpoint, save_checkpoint
from deltasim.data.event_index import END_KIND, KIND_NAMES, EventIndex
from deltasim.data.store import EpisodeStore
from deltasim.models.actor_critic import ActorCritic
from deltasim.models.build import build_components

parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
parser.add_argument("inp", type=Path)
parser.add_argument("out", type=Path)
parser.add_argument("--store", type=Path, required=True)
parser.add_argument("--event-fraction", type=float, default=None, help="default: the checkpoint's")
args = parser.parse_args()
ckpt = load_checkpoint(args.inp)
config = ckpt.config
fraction = config.sampler.event_fraction if args.event_fraction is None else args.event_fraction
seq_len = config.world_model_optim.seq_len
ratios = EventIndex(EpisodeStore.open(args.store)).batch_rate_ratios(fraction, seq_len)
components = build_components(config)
for name in ("tokenizer", "world_model"):
    ckpt.load_into(name, components.modules()[name])
wm = components.world_model
with torch.no_grad():
    for name, r in ratios.items():
        k = KIND_NAMES.index(name)
        if k == END_KIND:
            wm.head_ends[-1].bias[1] -= math.log(r)
        else:
            wm.head_unlocks[-1].bias[k] -= math.log(r)
net = ActorCritic(config.actor_critic)
ckpt.load_into("actor_critic", net)
bank = {k: v for k, v in ckpt.tensors.items() if k.startswith("start_bank.")}
save_checkpoint(args.out, config, {**components.modules(), "actor_critic": net}, extra_tensors=bank,
                provenance={"from": str(args.inp), "event_prior_undone": {k: round(v, 3) for k, v in ratios.items()},
                            "event_fraction": fraction, "store": str(args.store)})
print(json.dumps({k: round(v, 3) for k, v in ratios.items()}), np.round(np.log(list(ratios.values())), 3))
