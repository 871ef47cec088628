"""The decoded-frame cache holds what the dream would show (open-loop decodings of the true tokens, restarted
from the real frame every `chain` frames), and the world-model trainer feeds it to the chosen rows only."""

from __future__ import annotations

import pytest
import torch

from deltasim.config import make_config
from deltasim.data.sampler import SegmentSampler
from deltasim.data.store import EpisodeStore
from deltasim.models.build import build_components
from deltasim.training.component_trainer import WorldModelTrainer
from deltasim.training.decoded_frame_cache import DecodedFrameCache
from deltasim.training.token_cache import TokenCache


@pytest.fixture(scope="module")
def parts(crafter_store):
    torch.manual_seed(0)
    store = EpisodeStore.open(crafter_store)
    config = make_config("tiny")
    components = build_components(config)
    tokens = TokenCache(components.tokenizer.eval(), store, "cpu", chunk=5)
    return store, config, components, tokens


def test_frames_are_chained_decodings_restarting_from_real_frames(parts) -> None:
    store, _, components, tokens = parts
    cache = DecodedFrameCache(tokens, chain=4, chunk=1)  # one chain at a time: the same kernels as by hand below
    episode = store.ids("train")[0]
    length = store.info(episode).length
    frames = cache.episode_frames(episode)
    data = store.read(episode, 0, length)
    real = torch.from_numpy(data["frames"]).permute(0, 3, 1, 2)  # (L, 3, 64, 64) uint8
    assert frames.shape == real.shape and frames.dtype == torch.uint8
    assert torch.equal(frames[::4], real[::4])  # every chain starts on the real frame
    ids, actions = tokens.episode_tokens(episode), torch.from_numpy(data["actions"]).long()
    with torch.no_grad():  # the chain from frame 4 by hand: 5 from real 4, 6 from decoded 5, 7 from decoded 6
        prev = real[4:5].float() / 255.0
        for t in (5, 6, 7):
            prev = components.tokenizer.decode_ids(prev, actions[t - 1:t], ids[t - 1:t], clamp=True)
            assert torch.equal(frames[t], (prev[0] * 255.0).round().to(torch.uint8))
    assert not torch.equal(frames[5:8], real[5:8])  # an untrained decoder does not reproduce them
    assert cache.episode_frames(episode) is frames and len(cache) == 1  # decoded once
    # chains decoded in batches (a chunk that does not divide the episode's chains) give the same frames up to
    # float summation order, which may move a pixel of this untrained decoder by a few grey levels
    batched = DecodedFrameCache(tokens, chain=4, chunk=3).episode_frames(episode)
    assert torch.equal(batched[::4], real[::4])
    assert float((batched.float() - frames.float()).abs().mean()) < 0.5
    with pytest.raises(ValueError, match="chain"):
        DecodedFrameCache(tokens, chain=0)


def test_trainer_replaces_only_the_first_rows_and_only_in_training(parts) -> None:
    store, config, components, tokens = parts
    cache = DecodedFrameCache(tokens, chain=3)
    sampler = SegmentSampler(store, "train", alpha=0.0, seed=1)
    batch = sampler.sample("world_model", 4, config.world_model_optim.seq_len)
    decoded = cache.batch_frames(batch)
    assert torch.equal(decoded[~batch.mask], torch.zeros_like(decoded[~batch.mask]))  # padding stays zero
    wm = components.world_model
    wm.config.decoded_frames_fraction = 0.5
    trainer = WorldModelTrainer(wm, components.tokenizer, config.world_model_optim, torch.device("cpu"), False)
    trainer.token_cache, trainer.decoded_frames = tokens, cache
    seen = []
    original = wm.compute_loss

    def spy(frames, *args):
        seen.append(frames.clone())
        return original(frames, *args)

    wm.compute_loss = spy
    try:
        trainer.train_step(batch)
        trainer.eval_losses(batch)
    finally:
        del wm.compute_loss
        wm.config.decoded_frames_fraction = 0.0
    real = batch.float_frames()
    assert torch.equal(seen[0][:2], decoded[:2].float() / 255.0)  # round(0.5 * 4) rows decoded
    assert torch.equal(seen[0][2:], real[2:])
    assert torch.equal(seen[1], real)  # held-out evaluation sees the real frames
    wm.config.decoded_frames_fraction = 1.5
    with pytest.raises(ValueError, match="decoded_frames_fraction"):
        WorldModelTrainer(wm, components.tokenizer, config.world_model_optim, torch.device("cpu"), False)
    wm.config.decoded_frames_fraction = 0.0
