"""Decoder drift with true tokens, and what open-loop decoder training does to it.

    python benchmarks/open_loop_decoding.py [--ckpt checkpoints/crafter-cpu.safetensors] [--store runs/store]
        [--updates 300] [--fractions 0 1]

From a trained tokenizer, each variant fine-tunes it for `--updates` updates (lr 5e-4 after 20 warm-up
updates, batch 12 x 5, same seed and batches) with `open_loop_fraction` = f, then measures on 256 held-out
segments: the *real* transitions' Δ-tokens decoded open loop from the decoder's own previous frames (the dream's
decoder drift without any world-model error, `deltasim.eval.rollout_fidelity.true_token_rollout`) and the
one-step (teacher-forced) reconstruction, per horizon. `--updates 0` measures the tokenizer as it is.
Writes `results/open_loop_decoding.json`.
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import time
from pathlib import Path

import torch
from einops import rearrange

from deltasim.checkpoint import load_checkpoint
from deltasim.data.sampler import SegmentSampler
from deltasim.data.store import EpisodeStore
from deltasim.eval.rollout_fidelity import sample_segments, true_token_rollout
from deltasim.models.build import build_components
from deltasim.training.component_trainer import TokenizerTrainer

RESULTS = Path(__file__).parent / "results"
ROOT = Path(__file__).resolve().parent.parent
HORIZONS = (1, 2, 5, 10, 15)


@torch.no_grad()
def drift(tokenizer, segments) -> dict[str, dict[int, float]]:
    """Per-horizon MSE of the open-loop true-token decode and of the one-step reconstruction."""
    n = segments.burn_in
    real = rearrange(segments.frames, "s t h w c -> s t c h w").float() / 255.0
    rolled = rearrange(true_token_rollout(tokenizer, segments), "s t h w c -> s t c h w")
    out: dict[str, dict[int, float]] = {"open_loop": {}, "one_step": {}}
    for h in HORIZONS:
        a = segments.actions[:, n + h - 1]
        prev, nxt = real[:, n + h - 1], real[:, n + h]
        one = tokenizer.decode(prev, a, tokenizer.encode(prev, a, nxt).q, clamp=True)
        valid = segments.valid[:, n + h]
        out["open_loop"][h] = float(((rolled[:, h - 1] - nxt) ** 2).mean((1, 2, 3))[valid].mean())
        out["one_step"][h] = float(((one - nxt) ** 2).mean((1, 2, 3))[valid].mean())
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--ckpt", type=Path, default=ROOT / "checkpoints" / "crafter-cpu.safetensors")
    parser.add_argument("--store", type=Path, default=ROOT / "runs" / "store")
    parser.add_argument("--updates", type=int, default=300)
    parser.add_argument("--fractions", type=float, nargs="+", default=[0.0, 1.0])
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--out", type=Path, default=RESULTS / "open_loop_decoding.json")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    store = EpisodeStore.open(args.store)
    segments = sample_segments(store, "test", 256, 5, 15, seed=7)
    rows = []
    for fraction in args.fractions:
        ckpt = load_checkpoint(args.ckpt)
        config = copy.deepcopy(ckpt.config)
        config.tokenizer.open_loop_fraction = fraction
        torch.manual_seed(0)
        tokenizer = build_components(config).tokenizer
        ckpt.load_into("tokenizer", tokenizer)
        optim = copy.deepcopy(config.tokenizer_optim)
        optim.lr, optim.warmup_steps, optim.cooldown_fraction = 5e-4, 20, 0.0
        trainer = TokenizerTrainer(tokenizer, optim, torch.device("cpu"), False)
        sampler = SegmentSampler(store, "train", alpha=5.0, seed=0)
        start = time.perf_counter()
        for _ in range(args.updates):
            trainer.train_step(sampler.sample("tokenizer", optim.batch_size, optim.seq_len))
        rows.append({"open_loop_fraction": fraction, "updates": args.updates,
                     "train_s": round(time.perf_counter() - start, 1), **drift(tokenizer.eval(), segments)})
        print(json.dumps(rows[-1]), flush=True)
    result = {"ckpt": str(args.ckpt), "store": str(args.store), "segments": 256, "rows": rows,
              "threads": args.threads, "load_average": os.getloadavg()}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
