"""ToolCrafts on the real Crafter env: the privileged `table_nearby` info, the choice of tool, real tools made."""

from __future__ import annotations

import numpy as np
import pytest

from deltasim.config import DynaConfig
from deltasim.data.policies import observe_infos, reset_policy
from deltasim.data.tool_crafts import DO, MAKE_PICKAXE, MAKE_SWORD, PLACE_TABLE, TABLE_WOOD, ToolCrafts
from deltasim.envs import make_real_vector_env
from deltasim.envs.crafter import ACHIEVEMENTS, ACTION_NAMES, CrafterEnv, table_nearby
from deltasim.training.exploration import exploring_policy

NOOP = ACTION_NAMES.index("noop")
OBS = np.zeros((3, 64, 64, 3), dtype=np.uint8)


class Constant:
    """A policy that always answers `action` and records its calls and resets."""

    def __init__(self, action: int) -> None:
        self.action, self.calls, self.resets, self.infos = action, 0, [], 0

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        self.calls += 1
        return np.full(len(obs), self.action, dtype=np.int64)

    def reset(self, env_indices) -> None:
        self.resets.append(list(env_indices))

    def observe_infos(self, infos: dict) -> None:
        self.infos += 1


def put_table(env: CrafterEnv, step: tuple[int, int]) -> None:
    """A table at the player's position + step (whatever stood there is replaced)."""
    world, player = env.crafter_env._world, env.crafter_env._player
    pos = np.asarray(player.pos) + np.asarray(step)
    for obj in [o for o in world.objects if o is not player and (np.asarray(o.pos) == pos).all()]:
        world.remove(obj)
    world[pos] = "table"


def test_table_nearby_is_the_games_3x3_test():
    env = CrafterEnv(seed=5)
    _, info = env.reset()
    assert info["table_nearby"] is False and not table_nearby(env.crafter_env)
    put_table(env, (1, 1))  # diagonal: inside the 3x3 tiles around the player
    assert table_nearby(env.crafter_env)
    put_table(env, (0, 2))
    env.crafter_env._world[np.asarray(env.crafter_env._player.pos) + np.array([1, 1])] = "grass"
    assert not table_nearby(env.crafter_env)  # two tiles away: the game would not make a tool


def test_crafts_choose_the_missing_tool_and_pass_through_otherwise():
    base = Constant(NOOP)
    crafts = ToolCrafts(base, prob=1.0, seed=0)
    assert crafts(OBS).tolist() == [NOOP] * 3  # no info yet (e.g. before the first reset): the policy's actions
    infos = {"table_nearby": np.array([True, True, False]), "_table_nearby": np.ones(3, bool),
             "inventory": {"wood": np.array([1, 0, TABLE_WOOD]), "wood_pickaxe": np.array([0, 0, 0]),
                           "wood_sword": np.zeros(3, int)}, "_inventory": np.ones(3, bool)}
    observe_infos(crafts, infos)
    assert crafts(OBS).tolist() == [MAKE_PICKAXE, NOOP, NOOP]  # env 1 has no wood; env 2 no table, wood for one only
    infos["inventory"]["wood_pickaxe"] = np.array([1, 0, 0])
    infos["inventory"]["wood"] = np.array([1, 0, TABLE_WOOD + 1])  # a table and a tool: env 2 places the table
    observe_infos(crafts, infos)
    assert crafts(OBS).tolist() == [MAKE_SWORD, NOOP, PLACE_TABLE]
    infos["inventory"]["wood_sword"] = np.array([1, 0, 0])
    picks = []
    for _ in range(40):
        observe_infos(crafts, infos)
        picks.append(int(crafts(OBS)[0]))
    assert set(picks) == {MAKE_PICKAXE, MAKE_SWORD}  # both held: either, at random
    assert (crafts.crafts, crafts.tables) == (42, 41) and base.calls == 43 and base.infos == 42  # the policy saw every frame and info
    reset_policy(crafts, [2])
    assert base.resets == [[2]]
    infos["_table_nearby"] = np.array([False, True, True])  # env 0's info left out by the vector env
    observe_infos(crafts, infos)
    assert crafts(OBS).tolist() == [NOOP, NOOP, PLACE_TABLE]
    infos["facing_material"] = np.array(["tree", "tree", "tree"], dtype=object)  # trees in front of all three
    infos["inventory"]["wood"] = np.array([1, 0, TABLE_WOOD + 2])
    infos["_table_nearby"] = np.ones(3, bool)
    observe_infos(crafts, infos)
    first, chop, full = crafts(OBS).tolist()
    assert first in (MAKE_PICKAXE, MAKE_SWORD)  # making a tool comes before chopping
    assert (chop, full) == (DO, PLACE_TABLE)  # env 1 chops its tree; env 2 has wood for a table and two tools
    never = ToolCrafts(Constant(NOOP), prob=0.0)
    observe_infos(never, {"table_nearby": np.ones(3, bool), "inventory": [{"wood": 3}] * 3})
    assert never(OBS).tolist() == [NOOP] * 3
    with pytest.raises(ValueError, match="prob"):
        ToolCrafts(base, prob=1.5)


def test_crafts_make_real_tools_in_a_real_vector_env():
    """Through a real vector env's merged infos, over a do-nothing policy: env 0 has a table next to its player and
    3 wood and makes a wood pickaxe and a wood sword; env 1 has no table, grass in front and wood for a table and
    two tools, and places the table, then makes both tools. The unwrapped policy (prob 0) makes nothing."""
    names = ("place_table", "make_wood_pickaxe", "make_wood_sword")
    for prob in (1.0, 0.0):
        envs = make_real_vector_env("crafter", 2, seed=7)
        try:
            envs.reset()
            first, second = (e.unwrapped for e in envs.envs)
            put_table(first, (1, 0))
            first.crafter_env._player.inventory["wood"] = 3
            player = second.crafter_env._player
            assert not table_nearby(second.crafter_env)
            second.crafter_env._world[np.asarray(player.pos) + np.asarray(player.facing)] = "grass"
            player.inventory["wood"] = TABLE_WOOD + 2
            policy = ToolCrafts(Constant(NOOP), prob=prob, seed=0)
            _, _, _, _, infos = envs.step(np.full(2, NOOP))
            for _ in range(3):
                observe_infos(policy, infos)
                _, _, _, _, infos = envs.step(policy(np.zeros((2, 64, 64, 3), np.uint8)))
            made = infos["achievements_vector"][:, [ACHIEVEMENTS.index(a) for a in names]]
        finally:
            envs.close()
        if prob == 1.0:
            assert made[0, 0] == 0 and (made[0, 1:] >= 1).all() and made[1].tolist() == [1, 1, 1]
        else:
            assert not made.any()


def test_exploring_policy_crafts_when_configured():
    policy = exploring_policy(Constant(NOOP), DynaConfig(craft_prob=0.25), 2, len(ACTION_NAMES), seeds=(0, 1))
    assert isinstance(policy, ToolCrafts) and policy.prob == 0.25
    assert not isinstance(exploring_policy(Constant(NOOP), DynaConfig(), 2, len(ACTION_NAMES), (0, 1)), ToolCrafts)
