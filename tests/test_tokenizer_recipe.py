"""The CPU tokenizer recipe beyond the paper: U-Net decoder, frame difference, unit-scale inputs,
batch-standardised codes, data-initialised codebook, learning-rate warm-up, and event-weighted head losses."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from deltasim.checkpoint import load_checkpoint, save_checkpoint
from deltasim.config import DeltaIrisConfig, OptimConfig, TokenizerConfig, make_config
from deltasim.config.presets import CPU_TOKENIZER_RECIPE
from deltasim.models.build import build_components
from deltasim.models.conv import FrameEncoder
from deltasim.models.quantizer import Quantizer
from deltasim.models.skip_decoder import SkipFrameDecoder
from deltasim.models.tokenizer import DeltaTokenizer
from deltasim.training.component_trainer import TokenizerTrainer

RECIPE = CPU_TOKENIZER_RECIPE


PAPER = {name: getattr(TokenizerConfig(), name) for name in RECIPE}


def tiny(**overrides) -> DeltaIrisConfig:
    """The tiny preset with the paper's tokenizer choices, then `overrides`."""
    config = make_config("tiny")
    config.tokenizer = dataclasses.replace(config.tokenizer, **{**PAPER, **overrides})
    return config


def transitions(n: int, seed: int = 0):
    gen = torch.Generator().manual_seed(seed)
    return torch.rand(n, 3, 64, 64, generator=gen), torch.randint(17, (n,), generator=gen), \
        torch.rand(n, 3, 64, 64, generator=gen)


def test_pyramid_gives_the_forward_latent_and_one_map_per_stage() -> None:
    torch.manual_seed(0)
    config = make_config("tiny").tokenizer.frame_cnn
    cnn = FrameEncoder(3, 5, config).eval()
    x = torch.rand(2, 3, 64, 64)
    latent, features = cnn.pyramid(x)
    torch.testing.assert_close(latent, cnn(x))
    sides = [64 // 2 ** sum(config.downsample[:i]) for i in range(len(config.multipliers))]
    assert [tuple(f.shape[1:]) for f in features] == [(w, s, s) for w, s in zip(cnn.stage_widths, sides, strict=True)]


def test_unet_decoder_shapes_and_it_uses_the_previous_frame_at_full_resolution() -> None:
    torch.manual_seed(0)
    tokenizer = DeltaTokenizer(tiny(**RECIPE).tokenizer).eval()
    assert isinstance(tokenizer.decoder, SkipFrameDecoder)
    prev, action, nxt = transitions(3)
    enc = tokenizer.encode(prev, action, nxt)
    out = tokenizer.decode(prev, action, enc.q)
    assert out.shape == (3, 3, 64, 64)
    # One changed pixel of the previous frame reaches the output through the 64x64 skip, not only via 8x8.
    poked = prev.clone()
    poked[:, :, 10, 10] += 1.0
    diff = (tokenizer.decode(poked, action, enc.q) - out).abs().sum(dim=1)  # (N, 64, 64)
    assert diff[:, 8:13, 8:13].mean() > 10 * diff[:, 40:, 40:].mean()


def test_paper_decoder_is_the_default_and_unchanged() -> None:
    config = make_config("paper").tokenizer
    assert config.decoder == "paper" and not config.encoder_sees_difference and not config.standardize_codes
    assert make_config("cpu").tokenizer.decoder == make_config("tiny").tokenizer.decoder == "unet"
    tokenizer = DeltaTokenizer(tiny().tokenizer)
    assert not isinstance(tokenizer.decoder, SkipFrameDecoder)
    assert tokenizer.encoder.net[0].in_channels == 7  # prev, action plane, next
    assert tokenizer.quantizer.standardize is None
    names = {name for name, _ in tokenizer.named_parameters()}
    assert not any(name.startswith("decoder.stages") for name in names)


def test_unet_needs_matching_downsampling_and_unknown_decoder_fails() -> None:
    config = tiny(decoder="unet").tokenizer
    config.frame_cnn = dataclasses.replace(config.frame_cnn, downsample=(1, 1, 1, 0, 0))
    with pytest.raises(ValueError, match="frame_cnn.downsample == encoder.downsample"):
        DeltaTokenizer(config)
    with pytest.raises(ValueError, match="unknown decoder"):
        DeltaTokenizer(tiny(decoder="skip").tokenizer)


def test_unit_scale_inputs_reach_the_decoder_at_unit_scale() -> None:
    torch.manual_seed(0)
    prev, action, nxt = transitions(8)
    plain = DeltaTokenizer(tiny().tokenizer).encode(prev, action, nxt).q
    scaled = DeltaTokenizer(tiny(unit_scale_inputs=True).tokenizer).encode(prev, action, nxt).q
    assert plain.std() < 0.1 and 0.5 < scaled.std() < 2.0


def test_recipe_checkpoint_round_trip(tmp_path) -> None:
    torch.manual_seed(0)
    config = tiny(**RECIPE)
    components = build_components(config)
    tokenizer = components.tokenizer
    tokenizer.train()
    prev, action, nxt = transitions(6)
    tokenizer.encode(prev, action, nxt)  # moves the batch-norm statistics and initialises the codebook
    tokenizer.eval()
    path = save_checkpoint(tmp_path / "recipe.safetensors", config, components.modules())
    loaded = load_checkpoint(path)
    assert loaded.config.tokenizer.decoder == "unet"
    again = build_components(loaded.config).tokenizer.eval()
    loaded.load_into("tokenizer", again)
    enc = tokenizer.encode(prev, action, nxt)
    torch.testing.assert_close(again.encode(prev, action, nxt).ids, enc.ids)
    torch.testing.assert_close(again.decode(prev, action, enc.q), tokenizer.decode(prev, action, enc.q))


def test_config_json_without_the_new_fields_builds_the_paper_tokenizer() -> None:
    """Checkpoints written before these fields existed carry no such keys: they load as before."""
    import json

    data = json.loads(make_config("tiny").to_json())
    for key in ("decoder", "encoder_sees_difference", "unit_scale_inputs", "standardize_codes",
                "codebook_data_init"):
        del data["tokenizer"][key]
    for key in ("reward_event_weight", "end_event_weight"):
        del data["world_model"][key]
    del data["tokenizer_optim"]["warmup_steps"]
    config = DeltaIrisConfig.from_json(json.dumps(data))
    assert config.tokenizer.decoder == "paper" and config.world_model.reward_event_weight == 1.0
    assert not isinstance(build_components(config).tokenizer.decoder, SkipFrameDecoder)


def test_standardized_codes_keep_their_spread_when_inputs_barely_differ() -> None:
    torch.manual_seed(0)
    x = torch.randn(1, 32) + 0.01 * torch.randn(256, 32)  # nearly identical token vectors
    plain, standardized = Quantizer(32, 8, 64), Quantizer(32, 8, 64, standardize=True)
    plain.train(), standardized.train()
    with torch.no_grad():
        spread_plain = plain(x).z.std(dim=0).mean()
    spread_std = standardized(x).z.std(dim=0).mean()
    assert spread_std > 10 * spread_plain
    assert len(torch.unique(standardized(x).ids)) > 8
    # Look-ups without gradient (burn-in, the dream) use the running statistics and move nothing.
    running = standardized.standardize.running_mean.clone()
    with torch.no_grad():
        alone = standardized(x[:1]).ids
        in_batch = standardized(x).ids[:1]
    torch.testing.assert_close(standardized.standardize.running_mean, running)
    torch.testing.assert_close(alone, in_batch)


def test_data_init_sets_every_code_to_a_batch_vector_at_the_first_update() -> None:
    torch.manual_seed(0)
    quantizer = Quantizer(8, 8, 32, data_init=True)
    quantizer.train()
    x = torch.randn(5, 8)
    z = quantizer(x).z.detach()  # (5, 8) normalised
    similarity = quantizer.codebook @ z.t()  # (32, 5)
    assert similarity.max(dim=1).values.min() > 0.99  # each code sits next to one of the batch vectors
    before = quantizer.codebook.clone()
    quantizer(torch.randn(5, 8))  # later updates are plain EMA steps, not re-initialisations
    assert (quantizer.codebook - before).abs().max() < 0.2


def test_learning_rate_warms_up_linearly() -> None:
    tokenizer = DeltaTokenizer(tiny().tokenizer)
    trainer = TokenizerTrainer(tokenizer, OptimConfig(lr=1e-3, warmup_steps=4), torch.device("cpu"), False)
    rates = []
    for step in range(6):
        trainer.steps = step
        rates.append(trainer.learning_rate())
    assert rates == pytest.approx([2.5e-4, 5e-4, 7.5e-4, 1e-3, 1e-3, 1e-3])
    assert TokenizerTrainer(tokenizer, OptimConfig(lr=1e-3), torch.device("cpu"), False).learning_rate() == 1e-3


def test_event_weights_rebalance_the_reward_and_end_losses() -> None:
    torch.manual_seed(0)
    config = make_config("tiny")
    wm = build_components(config).world_model.eval()
    b, t, k = 2, 6, config.world_model.tokens_per_frame
    frames = torch.rand(b, t, 3, 64, 64)
    actions = torch.randint(17, (b, t))
    rewards = torch.zeros(b, t)
    rewards[0, 2] = 1.0
    ends = torch.zeros(b, t, dtype=torch.bool)
    ends[1, -1] = True
    mask = torch.ones(b, t, dtype=torch.bool)
    tokens = torch.randint(config.world_model.vocab_size, (b, t - 1, k))
    with torch.no_grad():
        plain = wm.compute_loss(frames, actions, rewards, ends, mask, tokens)
        wm.config.reward_event_weight = wm.config.end_event_weight = 5.0
        weighted = wm.compute_loss(frames, actions, rewards, ends, mask, tokens)
    # Weighted means: (sum_other + 5 * event) / (n - 1 + 5); the untrained heads find the events no easier.
    assert weighted.metrics["reward_ce"] != pytest.approx(float(plain.metrics["reward_ce"]))
    assert weighted.metrics["end_ce"] != pytest.approx(float(plain.metrics["end_ce"]))
    torch.testing.assert_close(weighted.latents, plain.latents)


def block_episode(rng: np.random.Generator, length: int = 40):
    """A flat-coloured frame in which, at every step, one of four 16x16 blocks (picked at random, not by the
    action) takes a random colour: the previous frame and the action cannot tell which, the tokens can."""
    from deltasim.data.episode import Episode

    frames = np.zeros((length, 64, 64, 3), np.uint8)
    frames[0] = rng.integers(0, 256, size=3)
    for t in range(1, length):
        frames[t] = frames[t - 1]
        quadrant = rng.integers(4)
        y, x = 32 * (quadrant // 2) + 8, 32 * (quadrant % 2) + 8
        frames[t, y:y + 16, x:x + 16] = rng.integers(0, 256, size=3)
    return Episode.from_arrays(frames, rng.integers(0, 17, size=length), np.zeros(length))


def test_recipe_tokens_learn_to_carry_the_stochastic_delta(tmp_path) -> None:
    """On a store whose every change is random, the recipe's tokens carry it within ~100 updates: decoding
    with the true tokens beats decoding with tokens shuffled across the batch, on held-out episodes.
    (Beating copy-the-previous-frame on Crafter takes ~1000 updates of the `cpu` preset: measured by the
    world-model stage's held-out evaluation and `benchmarks/tokenizer_recipe.py`, too slow for the suite.)"""
    from deltasim.data.sampler import SegmentSampler
    from deltasim.data.store import EpisodeStore
    from deltasim.training.evaluation import heldout_batches, tokenizer_metrics

    rng = np.random.default_rng(0)
    store = EpisodeStore.create(tmp_path / "blocks", env_id="crafter")
    for split, count in (("train", 6), ("test", 2)):
        for _ in range(count):
            store.put(block_episode(rng), split=split)
    torch.manual_seed(0)
    config = make_config("tiny")
    tokenizer = build_components(config).tokenizer
    trainer = TokenizerTrainer(tokenizer, OptimConfig(lr=2e-3, warmup_steps=10), torch.device("cpu"), False)
    sampler = SegmentSampler(store, "train", alpha=0.0, seed=0)
    heldout = heldout_batches(SegmentSampler(store, "test", alpha=0.0, seed=1), 2, 8, 8, torch.device("cpu"))
    before = tokenizer_metrics(tokenizer, heldout)
    for _ in range(130):
        trainer.train_step(sampler.sample("tokenizer", 4, 6))
    after = tokenizer_metrics(tokenizer, heldout)
    assert after["l2"] < before["l2"] / 2, (before["l2"], after["l2"])
    assert after["l2_shuffled_tokens"] > 1.03 * after["l2"], after
