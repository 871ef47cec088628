"""The Delta-tokenizer: a discrete autoencoder of transitions (x_t, a_t, x_{t+1}) (facts sheet 2.2-2.4).

The encoder sees the previous frame, a learnt action plane and the next frame, and describes what
changed with K tokens (2x2 patches of the 8x8 latent map for K = 4). The decoder rebuilds the whole
next frame from a CNN embedding of the previous frame, an action embedding and the quantised tokens; with
`decoder="unet"` it also sees the previous-frame CNN's map at every resolution (`skip_decoder.py`).
`BaseTokenizer` holds what the Delta and the IRIS-style ablation (`iris_tokenizer.py`) share: the
quantizer, token embedding, burn-in and the reconstruction losses.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import torch
from einops import rearrange
from torch import Tensor, nn

from deltasim.config import TokenizerConfig
from deltasim.models.conv import FrameDecoder, FrameEncoder
from deltasim.models.init import init_weights
from deltasim.models.open_loop_decoding import open_loop_reconstruct
from deltasim.models.quantizer import Quantizer
from deltasim.models.reconstruction_loss import reconstruction_terms
from deltasim.models.scroll_gates import ScrollGates
from deltasim.models.skip_decoder import SkipFrameDecoder
from deltasim.models.token_grid import FRAME_SIZE, latent_size, patchify, token_grid, unpatchify


@dataclass
class TokenizerEncoding:
    """The tokens of N transitions (or frames, for the IRIS ablation)."""

    ids: Tensor
    """(N, K) int64 token indices."""
    q: Tensor
    """(N, K, token_dim) straight-through quantised tokens, what `decode` consumes."""
    z: Tensor
    """(N, K, code_dim) l2-normalised vectors before quantisation."""
    commitment_loss: Tensor
    """Scalar, already weighted."""
    metrics: dict[str, float] = field(default_factory=dict)
    """Quantizer metrics: `codebook_entropy`, `codewords_revived`."""


@dataclass
class TokenizerLosses:
    """Weighted tokenizer losses (their sum is `total`) and unweighted metrics for logging."""

    total: Tensor
    l1: Tensor
    l2: Tensor
    max_pixel: Tensor
    commitment: Tensor
    metrics: dict[str, float] = field(default_factory=dict)
    """Unweighted: `mse`, `l1_error`, `max_pixel_error`, `commitment`, `codebook_entropy`,
    `codewords_revived`, `num_samples`."""


def quantize_pixels(frames: Tensor) -> Tensor:
    """Clamp to [0, 1] and round to multiples of 1/255, as stored frames are."""
    return frames.clamp(0.0, 1.0).mul(255.0).round().div(255.0)


def check_frames(name: str, frames: Tensor, channels: int) -> None:
    """Raise a clear error unless `frames` is a float (N, channels, 64, 64) batch."""
    if frames.ndim != 4 or tuple(frames.shape[1:]) != (channels, FRAME_SIZE, FRAME_SIZE):
        raise ValueError(f"{name}: expected shape (N, {channels}, 64, 64), got {tuple(frames.shape)}")
    if not frames.is_floating_point():
        raise ValueError(f"{name}: expected float frames in [0, 1], got dtype {frames.dtype}")


def check_actions(name: str, actions: Tensor, shape: tuple[int, ...]) -> None:
    """Raise a clear error unless `actions` is an integer tensor of the given shape."""
    if tuple(actions.shape) != shape or actions.is_floating_point() or actions.dtype == torch.bool:
        raise ValueError(
            f"{name}: expected integer actions of shape {shape}, got {actions.dtype} {tuple(actions.shape)}"
        )


class BaseTokenizer(nn.Module):
    """What every tokenizer shares; subclasses build `quantizer` and implement `encode`, `decode`."""

    def __init__(self, config: TokenizerConfig, grid: int, token_dim: int) -> None:
        super().__init__()
        self.config = config
        self.grid = grid
        self.tokens_per_frame = grid * grid
        self.vocab_size = config.vocab_size
        self.token_dim = token_dim
        self.quantizer = Quantizer.from_config(config, token_dim)

    def encode(self, prev: Tensor, action: Tensor, next: Tensor) -> TokenizerEncoding:
        """Tokens of the transitions (prev, action) -> next."""
        raise NotImplementedError

    def decode(self, prev: Tensor, action: Tensor, q: Tensor, clamp: bool = False) -> Tensor:
        """(N, K, token_dim) tokens -> (N, 3, 64, 64) next frames."""
        raise NotImplementedError

    def embed_tokens(self, ids: Tensor) -> Tensor:
        """(..., K) token ids -> (..., K, token_dim), the decoder's input for those tokens."""
        return self.quantizer.embed_tokens(ids)

    def decode_ids(self, prev: Tensor, action: Tensor, ids: Tensor, clamp: bool = True) -> Tensor:
        """(N, K) token ids -> (N, 3, 64, 64) next frames (clamped and 1/255-rounded by default)."""
        return self.decode(prev, action, self.embed_tokens(ids), clamp=clamp)

    def _quantize(self, tokens: Tensor) -> TokenizerEncoding:
        out = self.quantizer(tokens)  # tokens (N, K, token_dim)
        return TokenizerEncoding(out.ids, out.q, out.z, out.commitment_loss, out.metrics)

    @torch.no_grad()
    def burn_in(self, frames: Tensor, actions: Tensor) -> Tensor:
        """Token ids (B, T, K) of the T transitions in frames (B, T+1, 3, 64, 64), actions (B, T)."""
        if frames.ndim != 5 or frames.shape[1] < 2:
            raise ValueError(
                f"burn_in: expected frames (B, T+1, 3, 64, 64) with T >= 1, got {tuple(frames.shape)}"
            )
        b, t = frames.shape[0], frames.shape[1] - 1
        check_actions("burn_in actions", actions, (b, t))
        prev = rearrange(frames[:, :-1], "b t c h w -> (b t) c h w")
        nxt = rearrange(frames[:, 1:], "b t c h w -> (b t) c h w")
        ids = self.encode(prev, rearrange(actions, "b t -> (b t)"), nxt).ids  # (B*T, K)
        return rearrange(ids, "(b t) k -> b t k", b=b)

    def training_encode(self, prev: Tensor, action: Tensor, next: Tensor) -> TokenizerEncoding:
        """`encode` for the training losses; with `config.frozen_encoder` the encoder side runs without gradient
        in evaluation mode (no codebook update) and the decoder gets `embed_tokens(ids)`, so only the decoder
        side learns."""
        if not self.config.frozen_encoder:
            return self.encode(prev, action, next)
        modes = [(m, m.training) for m in (self.encoder, self.quantizer)]  # what decides the tokens
        try:
            for module, _ in modes:
                module.eval()
            with torch.no_grad():
                enc = self.encode(prev, action, next)
        finally:
            for module, mode in modes:
                module.train(mode)
        zero = enc.commitment_loss.new_zeros(())
        return TokenizerEncoding(enc.ids, self.embed_tokens(enc.ids), enc.z, zero, enc.metrics)

    def training_samples(
        self, frames: Tensor, actions: Tensor, mask: Tensor
    ) -> tuple[Tensor, Tensor, Tensor]:
        """(prev, action, target) for every real transition t -> t+1 (both frames unpadded)."""
        valid = mask[:, :-1] & mask[:, 1:]  # (B, T-1)
        return frames[:, :-1][valid], actions[:, :-1][valid], frames[:, 1:][valid]

    def compute_loss(self, frames: Tensor, actions: Tensor, mask: Tensor) -> TokenizerLosses:
        """Losses over the real samples: frames (B, T, 3, 64, 64) in [0, 1], actions (B, T), mask (B, T)."""
        frame_shape = (self.config.image_channels, FRAME_SIZE, FRAME_SIZE)
        if frames.ndim != 5 or tuple(frames.shape[2:]) != frame_shape:
            raise ValueError(f"compute_loss: expected frames (B, T, 3, 64, 64), got {tuple(frames.shape)}")
        b, t = frames.shape[:2]
        check_actions("compute_loss actions", actions, (b, t))
        if tuple(mask.shape) != (b, t) or mask.dtype != torch.bool:
            raise ValueError(
                f"compute_loss: expected a bool mask of shape {(b, t)}, got {mask.dtype} {tuple(mask.shape)}"
            )
        if not (mask[:, :-1] & mask[:, 1:]).any():
            raise ValueError(
                "compute_loss: the mask leaves no real sample (every transition touches padding)"
            )
        if self.config.open_loop_fraction > 0 and self.config.kind == "delta":
            enc, recon, target = open_loop_reconstruct(self, frames, actions, mask, self.config.open_loop_fraction)
        else:
            prev, action, target = self.training_samples(frames, actions, mask)  # (M, ...)
            enc = self.training_encode(prev, action, target)
            recon = self.decode(prev, action, enc.q)  # (M, 3, 64, 64), unclamped
        terms = reconstruction_terms(target, recon, self.config)  # fp32; L1 / L2 focus-weighted if configured
        l1_error, mse, worst = terms.l1_error, terms.mse, terms.worst_pixel
        cfg = self.config
        l1, l2, max_pixel = cfg.l1_weight * terms.l1_loss, cfg.l2_weight * terms.l2_loss, cfg.max_pixel_weight * worst
        total = l1 + l2 + max_pixel + enc.commitment_loss
        logged = torch.stack([mse, l1_error, worst, enc.commitment_loss / max(cfg.commitment_weight, 1e-12)])
        mse_v, l1_v, worst_v, commit_v = logged.detach().float().tolist()
        metrics = {"mse": mse_v, "l1_error": l1_v, "max_pixel_error": worst_v, "commitment": commit_v}
        metrics.update(enc.metrics)
        metrics["num_samples"] = float(target.shape[0])
        return TokenizerLosses(total, l1, l2, max_pixel, enc.commitment_loss, metrics)

    def forward(self, frames: Tensor, actions: Tensor, mask: Tensor) -> TokenizerLosses:
        """Same as `compute_loss` (so DDP can wrap the tokenizer)."""
        return self.compute_loss(frames, actions, mask)


class DeltaTokenizer(BaseTokenizer):
    """Encodes the stochastic delta of (x_t, a_t) -> x_{t+1} into K tokens; decodes x_{t+1} from them."""

    def __init__(self, config: TokenizerConfig) -> None:
        if config.kind != "delta":
            raise ValueError(f"DeltaTokenizer needs config.kind == 'delta', got {config.kind!r}")
        hw = latent_size(config.encoder)
        if latent_size(config.frame_cnn) != hw:
            raise ValueError(
                f"frame_cnn latent side {latent_size(config.frame_cnn)} != encoder latent side {hw}"
            )
        grid = token_grid(config.tokens_per_frame, hw)
        super().__init__(config, grid, (hw // grid) ** 2 * config.latent_dim)
        self.latent_hw = hw
        c, a = config.image_channels, config.num_actions
        self.encoder_action_plane = nn.Embedding(a, FRAME_SIZE * FRAME_SIZE)
        encoder_in = 3 * c + 1 if config.encoder_sees_difference else 2 * c + 1
        self.encoder = FrameEncoder(encoder_in, config.latent_dim, config.encoder)
        self.frame_cnn = FrameEncoder(c, config.frame_cnn_latent_dim, config.frame_cnn)
        self.decoder_action_embedding = nn.Embedding(a, config.action_channels * hw * hw)
        decoder_in = config.frame_cnn_latent_dim + config.action_channels + config.latent_dim
        self.decoder: FrameDecoder | SkipFrameDecoder
        if config.decoder == "paper":
            self.decoder = FrameDecoder(decoder_in, c, config.encoder)
        elif config.decoder == "unet":
            if tuple(config.frame_cnn.downsample) != tuple(config.encoder.downsample):
                raise ValueError(
                    f"decoder='unet' needs frame_cnn.downsample == encoder.downsample, got "
                    f"{config.frame_cnn.downsample} and {config.encoder.downsample}"
                )
            self.decoder = SkipFrameDecoder(decoder_in, c, config.encoder, self.frame_cnn.stage_widths)
        else:
            raise ValueError(f"unknown decoder {config.decoder!r}; choose 'paper' or 'unet'")
        self.scroll_gates: ScrollGates | None = None
        if config.scroll_skip_px < 0 or config.scroll_skip_px >= FRAME_SIZE:
            raise ValueError(f"scroll_skip_px must be in [0, {FRAME_SIZE}), got {config.scroll_skip_px}")
        if config.scroll_still_gate and not config.scroll_skip_px:
            raise ValueError("scroll_still_gate needs scroll_skip_px > 0 (it is a fifth scroll gate)")
        if config.scroll_target_gate and not config.scroll_skip_px:
            raise ValueError("scroll_target_gate needs scroll_skip_px > 0 (it is a term of the scroll gates)")
        if config.scroll_skip_px:
            if len(config.scroll_gains) != 4:
                raise ValueError(f"scroll_gains must be (pixel, action, tokens, target), got {config.scroll_gains}")
            if config.decoder != "unet":
                raise ValueError("scroll_skip_px needs decoder='unet' (its gates read the U-Net's last features)")
            self.scroll_gates = ScrollGates(self.decoder.feature_width, a, self.tokens_per_frame * self.token_dim,
                                            config.scroll_skip_px, config.scroll_region, config.scroll_still_box,
                                            config.scroll_still_gate, config.scroll_target_gate,
                                            tuple(config.scroll_gains))
        self.apply(init_weights)
        if self.scroll_gates is not None:  # off at init: the decoder computes what it did without them
            self.scroll_gates.zero_()
        if config.unit_scale_inputs:
            # Unit-norm codes through N(0, 1) weights give unit-variance token channels; N(0, 1) embeddings
            # give unit-variance action channels (nn.Embedding's own default).
            nn.init.normal_(self.quantizer.post_quant_proj.weight, std=1.0)
            nn.init.normal_(self.decoder_action_embedding.weight, std=1.0)
            nn.init.normal_(self.encoder_action_plane.weight, std=1.0)

    def encode(self, prev: Tensor, action: Tensor, next: Tensor) -> TokenizerEncoding:
        """prev/next (N, 3, 64, 64) in [0, 1], action (N,) -> ids (N, K), q (N, K, token_dim), z (N, K, D)"""
        c = self.config.image_channels
        check_frames("encode prev", prev, c)
        check_frames("encode next", next, c)
        check_actions("encode action", action, (prev.shape[0],))
        plane = rearrange(self.encoder_action_plane(action), "n (h w) -> n 1 h w", h=FRAME_SIZE)
        inputs = [prev, plane.to(prev.dtype), next]
        if self.config.encoder_sees_difference:
            inputs.append(next - prev)
        latent = self.encoder(torch.cat(inputs, dim=1))  # (N, 2c + 1 [+ c], 64, 64) -> (N, latent, 8, 8)
        return self._quantize(patchify(latent, self.grid))

    def decode(self, prev: Tensor, action: Tensor, q: Tensor, clamp: bool = False) -> Tensor:
        """prev (N, 3, 64, 64), action (N,), q (N, K, token_dim) -> next frame (N, 3, 64, 64)."""
        check_frames("decode prev", prev, self.config.image_channels)
        check_actions("decode action", action, (prev.shape[0],))
        if tuple(q.shape) != (prev.shape[0], self.tokens_per_frame, self.token_dim):
            expected = (prev.shape[0], self.tokens_per_frame, self.token_dim)
            raise ValueError(f"decode: expected q of shape {expected}, got {tuple(q.shape)}")
        skips: list[Tensor] = []
        if isinstance(self.decoder, SkipFrameDecoder):
            frame_emb, skips = self.frame_cnn.pyramid(prev)  # (N, f, 8, 8), one map per stage
        else:
            frame_emb = self.frame_cnn(prev)  # (N, f, 8, 8)
        act = rearrange(
            self.decoder_action_embedding(action), "n (c h w) -> n c h w", h=self.latent_hw, w=self.latent_hw
        )
        latent = unpatchify(q, self.grid, self.config.latent_dim)  # (N, latent, 8, 8)
        dtype = frame_emb.dtype
        x = torch.cat([frame_emb, act.to(dtype), latent.to(dtype)], dim=1)  # (N, f + a + latent, 8, 8)
        if self.scroll_gates is None:
            out = self.decoder(x, skips) if skips else self.decoder(x)  # (N, 3, 64, 64)
        else:  # gates mix the decoder's output with the previous frame scrolled each way
            h = self.decoder.features(x, skips)  # (N, width, 64, 64)
            out = self.scroll_gates(self.decoder.tail(h), prev, h, action, q.to(h.dtype))  # (N, 3, 64, 64)
        return quantize_pixels(out) if clamp else out


def make_tokenizer(config: TokenizerConfig) -> BaseTokenizer:
    """The tokenizer `config.kind` names: `delta` -> DeltaTokenizer, `iris` -> IrisTokenizer."""
    if config.kind == "delta":
        return DeltaTokenizer(config)
    if config.kind == "iris":
        from deltasim.models.iris_tokenizer import IrisTokenizer  # local: iris_tokenizer imports this module

        return IrisTokenizer(config)
    raise ValueError(f"unknown tokenizer kind {config.kind!r}; choose 'delta' or 'iris'")
