"""The tokenizer recipe at equal CPU time: which change makes a Delta-tokenizer learn on a CPU budget.

    .venv/bin/python benchmarks/tokenizer_recipe.py --store runs/store [--seconds 300] [--variants ...]
        [--out benchmarks/results/tokenizer_recipe.json]

Every variant trains a fresh `cpu`-size tokenizer for the same wall time on one torch thread (one variant at a
time, so each gets the same CPU), from the same seed, on batches of 8 x 4 frames from the store's train split,
and is then scored on fixed held-out batches of the test split (worlds never trained on) by
`training.evaluation.tokenizer_metrics`: L2 with the true tokens, with tokens shuffled across the batch (token
information: equal when the tokens carry nothing), copying the previous frame and the mean frame. The variants:

- `paper`: the paper's tokenizer at `cpu` sizes, as the `cpu` preset was before session 4 (8x8-only decoder,
  minGPT init of the token and action inputs, random codebook, one channel per GroupNorm group, lr 1e-4);
- `recipe`: the `cpu` preset now (U-Net decoder, frame difference, unit-scale inputs, batch-standardised codes,
  data-initialised codebook, four channels per group, lr 1e-3 after 100 warm-up updates);
- `recipe_paper_decoder`: the recipe with the paper's decoder;
- `recipe_no_standardize`: the recipe without batch-standardised codes.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

import torch

from deltasim.config import make_config
from deltasim.config.presets import set_field
from deltasim.data.sampler import SegmentSampler
from deltasim.data.store import EpisodeStore
from deltasim.models.build import build_components
from deltasim.training.component_trainer import TokenizerTrainer
from deltasim.training.evaluation import heldout_batches, save_reconstruction_grid, tokenizer_metrics

RESULTS = Path(__file__).parent / "results"
PAPER_AT_CPU_SIZES = {
    "tokenizer.decoder": "paper",
    "tokenizer.encoder_sees_difference": False,
    "tokenizer.unit_scale_inputs": False,
    "tokenizer.standardize_codes": False,
    "tokenizer.codebook_data_init": False,
    "tokenizer.encoder.norm_groups": 16,
    "tokenizer.frame_cnn.norm_groups": 16,
    "tokenizer_optim.lr": 1e-4,
    "tokenizer_optim.warmup_steps": 0,
}
VARIANTS = {
    "paper": PAPER_AT_CPU_SIZES,
    "recipe": {},
    "recipe_paper_decoder": {"tokenizer.decoder": "paper"},
    "recipe_no_standardize": {"tokenizer.standardize_codes": False},
}
BATCH = (8, 4)


def train_variant(name: str, store: EpisodeStore, seconds: float, seed: int, eval_every: float) -> dict:
    """Train one variant for `seconds`; returns its held-out history (a row every `eval_every` seconds)."""
    torch.manual_seed(seed)
    config = make_config("cpu")
    for key, value in VARIANTS[name].items():
        set_field(config, key, value)
    tokenizer = build_components(config).tokenizer
    trainer = TokenizerTrainer(tokenizer, config.tokenizer_optim, torch.device("cpu"), False)
    sampler = SegmentSampler(store, "train", alpha=config.sampler.alpha, seed=seed)
    heldout = heldout_batches(SegmentSampler(store, "test", alpha=0.0, seed=12345), 6, 8, 8, torch.device("cpu"))
    history, train_s, next_eval = [], 0.0, eval_every
    while train_s < seconds:
        batch = sampler.sample("tokenizer", *BATCH)
        start = time.perf_counter()
        trainer.train_step(batch)
        train_s += time.perf_counter() - start
        if train_s >= next_eval or train_s >= seconds:
            history.append({"updates": trainer.steps, "train_s": round(train_s, 1),
                            **tokenizer_metrics(tokenizer, heldout)})
            next_eval += eval_every
            print(name, json.dumps({k: round(v, 5) for k, v in history[-1].items()}), flush=True)
    save_reconstruction_grid(tokenizer, heldout[0], RESULTS / f"tokenizer_recipe_{name}.png")
    return {"overrides": VARIANTS[name], "history": history, "final": history[-1]}


def markdown(results: dict) -> str:
    """The final figures of every variant, beside the two trivial predictors."""
    lines = [
        f"Each variant: {results['seconds']:.0f} s of training on 1 thread, batches of {BATCH[0]} x {BATCH[1]} frames, "
        f"held-out test split ({results['store']}); load average {results['load_average']}.",
        "",
        "| variant | updates | L2, true tokens | L2, shuffled tokens | token information | copy previous | mean frame "
        "| codes used |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, run in results["variants"].items():
        f = run["final"]
        info = f["l2_shuffled_tokens"] / f["l2"] - 1.0
        lines.append(
            f"| {name} | {f['updates']} | {f['l2']:.5f} | {f['l2_shuffled_tokens']:.5f} | +{100 * info:.1f}% | "
            f"{f['l2_copy_previous']:.5f} | {f['l2_mean_frame']:.5f} | {100 * f['codebook_usage']:.1f}% |"
        )
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--store", type=Path, required=True)
    parser.add_argument("--seconds", type=float, default=300.0)
    parser.add_argument("--eval-every", type=float, default=60.0)
    parser.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=list(VARIANTS))
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=RESULTS / "tokenizer_recipe.json")
    args = parser.parse_args()
    torch.set_num_threads(1)
    store = EpisodeStore.open(args.store)
    RESULTS.mkdir(parents=True, exist_ok=True)
    variants = {name: train_variant(name, store, args.seconds, args.seed, args.eval_every) for name in args.variants}
    results = {
        "store": str(args.store), "seconds": args.seconds, "batch": BATCH, "threads": 1, "variants": variants,
        "load_average": [round(x, 2) for x in os.getloadavg()], "cpu": platform.processor() or platform.machine(),
    }
    args.out.write_text(json.dumps(results, indent=1))
    args.out.with_suffix(".md").write_text(markdown(results))
    print(markdown(results))


if __name__ == "__main__":
    main()
