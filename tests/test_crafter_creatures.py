"""`adjacent_zombies` on frames rendered by the real Crafter renderer: a zombie placed on each of the 4 tiles next
to the player (on grass, sand and path, by day and by night) is found there and nowhere else; a cow is not a zombie."""

import numpy as np
import pytest
from crafter import objects

from deltasim.envs.crafter import CrafterEnv
from deltasim.envs.crafter_creatures import ORTHOGONAL, adjacent_zombies

STEPS = {(2, 4): (0, -1), (3, 3): (-1, 0), (3, 5): (1, 0), (4, 4): (0, 1)}  # tile (row, column) -> world (dx, dy)


def cleared_world(seed: int, ground: str) -> CrafterEnv:
    env = CrafterEnv(seed=seed)
    env.reset()
    world, player = env.crafter_env._world, env.crafter_env._player
    for obj in list(world.objects):
        if obj is not player and np.abs(obj.pos - player.pos).sum() <= 2:
            world.remove(obj)
    for dx, dy in STEPS.values():
        world[player.pos + np.array([dx, dy])] = ground
    return env


@pytest.mark.parametrize("ground", ["grass", "sand", "path"])
@pytest.mark.parametrize("daylight", [1.0, 0.2])
def test_a_zombie_next_to_the_player_is_found_on_its_tile_only(ground: str, daylight: float) -> None:
    env = cleared_world(3, ground)
    world, player = env.crafter_env._world, env.crafter_env._player
    world.daylight = daylight
    assert not adjacent_zombies(env.crafter_env.render()).any()
    for j, tile in enumerate(ORTHOGONAL):
        zombie = objects.Zombie(world, player.pos + np.array(STEPS[tile]), player)
        world.add(zombie)
        found = adjacent_zombies(env.crafter_env.render())
        expected = np.zeros(4, bool)
        expected[j] = True
        np.testing.assert_array_equal(found, expected)
        world.remove(zombie)


def test_a_cow_next_to_the_player_is_not_a_zombie() -> None:
    env = cleared_world(4, "grass")
    world, player = env.crafter_env._world, env.crafter_env._player
    for tile in ORTHOGONAL:
        world.add(objects.Cow(world, player.pos + np.array(STEPS[tile])))
    frames = np.stack([env.crafter_env.render()] * 2)
    assert adjacent_zombies(frames).shape == (2, 4)
    assert not adjacent_zombies(frames).any()


def test_the_zombie_weight_makes_an_error_on_a_zombie_tile_cost_more() -> None:
    import torch

    from deltasim.config import TokenizerConfig
    from deltasim.models.reconstruction_loss import reconstruction_terms, zombie_map

    env = cleared_world(3, "grass")
    world, player = env.crafter_env._world, env.crafter_env._player
    for obj in [o for o in world.objects if isinstance(o, objects.Zombie)]:
        world.remove(obj)
    world.add(objects.Zombie(world, player.pos + np.array(STEPS[(3, 5)]), player))  # right of the player, alone
    target = torch.as_tensor(env.crafter_env.render()).permute(2, 0, 1)[None].float() / 255
    weights = zombie_map(target, 10.0)
    assert weights.shape == (1, 1, 64, 64)
    assert torch.all(weights[0, 0, 21:28, 35:42] == 10.0) and float(weights.sum()) == 64 * 64 + 9 * 49
    config, plain = TokenizerConfig(zombie_weight=10.0), TokenizerConfig()
    on_zombie, on_grass = target.clone(), target.clone()
    on_zombie[..., 22, 37] += 0.5
    on_grass[..., 22, 10] += 0.5
    weighted = [reconstruction_terms(target, r, config).l2_loss for r in (on_zombie, on_grass)]
    uniform = [reconstruction_terms(target, r, plain).l2_loss for r in (on_zombie, on_grass)]
    torch.testing.assert_close(uniform[0], uniform[1])
    assert float(weighted[0]) > 5 * float(weighted[1])
    assert reconstruction_terms(target, on_zombie, config).mse == reconstruction_terms(target, on_zombie, plain).mse
