"""Session 8: the agent's action shares in a Dyna run's store, per block of 10 episodes collected after the
seeded ones (472 by default): `python benchmarks/session8/actions.py runs/s8/dyna_floor/store [SEEDED]`."""

import sys

import numpy as np

from deltasim.data.store import EpisodeStore
from deltasim.envs.crafter import ACTION_NAMES

store = EpisodeStore.open(sys.argv[1])
seeded = int(sys.argv[2]) if len(sys.argv) > 2 else 472
ids = sorted(store.ids("train"))[seeded:]
for i in range(0, len(ids), 10):
    block = ids[i:i + 10]
    actions = np.concatenate([store.read(j, 0, store.info(j).length)["actions"] for j in block])
    share = np.bincount(actions, minlength=len(ACTION_NAMES)) / len(actions)
    top = np.argsort(-share)[:4]
    print(block[0], len(actions), " ".join(f"{ACTION_NAMES[t]}:{share[t]:.2f}" for t in top))
