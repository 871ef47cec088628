"""How the Dyna loop's agent explores while it collects real experience: the acting policy with uniform random
actions at a rate (epsilon-greedy), runs of random actions (bursts), fights with an adjacent zombie and wood
tools made where the game allows, each switched on by its `DynaConfig` fields."""

from __future__ import annotations

import numpy as np

from deltasim.config import DynaConfig
from deltasim.data.policies import EpsilonGreedy, Policy, RandomBursts
from deltasim.data.tool_crafts import ToolCrafts
from deltasim.data.zombie_fights import ZombieFights


def exploring_policy(acting: Policy, dyna: DynaConfig, n: int, num_actions: int, seeds: tuple[int, int]) -> Policy:
    """The agent's collection policy: `acting` with uniform random actions at rate `dyna.epsilon`, runs of
    `dyna.burst_length` random actions started at rate `dyna.burst_rate` when bursts are on, and fights with an
    adjacent zombie at probability `dyna.fight_prob` (envs whose info reports one: Crafter), and wood tools made
    at probability `dyna.craft_prob` per step where the game allows one (Crafter)."""
    policy: Policy = EpsilonGreedy(acting, np.full(n, dyna.epsilon), num_actions, seed=seeds[0])
    if dyna.burst_length > 0 and dyna.burst_rate > 0:
        policy = RandomBursts(policy, dyna.burst_rate, dyna.burst_length, num_actions, seed=seeds[1])
    if dyna.fight_prob > 0:
        policy = ZombieFights(policy, dyna.fight_prob, dyna.fight_steps, seed=seeds[1] + 1)
    if dyna.craft_prob > 0:
        policy = ToolCrafts(policy, dyna.craft_prob, seed=seeds[1] + 2)
    return policy
