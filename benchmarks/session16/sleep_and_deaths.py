"""Session 16, issue 13: how often does a checkpoint's native agent press `sleep` when sleeping would work (awake,
energy below 9), how do its real episodes end, and what takes its health? Real Crafter test worlds (seeds 5000+),
policy at temperature 1. Each health point lost is put down to a zombie (one within one tile after the step), an
arrow (a skeleton's, within one tile), lava (standing on it), or else hunger/thirst/fatigue (a vital at zero).

    .venv/bin/python benchmarks/session16/sleep_and_deaths.py CKPT|random [--episodes 32] --out OUT.json

`random` stands for the uniform random policy (the trivial baseline).
"""

from __future__ import annotations

import argparse
import collections
import json
from pathlib import Path

import numpy as np
import torch

from deltasim.checkpoint import load_checkpoint
from deltasim.data.policies import RandomPolicy, observe_infos, reset_policy
from deltasim.envs import make_real_env
from deltasim.envs.crafter import ACTION_NAMES, NUM_ACTIONS
from deltasim.training.agents import native_agent_from_checkpoint

SLEEP = ACTION_NAMES.index("sleep")
VITALS = ("health", "food", "drink", "energy")


def damage_source(env) -> str:
    """What most likely took health this step (see the module docstring)."""
    world, player = env.crafter_env._world, env.crafter_env._player
    near = [type(obj).__name__ for obj in world.objects if obj is not player
            and np.abs(np.asarray(obj.pos) - np.asarray(player.pos)).max() <= 1]
    if "Zombie" in near:
        return "zombie"
    if "Arrow" in near:
        return "arrow"
    if world[player.pos][0] == "lava":
        return "lava"
    return "vitals"


class RealEpisodes:
    """`episodes` real Crafter test worlds (seeds seed, seed + 1, ...) played at once by a checkpoint's native agent
    (temperature 1) or, for `ckpt` = `random`, the uniform random policy. `steps()` yields (episode, env, action,
    step) for every step of every running episode: inspect the env before, call `step()` once (it takes the action
    and returns terminated, truncated, info), inspect it after. `lengths`: steps played per episode."""

    def __init__(self, ckpt: str, episodes: int, seed: int) -> None:
        if ckpt == "random":
            self.policy = RandomPolicy(NUM_ACTIONS, seed=seed)
        else:
            self.policy = native_agent_from_checkpoint(load_checkpoint(Path(ckpt)), seed=seed).policy
        self.envs = [make_real_env("crafter") for _ in range(episodes)]
        self.seed = seed
        self.lengths = np.zeros(episodes, int)

    def steps(self):
        n = len(self.envs)
        obs, infos = map(list, zip(*[env.reset(seed=self.seed + i) for i, env in enumerate(self.envs)], strict=True))
        done = np.zeros(n, bool)
        reset_policy(self.policy, np.arange(n))
        with torch.no_grad():
            while not done.all():
                observe_infos(self.policy, {"achievements_vector": np.stack([i["achievements_vector"] for i in infos])})
                actions = self.policy(np.stack(obs))
                for i, env in enumerate(self.envs):
                    if done[i]:
                        continue

                    def step(i: int = i, env=env, action: int = int(actions[i])) -> tuple[bool, bool, dict]:
                        obs[i], _, terminated, truncated, infos[i] = env.step(action)
                        self.lengths[i] += 1
                        done[i] = terminated or truncated
                        return terminated, truncated, infos[i]

                    before = self.lengths[i]
                    yield i, env, int(actions[i]), step
                    if self.lengths[i] != before + 1:
                        raise RuntimeError("RealEpisodes.steps: call step() exactly once per yielded step")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("ckpt", help="a checkpoint with a native agent, or `random`")
    parser.add_argument("--episodes", type=int, default=32)
    parser.add_argument("--seed", type=int, default=5000)
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    torch.set_num_threads(1)
    n = args.episodes
    episodes = RealEpisodes(args.ckpt, n, args.seed)
    counts, ends, vitals_at_end, lost = collections.Counter(), collections.Counter(), [], collections.Counter()
    for _, env, action, step in episodes.steps():
        player = env.crafter_env._player
        if player.sleeping:
            counts["asleep"] += 1
        else:
            state = "below_full_energy" if player.inventory["energy"] < 9 else "full_energy"
            counts[state] += 1
            counts[f"{state}_sleep"] += int(action == SLEEP)
        health = player.health
        terminated, truncated, info = step()
        if player.health < health:
            lost[damage_source(env)] += health - player.health
        if terminated or truncated:
            ends["died" if terminated else "time_limit"] += 1
            vitals_at_end.append([info["inventory"][k] for k in VITALS])
    lengths = episodes.lengths
    result = {
        "ckpt": args.ckpt, "episodes": n,
        "p_sleep_below_full_energy": counts["below_full_energy_sleep"] / max(1, counts["below_full_energy"]),
        "p_sleep_full_energy": counts["full_energy_sleep"] / max(1, counts["full_energy"]),
        "asleep_fraction": counts["asleep"] / int(lengths.sum()),
        "ends": dict(ends), "mean_length": float(lengths.mean()),
        "mean_vitals_at_end": dict(zip(VITALS, np.mean(vitals_at_end, axis=0).round(2).tolist(), strict=True)),
        "health_lost_by_source": dict(lost),
        "counts": dict(counts),
    }
    print(json.dumps(result, indent=1))
    args.out.write_text(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
