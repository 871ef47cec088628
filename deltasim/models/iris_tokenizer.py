"""The IRIS-style ablation tokenizer: each frame is encoded and decoded alone (paper, Figure 2 left).

No previous frame and no action reach the encoder or the decoder, so the K_I tokens (16: 2x2 patches
of the 8x8 latent map, 64: one per latent pixel) must describe the whole frame. It keeps the Delta
tokenizer's interface, so the world model and the dream env run unchanged on top of it: `prev` and
`action` arguments are accepted and ignored.
"""

from __future__ import annotations

from torch import Tensor

from deltasim.config import TokenizerConfig
from deltasim.models.conv import FrameDecoder, FrameEncoder
from deltasim.models.init import init_weights
from deltasim.models.token_grid import latent_size, patchify, token_grid, unpatchify
from deltasim.models.tokenizer import BaseTokenizer, TokenizerEncoding, check_frames, quantize_pixels


class IrisTokenizer(BaseTokenizer):
    """Frame autoencoder with K_I tokens per frame, same methods as `DeltaTokenizer`."""

    def __init__(self, config: TokenizerConfig) -> None:
        if config.kind != "iris":
            raise ValueError(f"IrisTokenizer needs config.kind == 'iris', got {config.kind!r}")
        hw = latent_size(config.encoder)
        grid = token_grid(config.tokens_per_frame, hw)
        super().__init__(config, grid, (hw // grid) ** 2 * config.latent_dim)
        self.latent_hw = hw
        self.encoder = FrameEncoder(config.image_channels, config.latent_dim, config.encoder)
        self.decoder = FrameDecoder(config.latent_dim, config.image_channels, config.encoder)
        self.apply(init_weights)

    def encode(self, prev: Tensor, action: Tensor, next: Tensor) -> TokenizerEncoding:
        """Tokens of `next` (N, 3, 64, 64) alone; `prev` and `action` are ignored."""
        check_frames("encode next", next, self.config.image_channels)
        return self.encode_frames(next)

    def encode_frames(self, frames: Tensor) -> TokenizerEncoding:
        """frames (N, 3, 64, 64) in [0, 1] -> ids (N, K), q (N, K, token_dim), z (N, K, code_dim)."""
        check_frames("encode_frames", frames, self.config.image_channels)
        return self._quantize(patchify(self.encoder(frames), self.grid))

    def decode(self, prev: Tensor, action: Tensor, q: Tensor, clamp: bool = False) -> Tensor:
        """q (N, K, token_dim) -> frames (N, 3, 64, 64); `prev` and `action` are ignored."""
        if q.ndim != 3 or tuple(q.shape[1:]) != (self.tokens_per_frame, self.token_dim):
            expected = f"(N, {self.tokens_per_frame}, {self.token_dim})"
            raise ValueError(f"decode: expected q of shape {expected}, got {tuple(q.shape)}")
        out = self.decoder(unpatchify(q, self.grid, self.config.latent_dim))  # (N, 3, 64, 64)
        return quantize_pixels(out) if clamp else out

    def training_samples(
        self, frames: Tensor, actions: Tensor, mask: Tensor
    ) -> tuple[Tensor, Tensor, Tensor]:
        """Every real frame is a sample: (frame, action, frame) for each mask[b, t]."""
        real = frames[mask]  # (M, 3, 64, 64)
        return real, actions[mask], real
