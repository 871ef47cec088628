"""Categorical sampling without host synchronisation (inverse-CDF with one uniform per row).

`torch.multinomial` validates its probabilities with scalar reads (two per call on CPU), i.e. device syncs on
a GPU, and imagination samples five times per step. Here a row's sample is the first class whose cumulative
probability exceeds u * total, u ~ U[0, 1): an exact sample of softmax(logits / T) up to float rounding, with
one random number per row (the Gumbel-max trick needs one per class: at 256 rows x 1024 Δ-token classes its
noise took 6.6 ms of CPU per call, this takes 0.4 ms) and nothing read back.
"""

from __future__ import annotations

import torch


def sample_categorical(
    logits: torch.Tensor, generator: torch.Generator | None = None, temperature: float = 1.0
) -> torch.Tensor:
    """One sample per row of Categorical(softmax(logits / temperature)): (..., C) -> (...) int64.

    Temperature 0 is greedy (argmax). The uniforms are drawn on the generator's device (so a CPU generator
    reproduces the same samples for logits on any device) and the result is on the logits' device. Classes
    with probability 0 (logit -inf) are never drawn, except that the last class stands in when rounding
    pushes u * total onto the total.
    """
    if temperature < 0:
        raise ValueError(f"sample_categorical: temperature must be >= 0, got {temperature}")
    if temperature == 0:
        return logits.argmax(-1)
    cdf = torch.softmax(logits.detach().float() / temperature, dim=-1).cumsum(-1)  # (..., C)
    device = logits.device if generator is None else generator.device
    u = torch.rand(cdf.shape[:-1] + (1,), device=device, generator=generator).to(logits.device)  # (..., 1)
    index = torch.searchsorted(cdf, u * cdf[..., -1:], right=True)  # first class with cdf > u * total
    return index.squeeze(-1).clamp_max(logits.shape[-1] - 1)
