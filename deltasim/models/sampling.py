"""Categorical sampling without host synchronisation (the Gumbel-max trick).

`torch.multinomial` validates its probabilities with scalar reads (two per call on CPU), i.e. device syncs on
a GPU, and imagination samples five times per step. argmax(logits / T - log E) with E ~ Exp(1) i.i.d. per
entry is an exact sample of softmax(logits / T) (-log E is standard Gumbel noise) and reads nothing back.
"""

from __future__ import annotations

import torch


def sample_categorical(
    logits: torch.Tensor, generator: torch.Generator | None = None, temperature: float = 1.0
) -> torch.Tensor:
    """One sample per row of Categorical(softmax(logits / temperature)): (..., C) -> (...) int64.

    Temperature 0 is greedy (argmax). The noise is drawn on the generator's device (so a CPU generator
    reproduces the same samples for logits on any device) and the result is on the logits' device.
    """
    if temperature < 0:
        raise ValueError(f"sample_categorical: temperature must be >= 0, got {temperature}")
    if temperature == 0:
        return logits.argmax(-1)
    device = logits.device if generator is None else generator.device
    noise = torch.empty(logits.shape, device=device).exponential_(generator=generator).log_()  # log E
    return (logits.detach().float() / temperature - noise.to(logits.device)).argmax(-1)
