"""Vector quantisation with factorised, l2-normalised codes and an EMA codebook (facts sheet 2.3).

Each token vector is projected to a small code space and l2-normalised; its token is the code of
highest cosine similarity. The codebook is a buffer, learnt by an exponential moving average of the
vectors assigned to each code, with dead-code revival when the usage entropy collapses. The only loss
is a commitment term; gradients reach the encoder through the straight-through estimator.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from deltasim.config import TokenizerConfig


@dataclass
class QuantizerOutput:
    """What one quantisation pass returns; `...` are the caller's leading dimensions."""

    q: Tensor
    """(..., token_dim) straight-through quantised tokens, projected back to the token width."""
    ids: Tensor
    """(...,) int64 code indices."""
    z: Tensor
    """(..., code_dim) fp32 l2-normalised vectors before quantisation (they carry the encoder's gradient)."""
    commitment_loss: Tensor
    """Scalar, already multiplied by the commitment weight."""
    metrics: dict[str, float] = field(default_factory=dict)
    """`codebook_entropy` (bits, of the usage EMA) and `codewords_revived` (this pass)."""


class Quantizer(nn.Module):
    """Factorised cosine-similarity VQ with EMA codebook updates, usage tracking and dead-code revival.

    The EMA, usage and revival updates (and, with `standardize`, batch statistics and their running means)
    run once per forward pass, only in train mode with gradients enabled (so `torch.no_grad()` look-ups,
    e.g. burn-in, never move the codebook and do not depend on the rest of their batch), and always in fp32.
    """

    def __init__(
        self,
        token_dim: int,
        code_dim: int,
        vocab_size: int,
        *,
        ema_decay: float = 0.99,
        usage_decay: float = 0.98,
        revival_window: int | None = None,
        commitment_weight: float = 0.02,
        data_init: bool = False,
        standardize: bool = False,
    ) -> None:
        super().__init__()
        for name, value in (("token_dim", token_dim), ("code_dim", code_dim), ("vocab_size", vocab_size)):
            if value < 1:
                raise ValueError(f"Quantizer: {name} must be >= 1, got {value}")
        for name, value in (("ema_decay", ema_decay), ("usage_decay", usage_decay)):
            if not 0.0 <= value < 1.0:
                raise ValueError(f"Quantizer: {name} must lie in [0, 1), got {value}")
        self.token_dim, self.code_dim, self.vocab_size = token_dim, code_dim, vocab_size
        self.ema_decay, self.usage_decay = ema_decay, usage_decay
        self.revival_window = revival_window
        self.commitment_weight = commitment_weight
        self.data_init = data_init
        self.pre_quant_proj = nn.Linear(token_dim, code_dim)
        # Batch standardisation before the l2 norm: the codes' spread across a batch cannot collapse.
        self.standardize = nn.BatchNorm1d(code_dim, affine=False) if standardize else None
        self.post_quant_proj = nn.Linear(code_dim, token_dim)
        bound = 1.0 / vocab_size
        codebook = torch.empty(vocab_size, code_dim).uniform_(-bound, bound)
        self.register_buffer("codebook", F.normalize(codebook, dim=1))  # (V, D)
        self.register_buffer("usage", torch.full((vocab_size,), 1.0 / vocab_size))  # (V,)
        self.register_buffer("num_updates", torch.zeros((), dtype=torch.long))
        self.codebook: Tensor
        self.usage: Tensor
        self.num_updates: Tensor

    @classmethod
    def from_config(cls, config: TokenizerConfig, token_dim: int) -> Quantizer:
        """Build from a tokenizer config (a revival window of 0 allows revival only below 1 bit)."""
        return cls(
            token_dim,
            config.code_dim,
            config.vocab_size,
            ema_decay=config.ema_decay,
            usage_decay=config.usage_decay,
            revival_window=config.revival_window,
            commitment_weight=config.commitment_weight,
            data_init=config.codebook_data_init,
            standardize=config.standardize_codes,
        )

    @property
    def entropy_threshold(self) -> float:
        """Revival is considered only when the usage entropy falls below log2(V) - 2 bits."""
        return math.log2(self.vocab_size) - 2.0

    @property
    def dead_threshold(self) -> float:
        """A code whose usage frequency is below 1/(10 V) is dead."""
        return 1.0 / (10.0 * self.vocab_size)

    def usage_entropy(self) -> float:
        """Entropy in bits of the normalised usage-frequency EMA."""
        p = self.usage / self.usage.sum()
        return float(-(p * torch.log2(p.clamp_min(1e-30))).sum())

    def embed_tokens(self, ids: Tensor) -> Tensor:
        """(...,) code indices -> (..., token_dim): post_quant_proj(codebook[ids])."""
        return self.post_quant_proj(self.codebook[ids])

    def forward(self, x: Tensor) -> QuantizerOutput:
        """Quantise (..., token_dim) token vectors."""
        if x.shape[-1] != self.token_dim:
            raise ValueError(
                f"Quantizer: expected last dimension {self.token_dim}, got shape {tuple(x.shape)}"
            )
        lead = x.shape[:-1]
        h = self.pre_quant_proj(x).float()  # (..., D)
        if self.standardize is not None:  # batch statistics only where the codebook learns too
            bn, learn = self.standardize, self.training and torch.is_grad_enabled()
            with torch.autocast(device_type=x.device.type, enabled=False):
                flat = F.batch_norm(h.reshape(-1, self.code_dim), bn.running_mean, bn.running_var,
                                    training=learn, momentum=bn.momentum, eps=bn.eps)
            h = flat.reshape(h.shape)
        z = F.normalize(h, dim=-1)  # (..., D) fp32
        with torch.autocast(device_type=x.device.type, enabled=False):
            ids = torch.argmax(z.detach() @ self.codebook.t(), dim=-1)  # (...,)
            code = self.codebook[ids]  # (..., D), a buffer: no gradient
            commitment = self.commitment_weight * (z - code).pow(2).mean()
            z_q = z + (code - z).detach()  # straight-through
            revived = 0
            if self.training and torch.is_grad_enabled():
                revived = self._update(z.detach().reshape(-1, self.code_dim), ids.reshape(-1))
        q = self.post_quant_proj(z_q)  # (..., token_dim)
        metrics = {"codebook_entropy": self.usage_entropy(), "codewords_revived": float(revived)}
        return QuantizerOutput(q=q, ids=ids.reshape(lead), z=z, commitment_loss=commitment, metrics=metrics)

    @torch.no_grad()
    def _update(self, z: Tensor, ids: Tensor) -> int:
        """EMA codebook and usage update from (M, D) normalised z and their (M,) ids; returns revivals."""
        num = z.shape[0]
        if self.data_init and int(self.num_updates) == 0:
            ids = self._init_from_data(z)
        counts = torch.bincount(ids, minlength=self.vocab_size).float()  # (V,)
        sums = torch.zeros_like(self.codebook).index_add_(0, ids, z)  # (V, D)
        means = F.normalize(sums / counts.clamp_min(1.0).unsqueeze(1), dim=1)  # unused codes: zero rows
        self.codebook.lerp_(means, 1.0 - self.ema_decay)
        self.codebook.copy_(F.normalize(self.codebook, dim=1))
        self.usage.mul_(self.usage_decay).add_(counts / num, alpha=1.0 - self.usage_decay)
        revived = 0
        entropy = self.usage_entropy()
        if entropy < self.entropy_threshold and self._revival_allowed(entropy):
            revived = self._revive(z)
        self.num_updates += 1
        return revived

    def _init_from_data(self, z: Tensor) -> Tensor:
        """Replace every code by a batch vector (with replacement, jittered) and reassign `z`: a random codebook
        is far from the encoder's first outputs, which then all pick one code and the tokens start constant."""
        picks = torch.randint(0, z.shape[0], (self.vocab_size,), device=z.device)
        jitter = 0.01 * torch.randn(self.vocab_size, self.code_dim, device=z.device)
        self.codebook.copy_(F.normalize(z[picks] + jitter, dim=1))
        return torch.argmax(z @ self.codebook.t(), dim=-1)

    def _revival_allowed(self, entropy: float) -> bool:
        if entropy < 1.0 or self.revival_window is None:
            return True
        return int(self.num_updates) < self.revival_window

    def _revive(self, z: Tensor) -> int:
        """Replace a random subset of dead codes by batch vectors drawn without replacement."""
        dead = torch.nonzero(self.usage < self.dead_threshold).squeeze(1)  # (n_dead,)
        count = min(dead.numel(), z.shape[0])
        if count == 0:
            return 0
        dead = dead[torch.randperm(dead.numel(), device=dead.device)[:count]]
        sources = torch.randperm(z.shape[0], device=z.device)[:count]
        self.codebook[dead] = F.normalize(z[sources], dim=1)
        self.usage[dead] = 1.0 / self.vocab_size
        return count
