"""Symlog squashing and two-hot discretisation of scalars (facts sheet 3.4).

Rewards (and the actor-critic's values) are predicted as a categorical distribution over `num_bins`
buckets spaced evenly in symlog space. A scalar x is encoded as "two-hot" soft targets: its symlog
value is split between the two neighbouring buckets by linear interpolation, so that the expectation
of the target distribution over the bucket centres is exactly symlog(x). Values outside the range are
clamped to the end buckets. Decoding takes the expectation under softmax(logits) and applies symexp.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn


def symlog(x: torch.Tensor) -> torch.Tensor:
    """sign(x) * log(1 + |x|): compresses large magnitudes, identity-like near 0."""
    return torch.sign(x) * torch.log1p(x.abs())


def symexp(x: torch.Tensor) -> torch.Tensor:
    """Inverse of `symlog`: sign(x) * (exp(|x|) - 1)."""
    return torch.sign(x) * torch.expm1(x.abs())


def soft_cross_entropy(logits: torch.Tensor, targets: torch.Tensor) -> torch.Tensor:
    """Cross-entropy with a soft target distribution over the last dim, no reduction: (..., n) -> (...)."""
    if logits.shape != targets.shape:
        raise ValueError(
            f"soft_cross_entropy: logits {tuple(logits.shape)} != targets {tuple(targets.shape)}"
        )
    return -(targets * F.log_softmax(logits, dim=-1)).sum(dim=-1)


class TwoHot(nn.Module):
    """Two-hot codec over `num_bins` buckets evenly spaced in symlog space on [low, high].

    The bucket centres are a non-persistent buffer (`bins`), so they follow `.to(device)` but do not
    appear in state dicts.
    """

    def __init__(self, num_bins: int = 255, low: float = -20.0, high: float = 20.0) -> None:
        super().__init__()
        if num_bins < 2:
            raise ValueError(f"TwoHot: num_bins must be >= 2, got {num_bins}")
        if not low < high:
            raise ValueError(f"TwoHot: need low < high, got low={low}, high={high}")
        self.num_bins = num_bins
        self.low = float(low)
        self.high = float(high)
        self.register_buffer("bins", torch.linspace(low, high, num_bins), persistent=False)  # (n,)

    def encode(self, x: torch.Tensor) -> torch.Tensor:
        """Soft targets of symlog(x): (...) -> (..., num_bins), two non-zero weights summing to 1."""
        bins = self.bins.to(dtype=x.dtype if x.is_floating_point() else torch.float32)
        y = symlog(x.to(bins.dtype)).clamp(self.low, self.high)  # (...)
        # Index of the bucket at or below y, kept so that lower + 1 is a valid bucket.
        lower = (torch.bucketize(y, bins, right=True) - 1).clamp(0, self.num_bins - 2)  # (...)
        left, right = bins[lower], bins[lower + 1]
        upper_weight = ((y - left) / (right - left)).clamp(0.0, 1.0)  # (...)
        targets = torch.zeros(*y.shape, self.num_bins, dtype=bins.dtype, device=y.device)
        targets.scatter_(-1, lower.unsqueeze(-1), (1.0 - upper_weight).unsqueeze(-1))
        targets.scatter_add_(-1, (lower + 1).unsqueeze(-1), upper_weight.unsqueeze(-1))
        return targets

    def decode(self, logits: torch.Tensor) -> torch.Tensor:
        """symexp of the expected bucket centre under softmax(logits): (..., num_bins) -> (...)."""
        self._check(logits)
        probs = F.softmax(logits, dim=-1)
        return symexp((probs * self.bins.to(probs.dtype)).sum(dim=-1))

    def cross_entropy(self, logits: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
        """Cross-entropy of `logits` (..., num_bins) against the two-hot targets of x (...); no reduction."""
        self._check(logits)
        if logits.shape[:-1] != x.shape:
            raise ValueError(
                f"TwoHot.cross_entropy: logits {tuple(logits.shape)} do not match values {tuple(x.shape)}"
            )
        # Computed in fp32 even under bf16 autocast: the soft targets need the precision.
        return soft_cross_entropy(logits.float(), self.encode(x.float()))

    def _check(self, logits: torch.Tensor) -> None:
        if logits.shape[-1] != self.num_bins:
            raise ValueError(
                f"TwoHot: expected {self.num_bins} logits in the last dim, got {logits.shape[-1]}"
            )
