"""Open-loop rollout fidelity of a checkpoint on an episode store's test split (worlds never trained on).

    .venv/bin/python benchmarks/rollout_fidelity.py CKPT --store STORE [--segments 512] [--horizon 15]
        [--out benchmarks/results/rollout_fidelity.json] [--png benchmarks/results/rollout_fidelity.png]

From `--segments` real contexts the dream is primed with the real burn-in and fed the real future actions;
per horizon h in {1, 2, 5, 10, 15} it reports the frame MSE of the dream, of the tokenizer alone decoding
the real Δ-tokens open loop (decoder drift without world-model error), of copying the last context frame
and of the training split's mean frame (bootstrap 95% intervals over segments; the dream samples its
Delta-tokens at temperature 1, as the env does, and a second row decodes the most likely tokens), reward-event and termination
precision/recall, the tokenizer's held-out figures (true vs shuffled tokens, copy, mean frame), and writes a
PNG of real (upper) over dream (lower) strips. See `deltasim.eval.rollout_fidelity`.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

import torch

from deltasim.checkpoint import load_checkpoint
from deltasim.data.sampler import SegmentSampler
from deltasim.data.store import EpisodeStore
from deltasim.dream.registration import load_components
from deltasim.eval.rollout_fidelity import (
    HORIZONS,
    mean_frame,
    rollout_fidelity,
    sample_segments,
    save_strips,
)
from deltasim.training.evaluation import heldout_batches, tokenizer_metrics

RESULTS = Path(__file__).parent / "results"
MEMORY_WARNING = (
    "Caveat: the world model has achievement memory but this store records no unlock steps, so every dream "
    "started with nothing unlocked: it may pay again for achievements the real episode had already unlocked "
    "(imagined unlocks and the summed reward are overstated, and every prediction is conditioned on a wrong "
    "unlocked set)."
)


def markdown(result: dict) -> str:
    """Per-horizon frame MSE of the dream and the two baselines, detection scores and tokenizer figures."""
    rollout, tok = result["rollout"], result["tokenizer"]
    horizons = list(rollout["frame_mse"]["dream"])
    lines = [
        f"`{result['ckpt']}` on {rollout['segments']} held-out segments of `{result['store']}` ({result['split']} "
        f"split, {result['test_episodes']} episodes): {result['burn_in']} real transitions of burn-in, then the real "
        "actions. Frame MSE on [0, 1] pixels, mean [95% bootstrap interval] over segments:",
        "",
        "| predictor | " + " | ".join(f"h = {h}" for h in horizons) + " |",
        "|---|" + "---|" * len(horizons),
    ]
    for name, per_h in rollout["frame_mse"].items():
        cells = [f"{m:.4f} [{lo:.4f}, {hi:.4f}]" for m, lo, hi in (per_h[h] for h in horizons)]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "`dream`: Δ-tokens sampled as the env does; `dream_greedy_tokens`: the most likely Δ-tokens; "
        "`tokenizer_open_loop`: no world model, the *real* transitions' Δ-tokens decoded by the tokenizer from its "
        "own previous decoded frame (the dream's decoder drift alone); `copy_last_frame` / `mean_frame`: the "
        "baselines (last context frame; the training split's mean frame).",
    ]
    r, e = rollout["rewards"], rollout["terminations"]
    lines += [
        "",
        "| events | real | imagined | found | recall | precision | recall at h = 1 (real context) |",
        "|---|---|---|---|---|---|---|",
    ]
    for sign in ("positive", "negative"):
        h1 = (f"{r[f'{sign}_recall_h1']:.2f} of {r[f'{sign}_real_h1']:.0f}" if f"{sign}_recall_h1" in r else "–")
        lines.append(f"| reward {sign} (\|r\| > 0.05, same sign, same step) | {r[f'{sign}_real']:.0f} | "
                     f"{r[f'{sign}_imagined']:.0f} | {r[f'{sign}_hits']:.0f} | {r[f'{sign}_recall']:.2f} | "
                     f"{r[f'{sign}_precision']:.2f} | {h1} |")
    lines.append(f"| termination (within one step) | {e['real']:.0f} | {e['imagined']:.0f} | {e['hits']:.0f} | "
                 f"{e['recall']:.2f} | {e['precision']:.2f} | – |")
    if "achievement_real" in r:
        lines.append(f"| achievement unlock (r > 0.5, same step) | {r['achievement_real']:.0f} | "
                     f"{r['achievement_imagined']:.0f} | – | {r['achievement_recall']:.2f} | – | – |")
        lines += ["", f"Summed reward per {horizons[-1]}-step segment under the real actions: real "
                  f"{r['return_real']:.3f}, imagined {r['return_imagined']:.3f}."]
    lines += [
        "",
        f"Tokenizer on held-out transitions: L2 {tok['l2']:.5f} with the true tokens, {tok['l2_shuffled_tokens']:.5f} "
        f"with shuffled tokens; copying the previous frame {tok['l2_copy_previous']:.5f}, the mean frame "
        f"{tok['l2_mean_frame']:.5f}; {100 * tok['codebook_usage']:.1f}% of codes used.",
    ]
    if result.get("memory_without_unlock_steps"):
        lines += ["", MEMORY_WARNING]
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("ckpt", type=Path)
    parser.add_argument("--store", type=Path, required=True)
    parser.add_argument("--split", default="test")
    parser.add_argument("--segments", type=int, default=512)
    parser.add_argument("--horizon", type=int, default=15)
    parser.add_argument("--tokenizer-batches", type=int, default=16, help="held-out batches of 8 x 8 frames")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--out", type=Path, default=RESULTS / "rollout_fidelity.json")
    parser.add_argument("--png", type=Path, default=RESULTS / "rollout_fidelity.png")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    start = time.perf_counter()
    ckpt = load_checkpoint(args.ckpt)
    components = load_components(ckpt, "cpu")
    store = EpisodeStore.open(args.store)
    burn_in = ckpt.config.actor_critic.burn_in
    segments = sample_segments(store, args.split, args.segments, burn_in, args.horizon, seed=args.seed)
    mean = mean_frame(store, "train", seed=args.seed)
    horizons = tuple(h for h in HORIZONS if h <= args.horizon)
    memory_without_steps = components.world_model.num_achievements > 0 and segments.unlocked is None
    if memory_without_steps:
        print(f"warning: {MEMORY_WARNING}")
    fidelity = rollout_fidelity(components.tokenizer, components.world_model, segments, mean, horizons,
                                seed=args.seed)
    greedy = rollout_fidelity(components.tokenizer, components.world_model, segments, mean, horizons,
                              seed=args.seed, temperature=0.0, tokenizer_row=False)
    fidelity.frame_mse["dream_greedy_tokens"] = greedy.frame_mse["dream"]
    batches = heldout_batches(SegmentSampler(store, args.split, alpha=0.0, seed=args.seed + 1),
                              args.tokenizer_batches, 8, 8, torch.device("cpu"))
    tokenizer = tokenizer_metrics(components.tokenizer, batches, seed=args.seed)
    args.png.parent.mkdir(parents=True, exist_ok=True)
    save_strips(segments, fidelity, args.png)
    result = {
        "ckpt": str(args.ckpt), "store": str(args.store), "split": args.split,
        "test_episodes": store.num_episodes(args.split), "burn_in": burn_in,
        "rollout": fidelity.to_json(), "tokenizer": tokenizer, "memory_without_unlock_steps": memory_without_steps,
        "seconds": round(time.perf_counter() - start, 1), "threads": args.threads,
        "load_average": os.getloadavg(), "cpu": platform.processor() or platform.machine(),
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1))
    args.out.with_suffix(".md").write_text(markdown(result))
    for name, per_h in fidelity.frame_mse.items():
        print(f"{name:16s} " + "  ".join(f"h{h}: {v[0]:.4f} [{v[1]:.4f}, {v[2]:.4f}]" for h, v in per_h.items()))
    print("rewards", json.dumps({k: round(v, 3) for k, v in fidelity.rewards.items()}))
    print("terminations", json.dumps(fidelity.terminations))
    print("tokenizer", json.dumps({k: round(v, 5) for k, v in tokenizer.items()}))
    print(f"wrote {args.out} and {args.png}")


if __name__ == "__main__":
    main()
