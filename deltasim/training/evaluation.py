"""Held-out evaluation of the tokenizer and the world model, and the reconstruction grid PNG.

Tokenizer: L2 and worst-pixel squared error of clamped reconstructions of real transitions beside copying the
previous frame, the mean frame and decoding with shuffled tokens; codebook usage (share of codes used) and
code entropy in bits. World model: its loss terms and metrics in eval mode
(next-token CE, reward CE, termination accuracy, ...).
"""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import numpy as np
import torch
from einops import rearrange
from PIL import Image

from deltasim.data.sampler import Batch, SegmentSampler
from deltasim.labels import label_column
from deltasim.training.component_trainer import WorldModelTrainer


def real_transitions(batch: Batch) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """(prev (N,3,64,64), action (N,), next (N,3,64,64)) for the transitions whose two frames are real."""
    frames = batch.float_frames()
    valid = batch.mask[:, :-1] & batch.mask[:, 1:]  # (B, T-1)
    return frames[:, :-1][valid], batch.actions[:, :-1][valid], frames[:, 1:][valid]


@torch.no_grad()
def tokenizer_metrics(tokenizer, batches: list[Batch], seed: int = 0) -> dict[str, float]:
    """Held-out tokenizer figures over the real transitions of `batches`, beside the trivial baselines.

    `l2`: clamped reconstruction with the true tokens; `l2_shuffled_tokens`: the same with each transition's
    tokens taken from another transition of its batch ("token information": equal to `l2` when the
    tokens carry nothing); `l2_copy_previous`: predicting the previous frame; `l2_mean_frame`: predicting the
    mean of these targets (the best constant image, so a strong form of the mean-frame baseline). Plus
    worst-pixel error, codebook usage (share of codes used) and code entropy in bits.
    """
    tokenizer.eval()
    gen = torch.Generator().manual_seed(seed)
    sums: dict[str, float] = defaultdict(float)
    n_elems, worst, ids_all, targets = 0, [], [], []
    for batch in batches:
        prev, action, nxt = real_transitions(batch)
        if len(prev) < 2:
            continue
        encoding = tokenizer.encode(prev, action, nxt)
        recon = tokenizer.decode(prev, action, encoding.q, clamp=True)
        perm = torch.randperm(len(prev), generator=gen).to(prev.device)
        shuffled = tokenizer.decode(prev, action, encoding.q[perm], clamp=True)
        err = (recon - nxt) ** 2  # (N, 3, 64, 64)
        sums["l2"] += float(err.sum())
        sums["l2_shuffled_tokens"] += float(((shuffled - nxt) ** 2).sum())
        sums["l2_copy_previous"] += float(((prev - nxt) ** 2).sum())
        n_elems += err.numel()
        worst.append(err.flatten(1).max(dim=1).values)
        ids_all.append(encoding.ids.flatten())
        targets.append(nxt)
    if not ids_all:
        return {}
    target = torch.cat(targets)
    sums["l2_mean_frame"] = float(((target - target.mean(dim=0, keepdim=True)) ** 2).sum())
    ids = torch.cat(ids_all)
    counts = torch.bincount(ids, minlength=tokenizer.vocab_size).double()
    probs = counts / counts.sum()
    nonzero = probs[probs > 0]
    out = {key: value / n_elems for key, value in sums.items()}
    out.update({
        "max_pixel_error": float(torch.cat(worst).mean()),
        "codebook_usage": float((counts > 0).double().mean()),
        "codebook_entropy_bits": float(-(nonzero * nonzero.log2()).sum()),
    })
    return out


@torch.no_grad()
def world_model_metrics(trainer: WorldModelTrainer, batches: list[Batch]) -> dict[str, float]:
    """The world model's eval-mode loss terms and metrics, averaged over `batches`."""
    sums: dict[str, float] = defaultdict(float)
    for batch in batches:
        for key, value in trainer.eval_losses(batch).items():
            sums[key] += value
    return {key: value / len(batches) for key, value in sums.items()}


def heldout_batches(
    sampler: SegmentSampler, n_batches: int, batch_size: int, seq_len: int, device: torch.device
) -> list[Batch]:
    """A fixed set of evaluation batches (no visit counts updated)."""
    return [
        sampler.sample("world_model", batch_size, seq_len, update_counts=False).to(device)
        for _ in range(n_batches)
    ]


@torch.no_grad()
def save_reconstruction_grid(tokenizer, batch: Batch, path: str | Path, max_columns: int = 8) -> Path:
    """PNG with labelled rows real next frame / reconstruction / error (255 - |diff|) for up to `max_columns`
    held-out transitions, 2x upscaled."""
    tokenizer.eval()
    prev, action, nxt = real_transitions(batch)
    prev, action, nxt = prev[:max_columns], action[:max_columns], nxt[:max_columns]
    recon = tokenizer.decode(prev, action, tokenizer.encode(prev, action, nxt).q, clamp=True)
    original = (nxt * 255).round().to(torch.uint8)
    rebuilt = (recon * 255).round().to(torch.uint8)
    error = 255 - (original.int() - rebuilt.int()).abs().to(torch.uint8)
    grid = torch.stack([original, rebuilt, error])  # (3 rows, N, 3, 64, 64)
    image = rearrange(grid, "r n c h w -> (r h) (n w) c").cpu().numpy()
    image = image.repeat(2, axis=0).repeat(2, axis=1)
    image = np.concatenate([label_column(image.shape[0], ["real", "recon", "error"]), image], axis=1)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(np.ascontiguousarray(image)).save(path)
    return path
