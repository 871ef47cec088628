"""A minGPT-style pre-LayerNorm causal transformer with KV-cache decoding (facts sheet 3.2).

Each block computes x + Proj(SDPA(Q(LN x), K(LN x), V(LN x))) then x + MLP(LN x) with a GELU MLP of
width 4E; a final LayerNorm follows the stack. Q, K and V are separate biased linears. Attention is
plain token-level causal. The transformer takes embeddings and knows nothing about positions:
the world model adds its learned absolute position embeddings (indexed by the cache length) before
calling it, so this module stays a pure sequence model.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from einops import rearrange
from torch import nn

from deltasim.config import TransformerConfig
from deltasim.models.init import init_weights
from deltasim.models.kv_cache import KVCache, LayerKVCache, RowKVCache


def causal_mask(num_cached: int, num_new: int, device: torch.device) -> torch.Tensor:
    """Boolean attention mask (True = attend) of new tokens [L, L+T) over keys [0, L+T): (T, L+T)."""
    return torch.ones(num_new, num_cached + num_new, dtype=torch.bool, device=device).tril(
        diagonal=num_cached
    )


class SelfAttention(nn.Module):
    """Multi-head causal self-attention through `scaled_dot_product_attention`."""

    def __init__(self, embed_dim: int, num_heads: int, dropout: float) -> None:
        super().__init__()
        if embed_dim % num_heads != 0:
            raise ValueError(
                f"SelfAttention: embed_dim {embed_dim} is not divisible by num_heads {num_heads}"
            )
        self.num_heads = num_heads
        self.dropout = dropout
        self.query = nn.Linear(embed_dim, embed_dim)
        self.key = nn.Linear(embed_dim, embed_dim)
        self.value = nn.Linear(embed_dim, embed_dim)
        self.proj = nn.Linear(embed_dim, embed_dim)
        self.resid_dropout = nn.Dropout(dropout)

    def forward(self, x: torch.Tensor, cache: LayerKVCache | None = None, start: int = 0) -> torch.Tensor:
        """x (B, T, E) -> (B, T, E); with a cache, attend to its first `start` tokens too and store K/V."""
        num_new = x.shape[1]
        q, k, v = (
            rearrange(f(x), "b t (h d) -> b h t d", h=self.num_heads)
            for f in (self.query, self.key, self.value)
        )
        row_mask = None
        if cache is not None:
            row_mask = cache.attention_mask(start, num_new)  # per-row lengths (RowKVCache) or None
            k, v = cache.write(start, k, v)  # (B, H, start + T, D)
            k, v = k.to(q.dtype), v.to(q.dtype)
        dropout_p = self.dropout if self.training else 0.0
        if row_mask is not None:
            y = F.scaled_dot_product_attention(q, k, v, attn_mask=row_mask, dropout_p=dropout_p)
        elif num_new == 1:  # a single new token sees everything before it
            y = F.scaled_dot_product_attention(q, k, v, dropout_p=dropout_p)
        elif start == 0:
            y = F.scaled_dot_product_attention(q, k, v, dropout_p=dropout_p, is_causal=True)
        else:
            mask = causal_mask(start, num_new, x.device)
            y = F.scaled_dot_product_attention(q, k, v, attn_mask=mask, dropout_p=dropout_p)
        return self.resid_dropout(self.proj(rearrange(y, "b h t d -> b t (h d)")))


class TransformerBlock(nn.Module):
    """Pre-LN block: x + attn(LN x), then x + MLP(LN x)."""

    def __init__(self, config: TransformerConfig) -> None:
        super().__init__()
        e = config.embed_dim
        self.ln_attn = nn.LayerNorm(e)
        self.attn = SelfAttention(e, config.num_heads, config.dropout)
        self.ln_mlp = nn.LayerNorm(e)
        self.mlp = nn.Sequential(
            nn.Linear(e, 4 * e), nn.GELU(), nn.Linear(4 * e, e), nn.Dropout(config.dropout)
        )

    def forward(self, x: torch.Tensor, cache: LayerKVCache | None = None, start: int = 0) -> torch.Tensor:
        """(B, T, E) -> (B, T, E)."""
        x = x + self.attn(self.ln_attn(x), cache, start)
        return x + self.mlp(self.ln_mlp(x))


class Transformer(nn.Module):
    """Stack of `num_layers` causal pre-LN blocks plus a final LayerNorm; no position handling."""

    def __init__(self, config: TransformerConfig) -> None:
        super().__init__()
        self.config = config
        self.dropout = nn.Dropout(config.dropout)
        self.blocks = nn.ModuleList([TransformerBlock(config) for _ in range(config.num_layers)])
        self.ln_final = nn.LayerNorm(config.embed_dim)
        self.apply(init_weights)

    def new_cache(
        self,
        batch_size: int,
        max_tokens: int,
        device: torch.device | str,
        dtype: torch.dtype = torch.float32,
        per_row: bool = False,
    ) -> KVCache:
        """An empty KV cache sized for this transformer; `per_row` gives a `RowKVCache` whose rows keep
        their own lengths (independent imagined episodes)."""
        c = self.config
        cls = RowKVCache if per_row else KVCache
        return cls(c.num_layers, batch_size, c.num_heads, max_tokens, c.embed_dim // c.num_heads, device, dtype)

    def forward(self, x: torch.Tensor, cache: KVCache | RowKVCache | None = None) -> torch.Tensor:
        """Embeddings (B, T, E) -> hidden states (B, T, E).

        Without a cache this is one causal pass over the T tokens. With a cache holding L tokens, the T
        new tokens attend to the L cached ones and themselves (causally), are appended to the cache and
        the cache length grows by T. Cached decoding needs `torch.no_grad()`.
        """
        if x.ndim != 3 or x.shape[-1] != self.config.embed_dim:
            raise ValueError(
                f"Transformer: expected (B, T, {self.config.embed_dim}) inputs, got {tuple(x.shape)}"
            )
        start = 0
        if cache is not None:
            if cache.num_layers != len(self.blocks):
                raise ValueError(
                    f"Transformer: cache has {cache.num_layers} layers, model has {len(self.blocks)}"
                )
            cache.check_fits(x.shape[0], x.shape[1])
            start = cache.length
        x = self.dropout(x)
        for i, block in enumerate(self.blocks):
            x = block(x, None if cache is None else cache.layers[i], start)
        if cache is not None:
            cache.advance(x.shape[1])
        return self.ln_final(x)
