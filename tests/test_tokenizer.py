"""The Delta tokenizer and the IRIS-style ablation: shapes, parameter counts, masks, decoding, learning."""

from __future__ import annotations

import dataclasses

import crafter
import numpy as np
import pytest
import torch

from deltasim.config import TokenizerConfig, make_config
from deltasim.models.iris_tokenizer import IrisTokenizer
from deltasim.models.token_grid import patchify, unpatchify
from deltasim.models.tokenizer import DeltaTokenizer, TokenizerLosses, make_tokenizer


def tiny_config(**overrides) -> TokenizerConfig:
    return dataclasses.replace(make_config("tiny").tokenizer, **overrides)


def random_transitions(n: int, num_actions: int = 17, seed: int = 0):
    gen = torch.Generator().manual_seed(seed)
    prev = torch.rand(n, 3, 64, 64, generator=gen)
    nxt = torch.rand(n, 3, 64, 64, generator=gen)
    action = torch.randint(num_actions, (n,), generator=gen)
    return prev, action, nxt


def crafter_segment(steps: int, seed: int = 0) -> tuple[torch.Tensor, torch.Tensor]:
    """Real Crafter frames (1, steps+1, 3, 64, 64) in [0, 1] and actions (1, steps+1) from random play."""
    env = crafter.Env(seed=seed)
    rng = np.random.default_rng(seed)
    frames, actions = [env.reset()], []
    for _ in range(steps):
        action = int(rng.integers(env.action_space.n))
        obs, _, done, _ = env.step(action)
        frames.append(obs)
        actions.append(action)
        assert not done
    actions.append(0)  # the action after the last frame is never used
    video = torch.from_numpy(np.stack(frames)).permute(0, 3, 1, 2).float().div(255.0)
    return video[None], torch.tensor(actions)[None]


def test_tiny_shapes_and_roundtrip_of_patching() -> None:
    torch.manual_seed(0)
    tokenizer = DeltaTokenizer(tiny_config())
    assert tokenizer.tokens_per_frame == 4 and tokenizer.vocab_size == 64
    assert tokenizer.token_dim == 4 * 4 * 16
    prev, action, nxt = random_transitions(3)
    enc = tokenizer.encode(prev, action, nxt)
    assert enc.ids.shape == (3, 4) and enc.ids.dtype == torch.int64
    assert enc.q.shape == (3, 4, 256) and enc.z.shape == (3, 4, 16)
    assert enc.commitment_loss.ndim == 0 and "codebook_entropy" in enc.metrics
    assert tokenizer.decode(prev, action, enc.q).shape == (3, 3, 64, 64)
    assert tokenizer.embed_tokens(enc.ids[None]).shape == (1, 3, 4, 256)
    latent = torch.arange(2 * 16 * 8 * 8.0).reshape(2, 16, 8, 8)
    tokens = patchify(latent, 2)
    assert tokens.shape == (2, 4, 256)
    # token 1 is the top-right 4x4 patch; its values run pixel-major, then channel
    torch.testing.assert_close(tokens[0, 1, :16], latent[0, :, 0, 4])
    torch.testing.assert_close(tokens[0, 1, 16:32], latent[0, :, 0, 5])
    torch.testing.assert_close(unpatchify(tokens, 2, 16), latent)


def test_paper_shapes_and_parameter_counts() -> None:
    torch.manual_seed(0)
    tokenizer = make_tokenizer(make_config("paper").tokenizer)
    assert isinstance(tokenizer, DeltaTokenizer)

    def count(module: torch.nn.Module) -> int:
        return sum(p.numel() for p in module.parameters())

    assert count(tokenizer) == pytest.approx(5.41e6, rel=0.02)
    assert count(tokenizer.encoder) == pytest.approx(1.89e6, rel=0.02)
    assert count(tokenizer.decoder) == pytest.approx(1.55e6, rel=0.02)
    assert count(tokenizer.frame_cnn) == pytest.approx(1.76e6, rel=0.02)
    assert tokenizer.encoder.net[0].in_channels == 7  # prev (3) | action plane (1) | next (3)
    assert tokenizer.decoder.net[0].in_channels == 8 + 4 + 64
    assert tokenizer.token_dim == 1024 and tokenizer.quantizer.codebook.shape == (1024, 64)
    prev, action, nxt = random_transitions(2)
    with torch.no_grad():
        enc = tokenizer.encode(prev, action, nxt)
        assert enc.ids.shape == (2, 4) and enc.q.shape == (2, 4, 1024) and enc.z.shape == (2, 4, 64)
        assert tokenizer.decode(prev, action, enc.q).shape == (2, 3, 64, 64)


def test_generalised_token_grid_and_bad_k() -> None:
    tokenizer = DeltaTokenizer(tiny_config(tokens_per_frame=16))
    prev, action, nxt = random_transitions(2)
    enc = tokenizer.encode(prev, action, nxt)
    assert enc.ids.shape == (2, 16) and enc.q.shape == (2, 16, 2 * 2 * 16)
    assert tokenizer.decode(prev, action, enc.q).shape == (2, 3, 64, 64)
    for bad in (3, 8, 9):
        with pytest.raises(ValueError, match=f"tokens_per_frame={bad}"):
            DeltaTokenizer(tiny_config(tokens_per_frame=bad))
    with pytest.raises(ValueError, match="kind"):
        DeltaTokenizer(tiny_config(kind="iris"))


def test_bad_inputs_are_named() -> None:
    tokenizer = DeltaTokenizer(tiny_config())
    prev, action, nxt = random_transitions(2)
    with pytest.raises(ValueError, match="encode next"):
        tokenizer.encode(prev, action, nxt[:, :, :32])
    with pytest.raises(ValueError, match="encode action"):
        tokenizer.encode(prev, action.float(), nxt)
    frames = torch.rand(1, 3, 3, 64, 64)
    with pytest.raises(ValueError, match="bool mask"):
        tokenizer.compute_loss(frames, torch.zeros(1, 3, dtype=torch.long), torch.ones(1, 3))
    with pytest.raises(ValueError, match="no real sample"):
        mask = torch.tensor([[True, False, True]])
        tokenizer.compute_loss(frames, torch.zeros(1, 3, dtype=torch.long), mask)


def test_padding_contributes_nothing() -> None:
    torch.manual_seed(0)
    tokenizer = DeltaTokenizer(tiny_config()).eval()  # eval: the codebook stays put between calls
    gen = torch.Generator().manual_seed(1)
    frames = torch.rand(2, 5, 3, 64, 64, generator=gen)
    actions = torch.randint(17, (2, 5), generator=gen)
    mask = torch.tensor([[False, False, True, True, True], [True, True, True, False, False]])
    losses = tokenizer.compute_loss(frames, actions, mask)
    assert isinstance(losses, TokenizerLosses)
    assert losses.metrics["num_samples"] == 2 + 2  # transitions with both frames real
    noisy_frames, noisy_actions = frames.clone(), actions.clone()
    noisy_frames[~mask] = torch.rand(int((~mask).sum()), 3, 64, 64, generator=gen) * 5 - 2
    noisy_actions[~mask] = torch.randint(17, (int((~mask).sum()),), generator=gen)
    noisy_actions[0, -1] = (actions[0, -1] + 1) % 17  # the last frame's action is never used either
    noisy = tokenizer.compute_loss(noisy_frames, noisy_actions, mask)
    for name in ("total", "l1", "l2", "max_pixel", "commitment"):
        torch.testing.assert_close(getattr(noisy, name), getattr(losses, name), msg=name)
    # a real frame does change the loss
    changed = frames.clone()
    changed[0, 3] = 1.0 - changed[0, 3]
    assert not torch.allclose(tokenizer.compute_loss(changed, actions, mask).total, losses.total)
    expected_total = losses.l1 + losses.l2 + losses.max_pixel + losses.commitment
    torch.testing.assert_close(losses.total, expected_total)
    assert losses.l2.item() == pytest.approx(losses.metrics["mse"], rel=1e-5)  # l2 weight is 1.0


def test_decode_clamp_and_burn_in() -> None:
    torch.manual_seed(0)
    tokenizer = DeltaTokenizer(tiny_config())
    prev, action, nxt = random_transitions(4)
    enc = tokenizer.encode(prev, action, nxt)
    with torch.no_grad():
        big = enc.q * 50.0  # push the unbounded decoder output well outside [0, 1]
        raw = tokenizer.decode(prev, action, big)
        clamped = tokenizer.decode(prev, action, big, clamp=True)
    assert raw.min() < 0.0 or raw.max() > 1.0
    assert clamped.min() >= 0.0 and clamped.max() <= 1.0
    torch.testing.assert_close(clamped * 255.0, (clamped * 255.0).round(), atol=1e-4, rtol=0)
    decoded = tokenizer.decode_ids(prev, action, enc.ids)
    assert decoded.shape == (4, 3, 64, 64) and decoded.min() >= 0.0 and decoded.max() <= 1.0

    frames = torch.rand(2, 4, 3, 64, 64)
    actions = torch.randint(17, (2, 3))
    codebook = tokenizer.quantizer.codebook.clone()
    ids = tokenizer.burn_in(frames, actions)  # train mode, but no_grad: the codebook must not move
    assert ids.shape == (2, 3, 4) and ids.dtype == torch.int64
    torch.testing.assert_close(tokenizer.quantizer.codebook, codebook)
    with torch.no_grad():
        direct = tokenizer.encode(frames[1, :-1], actions[1], frames[1, 1:]).ids
    torch.testing.assert_close(ids[1], direct)
    with pytest.raises(ValueError, match="burn_in actions"):
        tokenizer.burn_in(frames, torch.randint(17, (2, 4)))


def test_tiny_tokenizer_overfits_real_crafter_frames() -> None:
    """fp32 on purpose: on CPUs without AVX-512-BF16/AMX, bf16 autocast convs are ~10x slower."""
    torch.manual_seed(0)
    frames, actions = crafter_segment(steps=8)  # 9 frames, 8 transitions
    mask = torch.ones(frames.shape[:2], dtype=torch.bool)
    tokenizer = DeltaTokenizer(tiny_config())
    optimizer = torch.optim.Adam(tokenizer.parameters(), lr=2e-3)

    def eval_mse() -> float:
        tokenizer.eval()
        with torch.no_grad():
            mse = tokenizer.compute_loss(frames, actions, mask).metrics["mse"]
        tokenizer.train()
        return mse

    initial = eval_mse()
    for _ in range(120):
        losses = tokenizer.compute_loss(frames, actions, mask)
        optimizer.zero_grad()
        losses.total.backward()
        optimizer.step()
    final = eval_mse()
    assert final < initial / 10, f"L2 went {initial:.4f} -> {final:.4f}, less than a 10x fall"
    assert int(tokenizer.quantizer.num_updates) == 120


@pytest.mark.parametrize("tokens", [16, 64])
def test_iris_tokenizer_shapes_and_loss(tokens: int) -> None:
    torch.manual_seed(0)
    config = tiny_config(kind="iris", tokens_per_frame=tokens)
    tokenizer = make_tokenizer(config)
    assert isinstance(tokenizer, IrisTokenizer)
    assert tokenizer.tokens_per_frame == tokens and tokenizer.token_dim == (64 // tokens) * 16
    prev, action, nxt = random_transitions(3)
    enc = tokenizer.encode(prev, action, nxt)
    assert enc.ids.shape == (3, tokens) and enc.q.shape == (3, tokens, tokenizer.token_dim)
    assert enc.z.shape == (3, tokens, 16)
    out = tokenizer.decode(prev, action, enc.q)
    assert out.shape == (3, 3, 64, 64)
    # prev and action are ignored by both halves
    tokenizer.eval()
    with torch.no_grad():
        other = random_transitions(3, seed=1)
        torch.testing.assert_close(
            tokenizer.encode(other[0], other[1], nxt).ids, tokenizer.encode(prev, action, nxt).ids
        )
        q = tokenizer.embed_tokens(enc.ids)
        torch.testing.assert_close(tokenizer.decode(other[0], other[1], q), tokenizer.decode(prev, action, q))
    assert tokenizer.burn_in(torch.rand(2, 3, 3, 64, 64), torch.randint(17, (2, 2))).shape == (2, 2, tokens)
    tokenizer.train()
    frames = torch.rand(2, 3, 3, 64, 64)
    mask = torch.tensor([[True, True, True], [False, True, True]])
    losses = tokenizer.compute_loss(frames, torch.randint(17, (2, 3)), mask)
    assert isinstance(losses, TokenizerLosses) and losses.metrics["num_samples"] == 5  # every real frame
    losses.total.backward()
    assert tokenizer.encoder.net[0].weight.grad.abs().sum() > 0


def test_make_tokenizer_rejects_unknown_kind() -> None:
    with pytest.raises(ValueError, match="unknown tokenizer kind"):
        make_tokenizer(tiny_config(kind="vqgan"))
