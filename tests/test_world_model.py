"""World model: shapes, head slicing, masks at episode boundaries, cached imagination, learning."""

from __future__ import annotations

import dataclasses

import pytest
import torch

from deltasim.config import WorldModelConfig, make_config
from deltasim.models.block_padding import canonical_padding
from deltasim.models.world_model import WorldModel

K = 4


def tiny_config(**overrides: object) -> WorldModelConfig:
    return dataclasses.replace(make_config("tiny").world_model, **overrides)


def make_model(**overrides: object) -> WorldModel:
    torch.manual_seed(0)
    return WorldModel(tiny_config(**overrides)).eval()


def random_inputs(b: int, t: int, seed: int = 0, vocab: int = 64, num_actions: int = 17) -> dict:
    g = torch.Generator().manual_seed(seed)
    return dict(
        frames=torch.rand(b, t, 3, 64, 64, generator=g),
        actions=torch.randint(0, num_actions, (b, t), generator=g),
        tokens=torch.randint(0, vocab, (b, t, K), generator=g),
    )


def count(module: torch.nn.Module) -> int:
    return sum(p.numel() for p in module.parameters())


# ---------------------------------------------------------------------------------------- shapes
@pytest.mark.parametrize("use_i_tokens", [True, False])
def test_forward_shapes_and_ablation(use_i_tokens: bool) -> None:
    model = make_model(use_i_tokens=use_i_tokens)
    tpb = 6 if use_i_tokens else 5
    assert model.tokens_per_block == tpb and model.max_tokens == tpb * 8
    assert hasattr(model, "frame_cnn") == use_i_tokens
    x = random_inputs(2, 5)
    frames = x["frames"] if use_i_tokens else None
    with torch.no_grad():
        out = model(frames, x["actions"], x["tokens"])
    assert out.hidden.shape == (2, 5 * tpb, 64)
    assert out.logits_tokens.shape == (2, 5, K, 64)
    assert out.logits_rewards.shape == (2, 5, 255)
    assert out.logits_ends.shape == (2, 5, 2)
    b, t = 2, 5
    losses = model.compute_loss(
        frames, x["actions"], torch.zeros(b, t), torch.zeros(b, t, dtype=torch.bool),
        torch.ones(b, t, dtype=torch.bool), x["tokens"][:, :-1],
    )  # fmt: skip
    assert losses.total.ndim == 0 and torch.isfinite(losses.total)
    if not use_i_tokens:
        with pytest.raises(RuntimeError, match="use_i_tokens=False"):
            model.embed_frame(x["frames"][:, 0])


def test_config_errors() -> None:
    with pytest.raises(ValueError, match="frame_cnn_latent_dim"):
        WorldModel(tiny_config(frame_cnn_latent_dim=2))
    model = make_model()
    x = random_inputs(2, 3)
    with pytest.raises(ValueError, match="tokens must be"):
        model(x["frames"], x["actions"], x["tokens"][:, :, :3])
    with pytest.raises(ValueError, match="float"):
        model.embed_frame((x["frames"][:, 0] * 255).to(torch.uint8))
    with pytest.raises(ValueError, match="exceed the context"):
        y = random_inputs(1, 9)
        model(y["frames"], y["actions"], y["tokens"])


def test_paper_parameter_counts() -> None:
    model = WorldModel(make_config("paper").world_model)
    assert count(model) == pytest.approx(11.95e6, rel=0.02)
    assert count(model.transformer) + count(model.position_embedding) == pytest.approx(9.52e6, rel=0.02)
    assert count(model.frame_cnn) == pytest.approx(0.45e6, rel=0.02)
    assert model.tokens_per_block == 6 and model.max_tokens == 126


def test_init() -> None:
    model = make_model()
    assert abs(model.token_embedding.weight.std().item() - 0.02) < 2e-3
    assert torch.all(model.head_tokens[0].bias == 0)
    assert torch.all(model.frame_norm.weight == 1)


# ---------------------------------------------------------------------------------------- head slicing
def test_heads_read_the_right_positions() -> None:
    model = make_model()
    x = random_inputs(2, 4)
    with torch.no_grad():
        out = model(x["frames"], x["actions"], x["tokens"])
        h = out.hidden.reshape(2, 4, 6, 64)
        torch.testing.assert_close(out.logits_tokens, model.head_tokens(h[:, :, 1:5]))
        torch.testing.assert_close(out.logits_rewards, model.head_rewards(h[:, :, 1]))
        torch.testing.assert_close(out.logits_ends, model.head_ends(h[:, :, 1]))


@pytest.mark.parametrize("j", range(K))
def test_token_predictions_are_causal(j: int) -> None:
    """Changing z^{j+1} of block 2 leaves every prediction made before it unchanged."""
    model = make_model()
    x = random_inputs(2, 4)
    changed = x["tokens"].clone()
    changed[:, 2, j] = (changed[:, 2, j] + 1) % 64
    with torch.no_grad():
        a = model(x["frames"], x["actions"], x["tokens"])
        b = model(x["frames"], x["actions"], changed)
    same = dict(rtol=0, atol=1e-6)
    torch.testing.assert_close(a.logits_tokens[:, :2], b.logits_tokens[:, :2], **same)
    torch.testing.assert_close(a.logits_tokens[:, 2, : j + 1], b.logits_tokens[:, 2, : j + 1], **same)
    torch.testing.assert_close(a.logits_rewards[:, :3], b.logits_rewards[:, :3], **same)
    torch.testing.assert_close(a.logits_ends[:, :3], b.logits_ends[:, :3], **same)
    if j + 1 < K:  # the token at position z^{j+1} predicts z^{j+2}
        assert not torch.allclose(a.logits_tokens[:, 2, j + 1], b.logits_tokens[:, 2, j + 1])
    assert not torch.allclose(a.logits_rewards[:, 3], b.logits_rewards[:, 3])


def test_action_and_frame_feed_the_action_heads() -> None:
    model = make_model()
    x = random_inputs(2, 3)
    actions = x["actions"].clone()
    actions[:, 1] = (actions[:, 1] + 1) % 17
    frames = x["frames"].clone()
    frames[:, 2] = torch.rand(2, 3, 64, 64)
    with torch.no_grad():
        a = model(**x)
        b = model(x["frames"], actions, x["tokens"])
        c = model(frames, x["actions"], x["tokens"])
    assert not torch.allclose(a.logits_rewards[:, 1], b.logits_rewards[:, 1])
    assert not torch.allclose(a.logits_tokens[:, 1, 0], b.logits_tokens[:, 1, 0])
    torch.testing.assert_close(a.logits_rewards[:, 0], b.logits_rewards[:, 0], rtol=0, atol=1e-6)
    # A new frame at t=2 changes nothing that block 1 predicts (z_2 tokens, reward/end at t=1).
    torch.testing.assert_close(a.logits_tokens[:, :2], c.logits_tokens[:, :2], rtol=0, atol=1e-6)
    assert not torch.allclose(a.logits_ends[:, 2], c.logits_ends[:, 2])


# ---------------------------------------------------------------------------------------- loss masks
def boundary_batch() -> dict:
    """Sample 0: two left-padding frames; sample 1: episode ends at t=3, then right padding."""
    b, t = 2, 6
    x = random_inputs(b, t, seed=1)
    mask = torch.tensor([[0, 0, 1, 1, 1, 1], [1, 1, 1, 1, 0, 0]], dtype=torch.bool)
    terminated = torch.zeros(b, t, dtype=torch.bool)
    terminated[1, 3] = True
    frames = x["frames"] * mask[..., None, None, None]
    actions = x["actions"] * mask
    rewards = torch.rand(b, t, generator=torch.Generator().manual_seed(2)) * mask
    return dict(
        frames=frames, actions=actions, rewards=rewards, terminated=terminated, mask=mask,
        tokens=x["tokens"][:, :-1],
    )  # fmt: skip


def losses_of(model: WorldModel, batch: dict) -> torch.Tensor:
    with torch.no_grad():
        out = model.compute_loss(**batch)
    return torch.stack([out.latents, out.rewards, out.ends])


def test_padding_does_not_change_the_loss() -> None:
    model = make_model()
    base = boundary_batch()
    ref = losses_of(model, base)
    changes = {
        # tokens of transitions that are not both real: padding->padding, padding->real, real->padding
        "tokens": lambda x: x["tokens"].index_put_(
            (torch.tensor([0, 0, 1, 1]), torch.tensor([0, 1, 3, 4])), torch.randint(0, 64, (4, K))
        ),
        "rewards": lambda x: x["rewards"].masked_fill_(~x["mask"], 5.0),
        "terminated": lambda x: x["terminated"].masked_fill_(~x["mask"], True),
        "actions": lambda x: x["actions"].masked_fill_(~x["mask"], 3),
        "frames": lambda x: x["frames"].add_((~x["mask"])[..., None, None, None].float()),
    }
    for name, change in changes.items():
        batch = {k: v.clone() for k, v in base.items()}
        change(batch)
        assert not torch.equal(batch[name], base[name])
        torch.testing.assert_close(losses_of(model, batch), ref, rtol=0, atol=1e-6, msg=f"padded {name}")


def test_canonical_padding_on_a_constructed_case() -> None:
    """Padded frames become 0, padded actions 0, and exactly the tokens of transitions with a padded end 0."""
    mask = torch.tensor([[0, 1, 1, 1], [1, 1, 1, 0]], dtype=torch.bool)  # (B=2, T=4)
    frames = torch.ones(2, 4, 3, 64, 64)
    actions = torch.full((2, 3), 5)
    tokens = torch.full((2, 3, K), 7)
    f, a, z = canonical_padding(frames, actions, tokens, mask)
    assert f[:, :, 0, 0, 0].tolist() == [[0, 1, 1, 1], [1, 1, 1, 0]]
    assert a.tolist() == [[0, 5, 5], [5, 5, 5]]  # the action at a real frame stays, even into padding
    assert z[:, :, 0].tolist() == [[0, 7, 7], [7, 7, 0]]  # only real -> real transitions keep their tokens
    assert canonical_padding(None, actions, tokens, mask)[0] is None


def test_real_positions_change_the_loss() -> None:
    model = make_model()
    base = boundary_batch()
    ref = losses_of(model, base)

    def changed(name: str, index: tuple, value: object) -> torch.Tensor:
        batch = {k: v.clone() for k, v in base.items()}
        batch[name][index] = value
        return losses_of(model, batch)

    # The reward of the last real frame (the action taken there earned it) is a target.
    assert changed("rewards", (1, 3), 7.0)[1] != ref[1]
    assert changed("terminated", (1, 3), False)[2] != ref[2]
    # A token of a real transition (frames 2 -> 3 of sample 0) is a target.
    new_tokens = (base["tokens"][0, 2] + 1) % 64
    assert changed("tokens", (0, 2), new_tokens)[0] != ref[0]
    # The last frame of a segment cut mid-episode keeps its reward target.
    full = {k: v.clone() for k, v in base.items()}
    full["mask"][:] = True
    full["terminated"][:] = False
    a = losses_of(model, full)
    full["rewards"][0, -1] = 3.0
    assert losses_of(model, full)[1] != a[1]


def test_empty_mask_gives_zero_loss_and_gradients_flow() -> None:
    model = make_model().train()
    batch = boundary_batch()
    out = model.compute_loss(**batch)
    out.total.backward()
    for name in ("frame_cnn.net.0.weight", "token_embedding.weight", "head_ends.2.weight"):
        assert model.get_parameter(name).grad.abs().sum() > 0, name
    batch["mask"][:] = False
    empty = model.compute_loss(**batch)
    assert empty.total.item() == 0.0
    assert set(empty.metrics) >= {"latent_accuracy", "reward_ce", "end_accuracy", "latent_ce"}


# ---------------------------------------------------------------------------------------- imagination API
@pytest.mark.parametrize("use_i_tokens", [True, False])
def test_prime_and_steps_match_full_forward(use_i_tokens: bool) -> None:
    """prime(3 blocks) then 3 imagined steps reproduce one full pass over the same 6 blocks."""
    model = make_model(use_i_tokens=use_i_tokens)
    x = random_inputs(2, 6, seed=3)
    frames = x["frames"] if use_i_tokens else None
    n, close = 3, dict(rtol=0, atol=1e-5)
    with torch.no_grad():
        full = model(frames, x["actions"], x["tokens"])
        cache = model.new_cache(2, "cpu")
        hidden = model.prime(cache, None if frames is None else frames[:, : n + 1], x["actions"][:, :n],
                             x["tokens"][:, :n])  # fmt: skip
        assert cache.length == n * model.tokens_per_block + int(use_i_tokens)
        torch.testing.assert_close(hidden, full.hidden[:, : cache.length], **close)
        for t in range(n, 6):
            first = t == n
            step = model.step_action(
                cache,
                x["actions"][:, t],
                frames=None if first or not use_i_tokens else frames[:, t],
                last_tokens=None if first else x["tokens"][:, t - 1, K - 1],
            )
            torch.testing.assert_close(step.logits_rewards, full.logits_rewards[:, t], **close)
            torch.testing.assert_close(step.logits_ends, full.logits_ends[:, t], **close)
            torch.testing.assert_close(step.logits_token, full.logits_tokens[:, t, 0], **close)
            for k in range(1, K):
                logits = model.step_token(cache, x["tokens"][:, t, k - 1])
                torch.testing.assert_close(logits, full.logits_tokens[:, t, k], **close)
        assert cache.length == 6 * model.tokens_per_block - 1  # z^K of the last step not fed yet


def test_reprime_with_frame_embeddings_and_chunked_forward() -> None:
    model = make_model()
    x = random_inputs(2, 6, seed=4)
    with torch.no_grad():
        cache = model.new_cache(2, "cpu")
        model.prime(cache, x["frames"][:, 1:6], x["actions"][:, 1:5], x["tokens"][:, 1:5])
        after_frames = model.step_action(cache, x["actions"][:, 5])
        emb = model.embed_frame(x["frames"][:, 1:6])  # (B, 5, E): what a dream env keeps per step
        model.prime(cache, None, x["actions"][:, 1:5], x["tokens"][:, 1:5], frame_embeddings=emb)
        after_emb = model.step_action(cache, x["actions"][:, 5])
        torch.testing.assert_close(after_emb.logits_rewards, after_frames.logits_rewards, rtol=0, atol=1e-5)
        # Whole blocks can also be fed through forward() with a cache, chunk by chunk.
        full = model(**x)
        cache.reset()
        first = model(x["frames"][:, :2], x["actions"][:, :2], x["tokens"][:, :2], cache)
        second = model(x["frames"][:, 2:], x["actions"][:, 2:], x["tokens"][:, 2:], cache)
        torch.testing.assert_close(torch.cat([first.logits_tokens, second.logits_tokens], 1), full.logits_tokens,
                                   rtol=0, atol=1e-5)  # fmt: skip
        # Starting on an empty cache: step_action takes the frame alone.
        cache.reset()
        step = model.step_action(cache, x["actions"][:, 0], frames=x["frames"][:, 0])
        torch.testing.assert_close(step.logits_token, full.logits_tokens[:, 0, 0], rtol=0, atol=1e-5)


def test_prime_mask_matches_training_padding() -> None:
    model = make_model()
    batch = boundary_batch()
    frames, actions, tokens, mask = batch["frames"], batch["actions"], batch["tokens"], batch["mask"]
    garbage = tokens.clone()
    garbage[0, :2] = torch.randint(0, 64, (2, K))  # tokens of the left-padding transitions of sample 0
    with torch.no_grad():
        cache = model.new_cache(2, "cpu")
        a = model.prime(cache, frames, actions[:, :5], garbage, mask=mask)
        b = model.prime(cache, frames, actions[:, :5], tokens, mask=mask)
        # Training sees the same canonical padding: token 0 on transitions that are not both real.
        canonical = torch.cat([tokens, torch.zeros(2, 1, K, dtype=torch.long)], dim=1)
        canonical[0, :2] = 0
        canonical[1, 3:] = 0
        full = model(frames, actions, canonical)
    torch.testing.assert_close(a, b, rtol=0, atol=0)
    torch.testing.assert_close(a, full.hidden[:, : 5 * 6 + 1], rtol=0, atol=1e-5)


def test_step_api_errors() -> None:
    model = make_model()
    x = random_inputs(2, 3)
    with torch.no_grad():
        cache = model.new_cache(2, "cpu")
        with pytest.raises(ValueError, match="a frame=yes"):
            model.step_action(cache, x["actions"][:, 0])  # empty cache needs the I-token first
        model.prime(cache, x["frames"][:, :2], x["actions"][:, :1], x["tokens"][:, :1])
        with pytest.raises(ValueError, match="step_token"):
            model.step_token(cache, x["tokens"][:, 0, 0])  # the action comes first
        model.step_action(cache, x["actions"][:, 1])
        for k in range(1, K):
            model.step_token(cache, x["tokens"][:, 1, k - 1])
        with pytest.raises(ValueError, match="z\\^K goes to the next step_action"):
            model.step_token(cache, x["tokens"][:, 1, K - 1])
        with pytest.raises(ValueError, match="last_tokens=yes"):
            model.step_action(cache, x["actions"][:, 2], frames=x["frames"][:, 2])
        while cache.tokens_left >= model.tokens_per_block:
            model.step_action(
                cache, x["actions"][:, 2], frames=x["frames"][:, 2], last_tokens=x["tokens"][:, 1, 3]
            )
            for k in range(1, K):
                model.step_token(cache, x["tokens"][:, 1, k - 1])
        with pytest.raises(ValueError, match="re-prime"):
            model.step_action(
                cache, x["actions"][:, 2], frames=x["frames"][:, 2], last_tokens=x["tokens"][:, 1, 3]
            )


# ---------------------------------------------------------------------------------------- learning
def toy_batch(b: int, t: int, g: torch.Generator, vocab: int = 16, num_actions: int = 4) -> dict:
    """Deterministic dynamics: z^1_{t+1} = (z^K_t + a_t) mod V, z^{k+1} = (3 z^k + 1) mod V."""
    actions = torch.randint(0, num_actions, (b, t), generator=g)
    tokens = torch.zeros(b, t - 1, K, dtype=torch.long)
    prev = torch.randint(0, vocab, (b,), generator=g)  # the first z^1 is unpredictable (1/28 of targets)
    for i in range(t - 1):
        z = (prev + actions[:, i]) % vocab
        for k in range(K):
            tokens[:, i, k] = z
            z = (3 * z + 1) % vocab
        prev = tokens[:, i, -1]
    return dict(
        frames=None, actions=actions, rewards=(actions == 1).float(), terminated=torch.zeros(b, t, dtype=torch.bool),
        mask=torch.ones(b, t, dtype=torch.bool), tokens=tokens,
    )  # fmt: skip


def test_learns_deterministic_token_dynamics() -> None:
    """Transformer + heads learn the toy next-token rule (frames play no role: I-tokens off for speed)."""
    torch.manual_seed(0)
    model = WorldModel(tiny_config(vocab_size=16, num_actions=4, use_i_tokens=False))
    opt = torch.optim.AdamW(model.parameters(), lr=3e-3, weight_decay=0.0)
    g = torch.Generator().manual_seed(1)
    for _ in range(250):
        losses = model.compute_loss(**toy_batch(32, 8, g))
        opt.zero_grad()
        losses.total.backward()
        opt.step()
    model.eval()
    with torch.no_grad():
        metrics = model.compute_loss(**toy_batch(64, 8, g)).metrics
    assert metrics["latent_accuracy"] > 0.9, metrics
    assert metrics["reward_mae"] < 0.1, metrics


def test_i_tokens_carry_frame_information() -> None:
    """With I-tokens, termination and reward of a frame are learned from its pixels alone.

    The flag is drawn as a spatial pattern (left or right half bright): GroupNorm in the CNN would
    erase the difference between two uniformly coloured frames.
    """
    torch.manual_seed(0)
    model = WorldModel(tiny_config(vocab_size=16, num_actions=4))
    opt = torch.optim.AdamW(model.parameters(), lr=3e-3, weight_decay=0.0)
    g = torch.Generator().manual_seed(0)
    left = torch.zeros(3, 64, 64)
    left[:, :, :32] = 1.0

    def batch(b: int = 8, t: int = 4) -> dict:
        flag = torch.rand(b, t, generator=g) < 0.5
        f = flag[..., None, None, None].float()
        return dict(
            frames=0.2 + 0.6 * (f * left + (1 - f) * left.flip(-1)),
            actions=torch.randint(0, 4, (b, t), generator=g), rewards=2.0 * flag, terminated=flag,
            mask=torch.ones(b, t, dtype=torch.bool), tokens=torch.randint(0, 16, (b, t - 1, K), generator=g),
        )  # fmt: skip

    for _ in range(100):
        losses = model.compute_loss(**batch())
        opt.zero_grad()
        losses.total.backward()
        opt.step()
    model.eval()
    with torch.no_grad():
        metrics = model.compute_loss(**batch(16)).metrics
    assert metrics["end_accuracy"] > 0.9, metrics
    assert metrics["reward_mae"] < 0.3, metrics
