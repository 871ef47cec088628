"""Does the dream pay what the game pays for behaviour the data never showed? Game and dream from the same states.

    .venv/bin/python benchmarks/option_pay.py CKPT [--envs 32] [--snapshots 40 80 120 160 200] [--samples 4]
        [--horizon 30] [--options agent random sleep table] [--out benchmarks/results/option_pay.json]

`dream_unlocks.py` compares the dream with the game only under the actions the store's episodes took: a real
env cannot be restored to a stored frame. Here the real states are live instead: `--envs` real Crafter worlds
(test seeds, never trained on) are played by the checkpoint's own actor-critic, and at each of `--snapshots`
steps every running episode is copied (`copy.deepcopy` of the env: the same world, creatures and hidden
counters). From each copied state, `--samples` times over, an *option* runs for `--horizon` steps twice: in a
copy of the real env, and in the dream started from that state's real context (its last 5 transitions and the
unlocked achievements, as every dream start). Per option, counted up to the first end:

- `agent`: the checkpoint's actor-critic (burned in on the context, temperature 1): on-policy pay;
- `random`: uniform random actions: the pay for behaviour the agent does not show;
- `sleep`: `sleep` once, then `noop` (the game keeps a sleeper asleep until its energy is full, ~11 steps per
  missing point): only from states with energy below the maximum and `wake_up` still open;
- `table`: `place_table` once, then `noop`: only from states with >= 2 wood and `place_table` still open
  (the game places it only when the player faces grass, sand or path).

Reported per option: unlocks per 100 episodes by achievement, the summed reward, deaths per 100 (also split by the
episode's step at the copy: by day, or from `DUSK` = 150 on, when the light falls and zombies come), and the total's 95% bootstrap
interval over starts, for the game and the dream. A dream that underpays an option cannot teach it.
"""

from __future__ import annotations

import argparse
import copy
import json
from pathlib import Path

import numpy as np
import torch

from deltasim.checkpoint import load_checkpoint
from deltasim.dream.registration import make_dream_vector_env
from deltasim.envs.crafter import ACHIEVEMENTS, ACTION_NAMES
from deltasim.eval.live_states import AgentActor, Snapshot, play_to_snapshots, snapshot_contexts

RESULTS = Path(__file__).parent / "results"
SLEEP, NOOP, TABLE = (ACTION_NAMES.index(a) for a in ("sleep", "noop", "place_table"))
DUSK = 150
"""Episode step from which Crafter's daylight falls (darkest at 210 of every 300) and zombies multiply."""
# The live states (`Snapshot`, `play_to_snapshots`, `snapshot_contexts`) live in `deltasim.eval.live_states`.


def eligible(option: str, snap: Snapshot) -> bool:
    """Whether the option can pay anything from this state."""
    open_ = ~snap.unlocked[-1]
    if option == "sleep":
        return snap.inventory["energy"] < 9 and bool(open_[ACHIEVEMENTS.index("wake_up")])
    if option == "table":
        return snap.inventory["wood"] >= 2 and bool(open_[ACHIEVEMENTS.index("place_table")])
    return True


class OptionActor:
    """The actions of one option for N rows (the agent's policy is burned in on the contexts)."""

    def __init__(self, option: str, ckpt, snaps: list[Snapshot], seed: int) -> None:
        self.option, self.t, self.n = option, 0, len(snaps)
        self.rng = np.random.default_rng(seed)
        self.agent = AgentActor(ckpt, snaps, seed) if option == "agent" else None

    def __call__(self, obs: np.ndarray, unlocked: np.ndarray) -> np.ndarray:
        t, self.t = self.t, self.t + 1
        if self.agent is not None:
            return self.agent(obs, unlocked)
        if self.option == "random":
            return self.rng.integers(0, len(ACTION_NAMES), size=self.n)
        first = SLEEP if self.option == "sleep" else TABLE
        return np.full(self.n, first if t == 0 else NOOP)


def run_real(option: str, ckpt, snaps: list[Snapshot], horizon: int, seed: int,
             actor=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(N, A) unlocks, (N,) summed rewards and (N,) deaths of the option in copies of the real states (`actor`:
    any callable (obs, unlocked) -> actions in place of the named option's `OptionActor`)."""
    envs = [copy.deepcopy(s.env) for s in snaps]
    actor = OptionActor(option, ckpt, snaps, seed) if actor is None else actor
    obs = np.stack([s.frames[-1] for s in snaps])
    unlocked = np.stack([s.unlocked[-1] for s in snaps])
    start = unlocked.copy()
    alive, paid = np.ones(len(snaps), dtype=bool), np.zeros(len(snaps))
    died = np.zeros(len(snaps), dtype=bool)
    for _ in range(horizon):
        actions = actor(obs, unlocked)
        for k in np.flatnonzero(alive):
            o, r, terminated, truncated, info = envs[k].step(int(actions[k]))
            obs[k], unlocked[k] = o, info["achievements_vector"] > 0
            paid[k] += r
            died[k] = terminated
            alive[k] = not (terminated or truncated)
    return (unlocked & ~start).astype(float), paid, died


def run_dream(option: str, ckpt, snaps: list[Snapshot], horizon: int, seed: int,
              actor=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(N, A) unlocks, (N,) summed rewards and (N,) deaths of the option in the dream from the states' real
    contexts (`actor` as in `run_real`); a dream without achievement memory unlocks nothing."""
    env = make_dream_vector_env(ckpt, num_envs=len(snaps), horizon=horizon + 1)
    obs, _ = env.reset(seed=seed, options={"starts": snapshot_contexts(snaps)})
    actor = OptionActor(option, ckpt, snaps, seed) if actor is None else actor
    unlocked = np.stack([s.unlocked[-1] for s in snaps])
    alive, died = np.ones(len(snaps), dtype=bool), np.zeros(len(snaps), dtype=bool)
    total, paid = np.zeros((len(snaps), len(ACHIEVEMENTS))), np.zeros(len(snaps))
    for _ in range(horizon):
        obs, rewards, terminated, _, _ = env.step(actor(np.asarray(obs), unlocked))
        new = env.dream.last_unlocks.cpu().numpy()  # (N, A); (N, 0) for a dream without achievement memory
        if new.shape[1]:  # a memoryless dream unlocks nothing (its rewards are still paid below)
            total += new & alive[:, None]
            unlocked |= new
        paid += np.asarray(rewards) * alive
        died |= alive & np.asarray(terminated)
        alive &= ~np.asarray(terminated)
    env.close()
    return total, paid, died


def summary(counts: np.ndarray, paid: np.ndarray, died: np.ndarray, groups: np.ndarray, seed: int) -> dict:
    """Per 100 episodes; the total's interval bootstraps over starts (`groups`: the start of each row)."""
    per_start = np.array([counts[groups == g].sum(axis=1).mean() for g in np.unique(groups)])
    picks = np.random.default_rng(seed).integers(0, len(per_start), size=(2000, len(per_start)))
    boot = 100.0 * per_start[picks].mean(axis=1)
    by = {a: round(100.0 * float(counts[:, i].mean()), 1) for i, a in enumerate(ACHIEVEMENTS) if counts[:, i].any()}
    return {"unlocks_per_100": [round(100.0 * float(per_start.mean()), 1),
                                [round(float(q), 1) for q in np.percentile(boot, [2.5, 97.5])]],
            "reward_per_100": round(100.0 * float(paid.mean()), 1),
            "deaths_per_100": round(100.0 * float(died.mean()), 1), "by_achievement": by}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("ckpt", type=Path)
    parser.add_argument("--envs", type=int, default=32)
    parser.add_argument("--snapshots", type=int, nargs="+", default=[40, 80, 120, 160, 200])
    parser.add_argument("--samples", type=int, default=4)
    parser.add_argument("--horizon", type=int, default=30)
    parser.add_argument("--options", nargs="+", default=["agent", "random", "sleep", "table"],
                        choices=["agent", "random", "sleep", "table"])
    parser.add_argument("--seed", type=int, default=50_000, help="real world seeds: seed, seed + 1, ...")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--out", type=Path, default=RESULTS / "option_pay.json")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    ckpt = load_checkpoint(args.ckpt)
    if ckpt.config.world_model.num_achievements == 0:
        raise SystemExit(f"{args.ckpt}: its world model has no achievement memory (no unlocks to count)")
    snaps = play_to_snapshots(ckpt, args.envs, sorted(set(args.snapshots)), 5, args.seed)
    result = {"ckpt": str(args.ckpt), "envs": args.envs, "snapshots": args.snapshots, "samples": args.samples,
              "horizon": args.horizon, "states": len(snaps), "unit": "unlocks per 100 episodes of the option",
              "options": {}}
    for o, option in enumerate(args.options):
        starts = [s for s in snaps if eligible(option, s)]
        if not starts:
            result["options"][option] = {"states": 0}
            continue
        rows = [s for s in starts for _ in range(args.samples)]
        groups = np.repeat(np.arange(len(starts)), args.samples)
        real = run_real(option, ckpt, rows, args.horizon, args.seed + o)
        dream = run_dream(option, ckpt, rows, args.horizon, args.seed + o)
        result["options"][option] = {"states": len(starts), "game": summary(*real, groups, args.seed),
                                     "dream": summary(*dream, groups, args.seed)}
        dusk = np.array([s.step >= DUSK for s in rows])  # deaths by the time of day of the copy
        result["options"][option]["deaths_day_dusk"] = {
            name: {"rows": int(m.sum()), "game": round(float(real[2][m].mean()), 3) if m.any() else None,
                   "dream": round(float(dream[2][m].mean()), 3) if m.any() else None}
            for name, m in (("day", ~dusk), ("dusk_and_night", dusk))}
        if option == "sleep":  # wake-ups by the energy the sleeper starts with
            energy, wake = np.array([s.inventory["energy"] for s in rows]), ACHIEVEMENTS.index("wake_up")
            result["options"][option]["wake_up_by_energy"] = {
                int(e): {"rows": int((energy == e).sum()), "game": round(float(real[0][energy == e, wake].mean()), 3),
                         "dream": round(float(dream[0][energy == e, wake].mean()), 3)} for e in np.unique(energy)}
        print(option, json.dumps(result["options"][option]), flush=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
