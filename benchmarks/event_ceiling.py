"""How many reward and death events could any simulator find at the right step? The game against itself, and the dream.

    .venv/bin/python benchmarks/event_ceiling.py CKPT [--envs 64] [--snapshots 30 45 ... 285] [--copies 4] [--context 5]
        [--horizon 15] [--dream-temperatures 0.5 0] [--extra-ckpts CKPT2 ...] [--arrays DIR] [--out benchmarks/results/event_ceiling.json]

`rollout_fidelity.py` counts an imagined reward event as found only at the real step with the real sign, and an
imagined end only within one step of the real death (issue 12's target: recall >= 50%). Crafter is stochastic:
zombies and skeletons move and strike at random, creatures spawn and vanish at random; so even a perfect
simulator, the game itself from the very same state under the very same actions, would not repeat every event
at the same step. This measures that ceiling on live states.

`--envs` real test worlds (seeds never trained on) are played by the checkpoint's actor-critic and copied
(`copy.deepcopy`: the same world, creatures and hidden counters) at each step of `--snapshots` with their real
5-transition context (`--context N` for more; `live_states.play_to_snapshots`). From each copy the agent plays `--horizon` steps once:
the *reference* future (its actions, rewards and deaths). Then, under exactly those actions (noop after the
reference's end), scored against the reference with `rollout_fidelity`'s own `reward_detection` and
`termination_detection`:

- `game_same_draws`: one more copy of the state, its random generator as copied: a check of the replay (only
  Crafter's object order by memory address can make it diverge, `crafter_reproducibility.py`);
- `game_fresh_draws`: `--copies` copies of the state whose world generator is reseeded (`RandomState.seed`,
  shared by every creature): what a perfect simulator that knows every hidden counter would sample; its recall
  is the ceiling of any world model's recall on this measure;
- `dream`: the checkpoint's dream started from the state's real context, `--copies` samples per state
  (`--dream-temperatures`: the same dream with colder Δ-token sampling, rows `dream@T`, 0 = the most likely
  tokens; `--extra-ckpts`: other checkpoints' dreams, rows `dream:NAME`; all from the same states and actions).

Intervals: 95% bootstrap over states (a state's copies stay together). `by_step`: real events and hits per future
step h = 1..H (at h = 1 the dream's context is all real: the heads' own quality, without drift);
`unlocks_by_achievement`: per achievement, the same-step recall of its unlocks (all steps and h = 1) and how
often the predictor unlocks it at all.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np
import torch

from deltasim.checkpoint import load_checkpoint
from deltasim.envs.crafter import ACHIEVEMENTS
from deltasim.eval.event_recall import event_hits, recall_by_step, recall_intervals
from deltasim.eval.live_states import play_to_snapshots, reference_futures, replay_in_dream, replay_in_game
from deltasim.eval.rollout_fidelity import reward_detection, termination_detection

RESULTS = Path(__file__).parent / "results"


def scores(imagined_r: np.ndarray, imagined_end: np.ndarray, ref: dict[str, np.ndarray]) -> dict[str, float]:
    """rollout_fidelity's reward and termination figures of one predictor against the reference rows."""
    r = reward_detection(imagined_r, ref["rewards"], ref["valid"])
    e = termination_detection(imagined_end, ref["terminated"], ref["valid"])
    keep = ("positive_real", "positive_hits", "positive_recall", "positive_precision", "negative_real",
            "negative_hits", "negative_recall", "negative_precision", "achievement_real", "achievement_recall")
    return {**{k: r[k] for k in keep}, **{f"termination_{k}": v for k, v in e.items()}}


def unlock_recall(imagined: np.ndarray, ref: dict[str, np.ndarray]) -> dict[str, dict[str, float]]:
    """Per achievement with real unlocks: real unlocks (all steps, and at h = 1), the share unlocked at the same
    step by the predictor (all steps; h = 1, whose dream context is all real), and the predictor's own unlocks
    of it over all steps (calibration: are they as frequent as the real ones?)."""
    real, valid = ref["unlocks"] & ref["valid"][..., None], ref["valid"][..., None]
    hits, mine = real & imagined, imagined & valid
    out = {}
    for i, name in enumerate(ACHIEVEMENTS):
        n = int(real[..., i].sum())
        if n == 0:
            continue
        n1 = int(real[:, 0, i].sum())
        out[name] = {"real": n, "recall": round(float(hits[..., i].sum()) / n, 3), "real_h1": n1,
                     "recall_h1": round(float(hits[:, 0, i].sum()) / n1, 3) if n1 else None,
                     "predicted": int(mine[..., i].sum())}
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("ckpt", type=Path)
    parser.add_argument("--envs", type=int, default=64)
    parser.add_argument("--snapshots", type=int, nargs="+", default=list(range(30, 300, 15)))
    parser.add_argument("--copies", type=int, default=4)
    parser.add_argument("--horizon", type=int, default=15)
    parser.add_argument("--seed", type=int, default=60_000, help="real world seeds: seed, seed + 1, ...")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--out", type=Path, default=RESULTS / "event_ceiling.json")
    parser.add_argument("--dream-temperatures", type=float, nargs="*", default=[],
                        help="also score the dream at these Δ-token temperatures (rows `dream@T`; 0: greedy)")
    parser.add_argument("--extra-ckpts", type=Path, nargs="*", default=[],
                        help="also score these checkpoints' dreams (rows `dream:NAME`) from the same states")
    parser.add_argument("--arrays", type=Path, default=None, help="also write each predictor's arrays here (.npz)")
    parser.add_argument("--context", type=int, default=None,
                        help="real transitions before each state, the dreams' context (default: the checkpoint's "
                             "burn-in, 5); the agent's LSTM is burned in on the same frames")
    parser.add_argument("--short-contexts", type=int, nargs="*", default=[],
                        help="also score every dream from only the last K of those transitions (rows `...@ctxK`)")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    start = time.perf_counter()
    ckpt = load_checkpoint(args.ckpt)
    context = args.context or ckpt.config.actor_critic.burn_in
    snaps = play_to_snapshots(ckpt, args.envs, sorted(set(args.snapshots)), context, args.seed)
    ref = reference_futures(ckpt, snaps, args.horizon, args.seed + 1)
    print(f"{len(snaps)} states, {int(ref['terminated'].any(axis=1).sum())} reference deaths", flush=True)
    copies = args.copies
    rows = [s for s in snaps for _ in range(copies)]
    groups = np.repeat(np.arange(len(snaps)), copies)
    ref_rows = {k: np.repeat(v, copies, axis=0) for k, v in ref.items()}
    predictors = {
        "game_same_draws": (replay_in_game(snaps, ref["actions"], None), ref, np.arange(len(snaps))),
        "game_fresh_draws": (replay_in_game(rows, ref_rows["actions"], args.seed + 7), ref_rows, groups),
        "dream": (replay_in_dream(ckpt, rows, ref_rows["actions"], args.seed + 11), ref_rows, groups),
    }
    for temperature in args.dream_temperatures:  # the same dream with colder Δ-token sampling
        predictors[f"dream@{temperature:g}"] = (replay_in_dream(ckpt, rows, ref_rows["actions"], args.seed + 11,
                                                                temperature=temperature), ref_rows, groups)
    dreams = {"dream": ckpt, **{f"dream:{extra.stem}": load_checkpoint(extra) for extra in args.extra_ckpts}}
    for name, source in list(dreams.items())[1:]:  # other world models' dreams from the same states and actions
        predictors[name] = (replay_in_dream(source, rows, ref_rows["actions"], args.seed + 11), ref_rows, groups)
    for k in args.short_contexts:  # every dream again from a shorter real context of the same states
        for name, source in dreams.items():
            predictors[f"{name}@ctx{k}"] = (replay_in_dream(source, rows, ref_rows["actions"], args.seed + 11,
                                                            context=k), ref_rows, groups)
    result = {"ckpt": str(args.ckpt), "envs": args.envs, "context": context, "snapshots": args.snapshots, "copies": copies,
              "horizon": args.horizon, "states": len(snaps), "predictors": {}}
    for name, ((rewards, ends, unlocks), reference, g) in predictors.items():
        events = event_hits(rewards, ends, reference)
        result["predictors"][name] = {**scores(rewards, ends, reference),
                                      "unlocks_by_achievement": unlock_recall(unlocks, reference),
                                      "intervals": recall_intervals(events, g, args.seed),
                                      "by_step": recall_by_step(events)}
        if args.arrays is not None:  # the raw (rows, H) arrays, for analyses beyond these figures
            args.arrays.mkdir(parents=True, exist_ok=True)
            np.savez_compressed(args.arrays / f"{name}.npz", rewards=rewards, ends=ends, unlocks=unlocks, groups=g,
                                **{f"ref_{k}": v for k, v in reference.items()})
        print(name, json.dumps(result["predictors"][name]), flush=True)
    result["seconds"] = round(time.perf_counter() - start, 1)
    result["load_average"] = [round(x, 2) for x in os.getloadavg()]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
