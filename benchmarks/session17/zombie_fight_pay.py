"""Session 17, issue 13: does the dream pay fighting a zombie as the game does? The shipped agent never kills the
zombie next to it (`zombie_response.py`: 0 kills in 32 episodes, `do` in 23% of the steps it faces one), and
zombies take two thirds of its health. Here real test worlds (seeds 50 000+) are played by the checkpoint's agent
and copied whenever a zombie stands next to the awake player (at most once per `--gap` steps per world, up to
`--states` copies; `option_pay.Snapshot`). From each copy, `--samples` times, an option runs `--horizon` steps in
a copy of the real env and in the dream started from the same real context (`option_pay.run_real`/`run_dream`):

- `agent`: the checkpoint's actor-critic (on-policy);
- `fight`: a move toward the zombie (its tile is taken, so the player turns to face it), then `do` every step
  (5 bare-handed hits kill a zombie; it hits back for 2 every 6 steps);
- `flee`: a move away from the zombie every step.

Per option, game and dream: deaths and zombie kills (`defeat_zombie`, first kills of the episode) per 100
episodes with 95% bootstrap intervals over the copied states, and the summed reward (unlocks and health changes,
0.1 per point). A dream that pays `fight` as the game does can teach it.

    .venv/bin/python benchmarks/session17/zombie_fight_pay.py CKPT [--states 64] --out OUT.json
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from option_pay import run_dream, run_real, summary  # noqa: E402

from deltasim.checkpoint import load_checkpoint  # noqa: E402
from deltasim.data.zombie_fights import DO, MOVE_TOWARD  # noqa: E402
from deltasim.envs.crafter import ACHIEVEMENTS, CrafterEnv, adjacent_zombie_direction  # noqa: E402
from deltasim.eval.live_states import Snapshot, play_to_snapshots  # noqa: E402

DEFEAT = ACHIEVEMENTS.index("defeat_zombie")


def zombie_snapshots(ckpt, envs: int, states: int, gap: int, seed: int, burn_in: int = 5,
                     max_steps: int = 400) -> tuple[list[Snapshot], np.ndarray]:
    """Copies of real states with a zombie next to the awake player, and the (N, 2) direction to it."""
    last, dirs = np.full(envs, -gap), []

    def near_zombie(k: int, env: CrafterEnv, t: int) -> bool:
        toward = adjacent_zombie_direction(env.crafter_env)  # (0, 0): none next to the player
        if env.crafter_env._player.sleeping or not toward.any() or t - last[k] < gap:
            return False
        last[k] = t
        dirs.append(toward)
        return True

    snaps = play_to_snapshots(ckpt, envs, [max_steps], burn_in, seed, should_copy=near_zombie, limit=states)
    return snaps, np.stack(dirs)


class ScriptedActor:
    """`fight` or `flee` from each row's zombie direction."""

    def __init__(self, option: str, dirs: np.ndarray) -> None:
        self.option, self.dirs, self.t = option, dirs, 0
        self.toward = np.array([MOVE_TOWARD[tuple(int(v) for v in d)] for d in dirs])
        self.away = np.array([MOVE_TOWARD[tuple(int(-v) for v in d)] for d in dirs])

    def __call__(self, obs: np.ndarray, unlocked: np.ndarray) -> np.ndarray:
        t, self.t = self.t, self.t + 1
        if self.option == "flee":
            return self.away
        return self.toward if t == 0 else np.full(len(self.dirs), DO)


def per_100_interval(values: np.ndarray, groups: np.ndarray, seed: int) -> list:
    """Mean of `values` (N,) per 100 rows and its 95% bootstrap interval over the starts (`groups`)."""
    per_start = np.array([values[groups == g].mean() for g in np.unique(groups)])
    picks = np.random.default_rng(seed).integers(0, len(per_start), size=(2000, len(per_start)))
    low, high = np.percentile(100.0 * per_start[picks].mean(axis=1), [2.5, 97.5])
    return [round(100.0 * float(per_start.mean()), 1), [round(float(low), 1), round(float(high), 1)]]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("ckpt", type=Path)
    parser.add_argument("--envs", type=int, default=32)
    parser.add_argument("--states", type=int, default=64)
    parser.add_argument("--gap", type=int, default=20)
    parser.add_argument("--samples", type=int, default=4)
    parser.add_argument("--horizon", type=int, default=20)
    parser.add_argument("--seed", type=int, default=50_000)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    ckpt = load_checkpoint(args.ckpt)
    snaps, dirs = zombie_snapshots(ckpt, args.envs, args.states, args.gap, args.seed)
    print(f"{len(snaps)} states with an adjacent zombie, episode steps {min(s.step for s in snaps)}-"
          f"{max(s.step for s in snaps)}", flush=True)
    rows = [s for s in snaps for _ in range(args.samples)]
    row_dirs = np.repeat(dirs, args.samples, axis=0)
    groups = np.repeat(np.arange(len(snaps)), args.samples)
    result = {"ckpt": str(args.ckpt), "states": len(snaps), "samples": args.samples, "horizon": args.horizon,
              "steps": [s.step for s in snaps], "options": {}}
    for o, option in enumerate(("agent", "fight", "flee")):
        out = {}
        for world, run in (("game", run_real), ("dream", run_dream)):
            actor = None if option == "agent" else ScriptedActor(option, row_dirs)
            counts, paid, died = run(option, ckpt, rows, args.horizon, args.seed + o, actor=actor)
            out[world] = {**summary(counts, paid, died, groups, args.seed),
                          "deaths_per_100_ci95": per_100_interval(died.astype(float), groups, args.seed),
                          "defeat_zombie_per_100_ci95": per_100_interval(counts[:, DEFEAT], groups, args.seed)}
        result["options"][option] = out
        print(option, json.dumps(out), flush=True)
    args.out.write_text(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
