"""Where the dream loses the zombie strikes: is the zombie still next to the player in the dreamt frame?

    .venv/bin/python benchmarks/zombie_strikes.py CKPT [--envs 64] [--copies 2] [--horizon 15] [--threads 1]
        [--extra-ckpts CKPT2 ...] [--out benchmarks/results/zombie_strikes.json] [--png PATH]

Almost every negative reward an agent meets in Crafter is a zombie's strike: a zombie on one of the 4 tiles
orthogonally next to the player whose hidden cooldown (5 steps after a strike, counted down only while it stands
there) is spent. From live states (`event_ceiling.py`'s: `--envs` unseen worlds played by the checkpoint's agent,
copied every 15 steps from step 30, the agent's own next `--horizon` actions as the reference), each real strike
(a step with a negative reward whose real frame shows a zombie next to the player) is split by what the dream
shows at that step: a zombie next to the player in its frame (`crafter_creatures.adjacent_zombies`, exact on real
frames) or not, and whether it paid a negative reward there. The game itself, its world generator reseeded
(`replay_in_game`), is the same table for a simulator that knows every hidden counter. Also: how often each
predictor's frame keeps a zombie where the real frame has one, and how often it strikes when it shows one.
The tokenizer alone (rows `tokenizer_one_step`: each real step decoded from its true Δ-tokens and the real previous
frame; `tokenizer_open_loop`: from the previously decoded frame) says how much of the loss is the decoder's.
Steps are grouped h = 1 (the dream's context all real), 2-5 and 6-15; counts are over rows (each state
`--copies` times, the reference's strikes repeated), intervals bootstrap over states.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np
import torch
from einops import rearrange
from event_ceiling import scores  # the same figures event_ceiling.py reports (this folder is on sys.path)
from PIL import Image

from deltasim.checkpoint import Checkpoint, load_checkpoint
from deltasim.envs.crafter_creatures import adjacent_zombies
from deltasim.eval.live_states import (
    Snapshot,
    play_to_snapshots,
    reference_futures,
    replay_in_dream,
    replay_in_game,
)
from deltasim.models.build import build_components

RESULTS = Path(__file__).parent / "results"
BUCKETS = {"h1": slice(0, 1), "h2-5": slice(1, 5), "h6-15": slice(5, 15)}
NEGATIVE = -0.05


def ratio_interval(hits: np.ndarray, totals: np.ndarray, groups: np.ndarray, seed: int,
                   draws: int = 2000) -> list[float]:
    """95% bootstrap interval of sum(hits) / sum(totals) over rows, resampling the groups (a state's copies stay
    together)."""
    ids, inverse = np.unique(groups, return_inverse=True)
    h, t = np.bincount(inverse, hits, len(ids)), np.bincount(inverse, totals, len(ids))
    pick = np.random.default_rng(seed).integers(0, len(ids), (draws, len(ids)))
    ratios = h[pick].sum(1) / np.maximum(t[pick].sum(1), 1)
    return [round(float(x), 3) for x in np.percentile(ratios, [2.5, 97.5])]


def strike_table(real_strike: np.ndarray, real_adjacent: np.ndarray, adjacent: np.ndarray, rewards: np.ndarray,
                 valid: np.ndarray, groups: np.ndarray, seed: int) -> dict[str, dict]:
    """Per step bucket, of the real strikes (R, H): how many the predictor's frame shows with a zombie next to the
    player, and of those and the others how many it paid a negative reward at; where the real frame shows one, how
    often the predictor's does; where the predictor's frame shows one, how often it strikes. `ci95_*`: bootstrap
    over the states (`groups`) of the recall and of the share of strikes shown."""
    paid = rewards < NEGATIVE
    out = {}
    for name, cut in BUCKETS.items():
        s, a, p, v, ra = (x[:, cut] for x in (real_strike, adjacent, paid, valid, real_adjacent))
        n = int(s.sum())
        out[name] = {
            "real_strikes": n,
            "shown_next_to_player": int((s & a).sum()),
            "paid_where_shown": int((s & a & p).sum()),
            "paid_where_not_shown": int((s & ~a & p).sum()),
            "recall": round(float((s & p).sum()) / max(n, 1), 3),
            "kept_where_real_has_one": round(float((ra & a & v).sum()) / max(int((ra & v).sum()), 1), 3),
            "shown_where_real_has_none": round(float((~ra & a & v).sum()) / max(int((~ra & v).sum()), 1), 3),
            "strike_rate_where_shown": round(float((a & p & v).sum()) / max(int((a & v).sum()), 1), 3),
            "ci95_recall": ratio_interval((s & p).sum(1), s.sum(1), groups, seed),
            "ci95_shown": ratio_interval((s & a).sum(1), s.sum(1), groups, seed),
        }
    return out


@torch.no_grad()
def tokenizer_frames(ckpt: Checkpoint, snaps: list[Snapshot], real: np.ndarray, actions: np.ndarray,
                     batch: int = 128) -> tuple[np.ndarray, np.ndarray]:
    """The tokenizer alone on the reference futures (real (S, H, 64, 64, 3) uint8, actions (S, H)): each real
    step decoded from its true Δ-tokens and the real previous frame (one step), and from its true Δ-tokens and
    the previously decoded frame (open loop, the dream's decoder without the world model's errors); uint8."""
    tokenizer = build_components(ckpt.config).tokenizer.eval()
    ckpt.load_into("tokenizer", tokenizer)
    first = np.stack([s.frames[-1] for s in snaps])[:, None]
    frames = torch.as_tensor(rearrange(np.concatenate([first, real], 1), "s t h w c -> s t c h w")).float() / 255.0
    acts = torch.as_tensor(actions)
    one_step, open_loop = np.zeros_like(real), np.zeros_like(real)
    for lo in range(0, len(snaps), batch):
        x, a = frames[lo:lo + batch], acts[lo:lo + batch]
        decoded = x[:, 0]
        for t in range(real.shape[1]):
            q = tokenizer.encode(x[:, t], a[:, t], x[:, t + 1]).q
            step = tokenizer.decode(x[:, t], a[:, t], q, clamp=True)
            decoded = tokenizer.decode(decoded, a[:, t], q, clamp=True)
            for out, y in ((one_step, step), (open_loop, decoded)):
                out[lo:lo + batch, t] = (rearrange(y, "s c h w -> s h w c") * 255).round().byte().numpy()
    return one_step, open_loop


def save_zombie_strips(path: Path, real: np.ndarray, dream: np.ndarray, game: np.ndarray, real_adjacent: np.ndarray,
                       rows: int = 6) -> None:
    """PNG: for up to `rows` states whose real frames show a zombie next to the player at >= 3 of steps 2..H, the
    real future over the dream over the reseeded game, one column per step (real, dream, game: (R, H, 64, 64, 3))."""
    pick = np.flatnonzero(real_adjacent[:, 1:].sum(1) >= 3)[:rows]
    if len(pick) == 0:
        return
    grid = np.stack([real[pick], dream[pick], game[pick]], axis=1)  # (r, 3, H, 64, 64, 3)
    image = np.ascontiguousarray(rearrange(grid, "r k t h w c -> (r k h) (t w) c"))
    Image.fromarray(image).resize((image.shape[1] * 2, image.shape[0] * 2), Image.NEAREST).save(path)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("ckpt", type=Path)
    parser.add_argument("--envs", type=int, default=64)
    parser.add_argument("--snapshots", type=int, nargs="+", default=list(range(30, 300, 15)))
    parser.add_argument("--copies", type=int, default=2)
    parser.add_argument("--horizon", type=int, default=15)
    parser.add_argument("--seed", type=int, default=60_000, help="real world seeds: seed, seed + 1, ...")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--out", type=Path, default=RESULTS / "zombie_strikes.json")
    parser.add_argument("--extra-ckpts", type=Path, nargs="*", default=[],
                        help="other checkpoints' dreams and tokenizers from the same states (rows `dream:NAME`)")
    parser.add_argument("--png", type=Path, default=None, help="real over dream over game strips of zombie states")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    start = time.perf_counter()
    ckpt = load_checkpoint(args.ckpt)
    snaps = play_to_snapshots(ckpt, args.envs, sorted(set(args.snapshots)), ckpt.config.actor_critic.burn_in,
                              args.seed)
    n, horizon, copies = len(snaps), args.horizon, args.copies
    real_frames = np.zeros((n, horizon, 64, 64, 3), np.uint8)

    def keep_real(k, t, env, obs):
        real_frames[k, t] = obs

    ref = reference_futures(ckpt, snaps, horizon, args.seed + 1, on_step=keep_real)
    rows = [s for s in snaps for _ in range(copies)]
    actions = np.repeat(ref["actions"], copies, axis=0)
    valid = np.repeat(ref["valid"], copies, axis=0)
    real_adjacent = np.repeat(adjacent_zombies(real_frames).any(-1), copies, axis=0)  # (R, H)
    real_strike = real_adjacent & (np.repeat(ref["rewards"], copies, axis=0) < NEGATIVE) & valid
    print(f"{n} states, {int(real_strike.sum()) // copies} real strikes among "
          f"{int((np.repeat(ref['rewards'], copies, axis=0) < NEGATIVE).sum()) // copies} negative rewards", flush=True)

    ref_rows = {k: np.repeat(v, copies, axis=0) for k, v in ref.items()}
    groups = np.repeat(np.arange(n), copies)
    result = {"ckpt": str(args.ckpt), "envs": args.envs, "states": n, "copies": copies, "horizon": horizon,
              "negative_rewards": int((ref_rows["rewards"][valid] < NEGATIVE).sum()),
              "real_strikes": int(real_strike.sum()), "predictors": {}}

    def report(name: str, frames: np.ndarray, rewards: np.ndarray, ends: np.ndarray, ok: np.ndarray) -> None:
        adjacent = adjacent_zombies(frames).any(-1) & ok
        table = strike_table(real_strike, real_adjacent, adjacent, rewards, valid, groups, args.seed)
        result["predictors"][name] = {**table, "events": scores(rewards, ends, ref_rows)}
        print(name, json.dumps(result["predictors"][name]), flush=True)

    game_frames = np.zeros((len(rows), horizon, 64, 64, 3), np.uint8)
    game_ok = np.zeros((len(rows), horizon), bool)  # the copy was still running at that step

    def keep_game(k, t, env, obs):
        game_frames[k, t], game_ok[k, t] = obs, True

    game_rewards, game_ends, _ = replay_in_game(rows, actions, args.seed + 7, on_step=keep_game)
    report("game_fresh_draws", game_frames, game_rewards, game_ends, game_ok)
    first_dream = None
    for path in [args.ckpt, *args.extra_ckpts]:
        source = ckpt if path == args.ckpt else load_checkpoint(path)
        suffix = "" if path == args.ckpt else f":{path.name.removesuffix('.safetensors')}"
        dream_frames = np.zeros((len(rows), horizon, 64, 64, 3), np.uint8)

        def keep_dream(part, t, obs, frames=dream_frames):
            frames[part, t] = obs

        dream_rewards, dream_ends, _ = replay_in_dream(source, rows, actions, args.seed + 11, on_step=keep_dream)
        dream_ok = np.cumsum(dream_ends, axis=1) - dream_ends == 0  # no dreamt end before it (after it: a new start)
        report(f"dream{suffix}", dream_frames, dream_rewards, dream_ends, dream_ok)
        if first_dream is None:
            first_dream = dream_frames[::copies].copy()
        one_step, open_loop = tokenizer_frames(source, snaps, real_frames, ref["actions"])
        for name, frames in (("tokenizer_one_step", one_step), ("tokenizer_open_loop", open_loop)):
            adjacent = np.repeat(adjacent_zombies(frames).any(-1), copies, axis=0)
            table = strike_table(real_strike, real_adjacent, adjacent, np.zeros_like(dream_rewards), valid, groups,
                                 args.seed)
            result["predictors"][name + suffix] = {
                k: {f: v[f] for f in ("real_strikes", "shown_next_to_player", "ci95_shown", "kept_where_real_has_one",
                                      "shown_where_real_has_none")} for k, v in table.items()}
            print(name + suffix, json.dumps(result["predictors"][name + suffix]), flush=True)
    if args.png is not None:  # the first copy of each state, the first checkpoint's dream; the game replayed once more
        again = np.zeros_like(real_frames)

        def keep_again(k, t, env, obs):
            again[k, t] = obs

        replay_in_game(snaps, ref["actions"], args.seed + 7, on_step=keep_again)
        save_zombie_strips(args.png, real_frames, first_dream, again, real_adjacent[::copies])
    result["seconds"] = round(time.perf_counter() - start, 1)
    result["load_average"] = [round(x, 2) for x in os.getloadavg()]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
