"""Session 17, issue 13: real episodes in which zombies are fought, for the world model to learn that five hits
kill one. The dream does not pay fighting (`zombie_fight_pay.py`: from states with a zombie next to the player,
facing it and pressing `do` kills it in 76% of 20-step game rows but 16% of dream rows, and the store holds
hardly any kill: neither random play nor the agent fights). The checkpoint's agent plays `--envs` training worlds
(seeds from `--seed`, never the evaluation seeds); whenever a zombie stands next to the awake player, with
probability `--fight-prob`, the actions become a fight (`deltasim.data.zombie_fights.ZombieFights`, what
`train_agent.py --collect-fight-prob` adds to the Dyna loop's collection): turn toward the zombie, then `do` while
it stays next to the player (re-aiming if it moves), at most `--fight-steps` steps. Episodes go to STORE's train
split with their unlock steps (`deltasim.data.collector.Collector`), like the Dyna loop's own collection.
Session 17's store was filled by this script's first version, whose own wrapper read the player's facing instead
of remembering the side it last turned to (it could strike at once when already facing the zombie).

    .venv/bin/python benchmarks/session17/collect_fights.py STORE [--ckpt CKPT] [--envs 64] [--steps 16000]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

from deltasim.checkpoint import load_checkpoint
from deltasim.data.collector import Collector
from deltasim.data.store import EpisodeStore
from deltasim.data.zombie_fights import ZombieFights
from deltasim.envs.vector import make_real_vector_env
from deltasim.training.agents import native_agent_from_checkpoint


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("store", type=Path)
    parser.add_argument("--ckpt", type=Path, default=Path("checkpoints/crafter-cpu.safetensors"))
    parser.add_argument("--envs", type=int, default=64)
    parser.add_argument("--steps", type=int, default=16_000, help="real steps, all envs together")
    parser.add_argument("--fight-prob", type=float, default=1.0)
    parser.add_argument("--fight-steps", type=int, default=12)
    parser.add_argument("--seed", type=int, default=91_000)
    args = parser.parse_args()
    torch.set_num_threads(1)
    store = EpisodeStore.open(args.store)
    vector_env = make_real_vector_env("crafter", args.envs, seed=args.seed)
    agent = native_agent_from_checkpoint(load_checkpoint(args.ckpt), seed=args.seed).policy
    policy = ZombieFights(agent, args.fight_prob, args.fight_steps, seed=args.seed)
    before = store.num_episodes("train")
    with torch.no_grad():
        report = Collector(vector_env, store, "train").collect(policy, num_steps=args.steps, progress=False)
    kills = sum(a.get("defeat_zombie", 0) for a in report.achievements)
    print(json.dumps({"store": str(args.store), "episodes_before": before, "steps": report.steps,
                      "episodes_completed": report.episodes, "fights": policy.fights,
                      "zombie_kills_in_completed_episodes": kills,
                      "mean_length": float(np.mean(report.lengths)) if report.lengths else None}))


if __name__ == "__main__":
    main()
