"""Held-out fidelity of one checkpoint on an episode store's test split: tokenizer L2 / worst-pixel error /
codebook usage and entropy, world-model next-token CE / reward CE / termination accuracy.

    .venv/bin/python benchmarks/checkpoint_fidelity.py --ckpt checkpoints/crafter-cpu.safetensors \
        --store STORE [--batches 8] [--out benchmarks/results/checkpoint_fidelity.json]

The store's test split should hold episodes the checkpoint never trained on (collect them with
`python -m deltasim collect --split test --seed <other>`).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch

from deltasim.checkpoint import load_checkpoint
from deltasim.data.sampler import SegmentSampler
from deltasim.data.store import EpisodeStore
from deltasim.dream.registration import load_components
from deltasim.training.component_trainer import WorldModelTrainer
from deltasim.training.evaluation import heldout_batches, tokenizer_metrics, world_model_metrics


def checkpoint_fidelity(ckpt_path: Path, store_path: Path, batches: int = 8, seed: int = 12345) -> dict:
    """Metrics of `ckpt_path` on `batches` fixed segments of the store's test split."""
    ckpt = load_checkpoint(ckpt_path)
    components = load_components(ckpt, "cpu")
    store = EpisodeStore.open(store_path)
    if store.num_episodes("test") == 0:
        raise ValueError(f"{store_path} has no test episodes")
    optim = ckpt.config.world_model_optim
    sampler = SegmentSampler(store, "test", alpha=0.0, seed=seed)
    data = heldout_batches(sampler, batches, optim.batch_size, optim.seq_len, torch.device("cpu"))
    trainer = WorldModelTrainer(components.world_model, components.tokenizer, optim, torch.device("cpu"), False)
    return {
        "checkpoint": str(ckpt_path),
        "store": str(store_path),
        "test_frames": store.num_frames("test"),
        "batches": [batches, optim.batch_size, optim.seq_len],
        "tokenizer": tokenizer_metrics(components.tokenizer, data),
        "world_model": world_model_metrics(trainer, data),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--ckpt", type=Path, required=True)
    parser.add_argument("--store", type=Path, required=True)
    parser.add_argument("--batches", type=int, default=8)
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "checkpoint_fidelity.json")
    args = parser.parse_args()
    torch.set_num_threads(1)
    result = checkpoint_fidelity(args.ckpt, args.store, args.batches)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1))
    print(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
