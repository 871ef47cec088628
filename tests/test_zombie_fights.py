"""ZombieFights on the real Crafter env: the privileged `adjacent_zombie` info, the fight's actions, a real kill."""

from __future__ import annotations

import crafter
import numpy as np
import pytest

from deltasim.config import DynaConfig
from deltasim.data.policies import observe_infos, reset_policy
from deltasim.data.zombie_fights import DO, MOVE_TOWARD, ZombieFights
from deltasim.envs.crafter import ACHIEVEMENTS, ACTION_NAMES, CrafterEnv, adjacent_zombie_direction
from deltasim.training.exploration import exploring_policy

NOOP = ACTION_NAMES.index("noop")


class Constant:
    """A policy that always answers `action` and records its calls."""

    def __init__(self, action: int) -> None:
        self.action, self.calls, self.resets = action, 0, []

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        self.calls += 1
        return np.full(len(obs), self.action, dtype=np.int64)

    def reset(self, env_indices) -> None:
        self.resets.append(list(env_indices))


def add_zombie(env: CrafterEnv, step: tuple[int, int]) -> crafter.objects.Zombie:
    """A zombie on grass at the player's position + step."""
    world, player = env.crafter_env._world, env.crafter_env._player
    pos = np.asarray(player.pos) + np.asarray(step)
    for obj in [o for o in world.objects if o is not player and (np.asarray(o.pos) == pos).all()]:
        world.remove(obj)
    world[pos] = "grass"
    zombie = crafter.objects.Zombie(world, pos, player)
    world.add(zombie)
    return zombie


def test_adjacent_zombie_direction_in_the_real_env():
    env = CrafterEnv(seed=3)
    env.reset()
    for obj in [o for o in env.crafter_env._world.objects if isinstance(o, crafter.objects.Zombie)]:
        env.crafter_env._world.remove(obj)
    assert adjacent_zombie_direction(env.crafter_env).tolist() == [0, 0]
    zombie = add_zombie(env, (0, 1))
    assert adjacent_zombie_direction(env.crafter_env).tolist() == [0, 1]
    env.crafter_env._world.move(zombie, np.asarray(env.crafter_env._player.pos) + np.array([2, 1]))
    assert adjacent_zombie_direction(env.crafter_env).tolist() == [0, 0]  # distance 3: cannot hit
    _, info = env.reset()
    assert info["adjacent_zombie"].shape == (2,) and info["adjacent_zombie"].dtype == np.int64


def test_fight_turns_then_strikes_and_ends_with_the_zombie():
    base = Constant(NOOP)
    fights = ZombieFights(base, prob=1.0, max_steps=4, seed=0)
    obs = np.zeros((2, 64, 64, 3), dtype=np.uint8)
    near = {"adjacent_zombie": np.array([[1, 0], [0, 0]])}
    observe_infos(fights, near)
    assert fights(obs).tolist() == [MOVE_TOWARD[(1, 0)], NOOP]  # turn to face it; env 1 has no zombie
    assert fights(obs).tolist() == [DO, NOOP] and fights.fights == 1
    observe_infos(fights, {"adjacent_zombie": np.array([[0, -1], [0, 0]])})  # it stepped round the player
    assert fights(obs).tolist() == [MOVE_TOWARD[(0, -1)], NOOP]
    assert fights(obs).tolist() == [DO, NOOP]
    assert fights(obs).tolist() == [MOVE_TOWARD[(0, -1)], NOOP]  # max_steps reached: a new fight, a new turn
    observe_infos(fights, {"adjacent_zombie": np.zeros((2, 2), dtype=np.int64)})
    assert fights(obs).tolist() == [NOOP, NOOP] and base.calls == 6  # the policy saw every frame
    reset_policy(fights, [0])
    assert base.resets == [[0]]
    never = ZombieFights(Constant(NOOP), prob=0.0)
    observe_infos(never, near)
    assert never(obs).tolist() == [NOOP, NOOP]
    assert ZombieFights(Constant(NOOP), prob=1.0)(obs).tolist() == [NOOP, NOOP]  # no info (e.g. Atari): no fight
    with pytest.raises(ValueError, match="prob"):
        ZombieFights(base, prob=1.5)
    with pytest.raises(ValueError, match="max_steps"):
        ZombieFights(base, prob=0.5, max_steps=0)


@pytest.mark.parametrize("prob", [1.0, 0.0])
def test_fighting_kills_real_zombies(prob: float):
    """Five bare-handed hits kill a zombie: the fighting wrapper over a do-nothing policy gets `defeat_zombie`
    within 30 steps in at least 3 of 4 worlds (a zombie may wander off: 1 in 30 did), the do-nothing policy
    alone in none."""
    kills = 0
    for seed in (11, 12, 13, 14):
        env = CrafterEnv(seed=seed)
        env.reset()
        add_zombie(env, (1, 0))
        policy = ZombieFights(Constant(NOOP), prob=prob, seed=0)
        observe_infos(policy, {"adjacent_zombie": adjacent_zombie_direction(env.crafter_env)[None]})
        for _ in range(30):
            _, _, terminated, _, info = env.step(int(policy(np.zeros((1, 64, 64, 3), dtype=np.uint8))[0]))
            observe_infos(policy, {"adjacent_zombie": info["adjacent_zombie"][None]})
            if info["achievements_vector"][ACHIEVEMENTS.index("defeat_zombie")] or terminated:
                break
        kills += int(info["achievements_vector"][ACHIEVEMENTS.index("defeat_zombie")] >= 1)
    assert kills >= 3 if prob == 1.0 else kills == 0


def test_exploring_policy_fights_when_configured():
    dyna = DynaConfig(fight_prob=0.5, fight_steps=7)
    policy = exploring_policy(Constant(NOOP), dyna, 2, len(ACTION_NAMES), seeds=(0, 1))
    assert isinstance(policy, ZombieFights) and (policy.prob, policy.max_steps) == (0.5, 7)
    assert not isinstance(exploring_policy(Constant(NOOP), DynaConfig(), 2, len(ACTION_NAMES), (0, 1)), ZombieFights)
