"""Session 17, issue 13: what does a checkpoint's native agent do when a zombie stands next to it? Every measured
agent dies at Crafter's first dusk, zombies taking two thirds of its health (`session16/sleep_and_deaths.py`).
A zombie has 5 health, a bare-handed `do` takes 1, and an adjacent zombie hits for 2 every 6 steps, so facing it
and pressing `do` five times kills it for ~2-4 health lost. On real test worlds (seeds 5000+, temperature 1), at
every step with a zombie at Manhattan distance 1 this counts whether the player faces it and what it does:
`do` (attacks if facing), a move toward it (turns to face it: the tile is taken), a move away, or anything else.

    .venv/bin/python benchmarks/session17/zombie_response.py CKPT|random [--episodes 32] --out OUT.json
"""

from __future__ import annotations

import argparse
import collections
import json
import sys
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "session16"))
from sleep_and_deaths import RealEpisodes, damage_source  # noqa: E402

from deltasim.data.zombie_fights import DO, MOVE_TOWARD  # noqa: E402
from deltasim.envs.crafter import adjacent_zombie_direction  # noqa: E402

STEP_OF_MOVE = {action: np.array(step) for step, action in MOVE_TOWARD.items()}
"""Move action -> its unit step."""


def response(action: int, player, toward: np.ndarray) -> str:
    """How `action` answers the zombie at step `toward` from the player."""
    if action == DO:
        return "do_facing" if tuple(player.facing) == tuple(toward) else "do_not_facing"
    if action in STEP_OF_MOVE:
        return "move_toward" if (STEP_OF_MOVE[action] == toward).all() else (
            "move_away" if (STEP_OF_MOVE[action] == -toward).all() else "move_side")
    return "other"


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
    answers, facing, lost, kills = collections.Counter(), collections.Counter(), collections.Counter(), 0
    for _, env, action, step in episodes.steps():
        player = env.crafter_env._player
        toward = adjacent_zombie_direction(env.crafter_env)  # (0, 0): none next to the player
        if not player.sleeping and toward.any():
            facing["facing" if tuple(player.facing) == tuple(toward) else "not_facing"] += 1
            answers[response(action, player, toward)] += 1
        health, defeated = player.health, player.achievements["defeat_zombie"]
        step()
        kills += player.achievements["defeat_zombie"] - defeated
        if player.health < health:
            lost[damage_source(env)] += health - player.health
    lengths = episodes.lengths
    steps = sum(answers.values())
    result = {
        "ckpt": args.ckpt, "episodes": n, "mean_length": float(lengths.mean()),
        "steps_with_adjacent_zombie": steps, "per_episode": steps / n,
        "facing_share": facing["facing"] / max(1, steps),
        "response_share": {k: round(v / max(1, steps), 4) for k, v in sorted(answers.items())},
        "p_do_when_facing": answers["do_facing"] / max(1, facing["facing"]),
        "zombies_killed": kills, "health_lost_by_source": dict(lost),
    }
    print(json.dumps(result, indent=1))
    args.out.write_text(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
