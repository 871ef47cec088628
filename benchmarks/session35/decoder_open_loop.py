"""Session 35: decoders side by side with the true Δ-tokens, each decoding from its own previous frames.

    .venv/bin/python benchmarks/session35/decoder_open_loop.py CKPT [CKPT ...] [--store runs/s23/agentmix]
        [--segments 384] [--out benchmarks/results/decoder_open_loop_session35.json]

The tokenizer alone, open loop (`rollout_fidelity.true_token_rollout`: each real transition's Δ-tokens decoded
from the previously decoded frame, the dream's decoder without the world model's errors) on held-out segments of
the store's test split (5 real frames, then 15 transitions): frame MSE per horizon and, where the real frame shows
a zombie next to the player (`crafter_creatures.adjacent_zombies`), how often the decoded frame still does.
Steps past an episode's end are left out. Intervals: 95% bootstrap over segments. For decoder-only fine-tunes (`--freeze-encoder`), whose tokens are the
shipped ones.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

from deltasim.checkpoint import load_checkpoint
from deltasim.data.store import EpisodeStore
from deltasim.envs.crafter_creatures import adjacent_zombies
from deltasim.eval.rollout_fidelity import sample_segments, true_token_rollout
from deltasim.models.build import build_components

RESULTS = Path(__file__).resolve().parents[1] / "results"
HORIZONS = (1, 2, 5, 10, 15)
BUCKETS = {"h1": slice(0, 1), "h2-5": slice(1, 5), "h6-15": slice(5, 15)}


def interval(num: np.ndarray, den: np.ndarray, rng: np.random.Generator, rounds: int = 2000) -> list[float]:
    """95% bootstrap interval over segments of sum(num) / sum(den) (per-segment arrays)."""
    pick = rng.integers(0, len(num), (rounds, len(num)))
    ratios = num[pick].sum(1) / np.maximum(den[pick].sum(1), 1e-12)
    return [round(float(x), 5) for x in np.percentile(ratios, [2.5, 97.5])]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("ckpts", type=Path, nargs="+")
    parser.add_argument("--store", type=Path, default=Path("runs/s23/agentmix"))
    parser.add_argument("--segments", type=int, default=384)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--out", type=Path, default=RESULTS / "decoder_open_loop_session35.json")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    segments = sample_segments(EpisodeStore.open(args.store), "test", args.segments, 5, 15, seed=args.seed)
    real = segments.frames[:, 6:]  # (S, 15, 64, 64, 3) uint8: the 15 future frames
    valid = segments.valid[:, 6:].numpy()  # (S, 15): False past the episode's last frame
    real_adjacent = adjacent_zombies(real.numpy()).any(-1) & valid  # (S, 15)
    result = {"store": str(args.store), "segments": args.segments, "real_zombie_frames": int(real_adjacent.sum()),
              "decoders": {}}
    for path in args.ckpts:
        rng = np.random.default_rng(args.seed)
        ckpt = load_checkpoint(path)
        tokenizer = build_components(ckpt.config).tokenizer
        ckpt.load_into("tokenizer", tokenizer)
        decoded = true_token_rollout(tokenizer, segments)  # (S, 15, 64, 64, 3) float in [0, 1]
        mse = ((decoded - real.float() / 255) ** 2).mean((2, 3, 4)).numpy()  # (S, 15)
        kept = adjacent_zombies((decoded * 255).round().byte().numpy()).any(-1) & real_adjacent
        mse = mse * valid
        row = {"frame_mse": {f"h{h}": round(float(mse[:, h - 1].sum() / valid[:, h - 1].sum()), 5) for h in HORIZONS},
               "frame_mse_ci95": {f"h{h}": interval(mse[:, h - 1], valid[:, h - 1].astype(float), rng)
                                  for h in HORIZONS},
               "zombie_kept": {}, "zombie_kept_ci95": {}}
        for name, cut in BUCKETS.items():
            num, den = kept[:, cut].sum(1).astype(float), real_adjacent[:, cut].sum(1).astype(float)
            row["zombie_kept"][name] = round(float(num.sum() / max(den.sum(), 1)), 3)
            row["zombie_kept_ci95"][name] = interval(num, den, rng)
        result["decoders"][str(path)] = row
        print(path, json.dumps(row), flush=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
