"""Does the dream pay what its own frames show? Rewards and unlocks against the inventory the dreamt frame draws.

    .venv/bin/python benchmarks/session36/dream_consistency.py CKPT [--envs 32] [--copies 2] [--horizon 15]
        [--extra-ckpts CKPT2 ...] [--temperature 1.0] [--extra-temperatures T2 ...]
        [--out benchmarks/results/dream_consistency.json]

The world model pays an imagined step from the heads at the action position (reward, unlock), before it samples
the Δ-tokens that draw the next frame (facts sheet 3.3): the two are drawn independently given the context. In
the game they are one event: `collect_wood` pays +1 on the step the inventory's wood count rises, a zombie's
strike costs -0.2 on the step the health count falls. From live states (`event_ceiling.py`'s: `--envs` unseen
worlds played by the checkpoint's agent, copied every 15 steps from step 30, the agent's own next `--horizon`
actions), the inventory is read from each frame (`crafter_inventory.inventory_counts`, exact on real frames) and
for each predictor (the real reference, the game reseeded, each dream) this counts, per achievement whose unlock
raises an inventory count (`RISES`), how often a paid unlock comes with the count rising in the same step's frame
and how often a count rising on a still-locked achievement is paid; and the same for health: a negative reward
against the health count falling. Beside it, each predictor's `events`: the real rewards it finds at the right
step with the right sign and the deaths within one step (`event_ceiling.py`'s `scores`, from the same states), and
each further dream's paired difference to the first (`deltasim.eval.event_recall.paired_difference`).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np
import torch

from deltasim.checkpoint import load_checkpoint
from deltasim.envs.crafter import ACHIEVEMENTS
from deltasim.envs.crafter_inventory import ITEMS, inventory_counts, slot_references
from deltasim.eval.event_recall import event_hits, paired_difference, state_counts, state_recall_interval
from deltasim.eval.live_states import play_to_snapshots, reference_futures, replay_in_dream, replay_in_game

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from event_ceiling import scores  # noqa: E402  (the same figures event_ceiling.py reports)

RESULTS = Path(__file__).parents[1] / "results"
RISES = {"collect_wood": "wood", "collect_sapling": "sapling", "collect_drink": "drink", "eat_cow": "food",
         "collect_stone": "stone", "collect_coal": "coal", "make_wood_pickaxe": "wood_pickaxe",
         "make_wood_sword": "wood_sword", "make_stone_pickaxe": "stone_pickaxe", "make_stone_sword": "stone_sword"}
"""Achievements whose unlock raises one inventory count by one (unless it is already at 9)."""
NEGATIVE = -0.05


def counts_of(frames: np.ndarray) -> np.ndarray:
    """(..., 64, 64, 3) uint8 -> (..., 16) inventory counts."""
    x = torch.from_numpy(frames).permute(*range(frames.ndim - 3), -1, -3, -2).float() / 255.0
    return inventory_counts(x, slot_references()).numpy()


def consistency(before: np.ndarray, counts: np.ndarray, unlocks: np.ndarray, locked: np.ndarray, rewards: np.ndarray,
                ok: np.ndarray, groups: np.ndarray | None = None, seed: int = 0) -> dict:
    """before (R, 16) the start frame's counts, counts (R, H, 16) each step's frame, unlocks / locked (R, H, A),
    rewards (R, H), ok (R, H) the steps that count, groups (R,) each row's state (None: one state a row). Counts
    per achievement and in all, with the shares (`*_share`: [point, 2.5%, 97.5%], bootstrap over states)."""
    groups = np.arange(len(before)) if groups is None else groups
    prev = np.concatenate([before[:, None], counts[:, :-1]], axis=1)  # (R, H, 16)
    rise, fall = counts > prev, counts < prev
    out, per_row = {}, {k: 0 for k in ("paid", "paid_and_rose", "rose_while_locked", "rose_and_paid")}
    for name, item in RISES.items():
        a, i = ACHIEVEMENTS.index(name), ITEMS.index(item)
        paid = unlocks[..., a] & ok
        rose = rise[..., i] & locked[..., a] & ok
        rows = {"paid": paid, "paid_and_rose": paid & rise[..., i], "rose_while_locked": rose,
                "rose_and_paid": rose & unlocks[..., a]}
        out[name] = {k: int(v.sum()) for k, v in rows.items()}
        per_row = {k: per_row[k] + v.sum(1) for k, v in rows.items()}
    h = ITEMS.index("health")
    neg = (rewards < NEGATIVE) & ok
    drop = fall[..., h] & ok
    health = {"negative_rewards": neg, "negative_and_dropped": neg & fall[..., h], "dropped": drop,
              "dropped_and_negative": drop & (rewards < NEGATIVE)}
    out["health"] = {k: int(v.sum()) for k, v in health.items()}
    out["all_unlocks"] = {k: int(v.sum()) for k, v in per_row.items()}
    health_rows = {k: v.sum(1) for k, v in health.items()}
    for group, rows, pairs in (("all_unlocks", per_row, (("paid_and_rose", "paid"), ("rose_and_paid", "rose_while_locked"))),
                               ("health", health_rows, (("negative_and_dropped", "negative_rewards"),
                                                        ("dropped_and_negative", "dropped")))):
        for num, den in pairs:
            share = float(rows[num].sum() / max(rows[den].sum(), 1))
            interval = state_recall_interval(rows[den][:, None], rows[num][:, None], groups, seed) or [share, share]
            out[group][f"{num}_share"] = [share, *interval]
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("ckpt", type=Path)
    parser.add_argument("--envs", type=int, default=32)
    parser.add_argument("--snapshots", type=int, nargs="+", default=list(range(30, 300, 15)))
    parser.add_argument("--copies", type=int, default=2)
    parser.add_argument("--horizon", type=int, default=15)
    parser.add_argument("--seed", type=int, default=60_000)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--extra-ckpts", type=Path, nargs="*", default=[])
    parser.add_argument("--temperature", type=float, default=1.0, help="the dreams' Δ-token sampling temperature")
    parser.add_argument("--extra-temperatures", type=float, nargs="*", default=None,
                        help="one temperature per --extra-ckpts file (default: --temperature for all)")
    parser.add_argument("--out", type=Path, default=RESULTS / "dream_consistency.json")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    start = time.perf_counter()
    ckpt = load_checkpoint(args.ckpt)
    snaps = play_to_snapshots(ckpt, args.envs, sorted(set(args.snapshots)), ckpt.config.actor_critic.burn_in,
                              args.seed)
    n, horizon, copies = len(snaps), args.horizon, args.copies
    real = np.zeros((n, horizon, 64, 64, 3), np.uint8)

    def keep_real(k, t, env, obs):
        real[k, t] = obs

    ref = reference_futures(ckpt, snaps, horizon, args.seed + 1, on_step=keep_real)
    start_counts = counts_of(np.stack([s.frames[-1] for s in snaps]))  # (S, 16)
    unlocked0 = np.stack([s.unlocked[-1] for s in snaps])  # (S, A)
    ref_ok = ref["valid"] & (np.cumsum(ref["terminated"], 1) - ref["terminated"] == 0)

    def locked_before(unlocks: np.ndarray, first: np.ndarray) -> np.ndarray:
        seen = first[:, None] | (np.cumsum(unlocks, axis=1) - unlocks > 0)  # (R, H, A) unlocked before the step
        return ~seen

    result = {"ckpt": str(args.ckpt), "temperature": args.temperature, "states": n, "copies": copies, "horizon": horizon, "predictors": {}}
    result["predictors"]["real"] = consistency(start_counts, counts_of(real), ref["unlocks"],
                                               locked_before(ref["unlocks"], unlocked0), ref["rewards"], ref_ok)
    print("real", json.dumps(result["predictors"]["real"]["all_unlocks"]),
          json.dumps(result["predictors"]["real"]["health"]), flush=True)
    rows = [s for s in snaps for _ in range(copies)]
    actions = np.repeat(ref["actions"], copies, axis=0)
    valid = np.repeat(ref["valid"], copies, axis=0)
    before = np.repeat(start_counts, copies, axis=0)
    first = np.repeat(unlocked0, copies, axis=0)
    game = np.zeros((len(rows), horizon, 64, 64, 3), np.uint8)
    game_ok = np.zeros((len(rows), horizon), bool)

    def keep_game(k, t, env, obs):
        game[k, t], game_ok[k, t] = obs, True

    g_rewards, g_ends, g_unlocks = replay_in_game(rows, actions, args.seed + 7, on_step=keep_game)
    ok = game_ok & valid & (np.cumsum(g_ends, 1) - g_ends == 0)
    ref_rows = {k: np.repeat(v, copies, axis=0) for k, v in ref.items()}
    groups = np.repeat(np.arange(n), copies)  # (R,) each row's state
    result["predictors"]["game_fresh_draws"] = consistency(before, counts_of(game), g_unlocks,
                                                           locked_before(g_unlocks, first), g_rewards, ok, groups)
    result["predictors"]["game_fresh_draws"]["events"] = scores(g_rewards, g_ends, ref_rows)
    first_counts = None  # the first dream's per-state event counts, the base of the paired differences
    print("game", json.dumps(result["predictors"]["game_fresh_draws"]["all_unlocks"]), flush=True)
    extra_temperatures = args.extra_temperatures or [args.temperature] * len(args.extra_ckpts)
    if len(extra_temperatures) != len(args.extra_ckpts):
        parser.error("--extra-temperatures needs one value per --extra-ckpts file")
    for k, (path, temperature) in enumerate(zip([args.ckpt, *args.extra_ckpts], [args.temperature, *extra_temperatures],
                                                strict=True)):
        source = ckpt if k == 0 else load_checkpoint(path)
        name = "dream" if k == 0 else f"dream:{path.name.removesuffix('.safetensors')}@{temperature:g}"
        dream = np.zeros((len(rows), horizon, 64, 64, 3), np.uint8)

        def keep_dream(part, t, obs, frames=dream):
            frames[part, t] = obs

        d_rewards, d_ends, d_unlocks = replay_in_dream(source, rows, actions, args.seed + 11, on_step=keep_dream,
                                                       temperature=temperature)
        ok = valid & (np.cumsum(d_ends, 1) - d_ends == 0)
        result["predictors"][name] = consistency(before, counts_of(dream), d_unlocks, locked_before(d_unlocks, first),
                                                 d_rewards, ok, groups)
        result["predictors"][name]["events"] = scores(d_rewards, d_ends, ref_rows)
        counts = state_counts(event_hits(d_rewards, d_ends, ref_rows), groups)
        if first_counts is None:
            first_counts = counts
        else:
            result["predictors"][name]["paired_minus_first"] = paired_difference(first_counts, counts, seed=args.seed)
        print(name, json.dumps(result["predictors"][name]), flush=True)
    result["seconds"] = round(time.perf_counter() - start, 1)
    result["load_average"] = [round(x, 2) for x in os.getloadavg()]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
