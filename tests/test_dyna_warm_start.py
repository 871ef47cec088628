"""A Dyna run warm-started from a checkpoint and seeded with another store's episodes (`--init-from`,
`--init-store`): weights loaded, the store copied once, epoch 1 a regular epoch, the frozen tokenizer's token
cache used; and the errors of bad warm-start input."""

from __future__ import annotations

import json

import pytest
import torch

from deltasim.checkpoint import load_checkpoint, read_json_header
from deltasim.data.store import EpisodeStore
from deltasim.training.dyna import DynaLoop, TrainAgentConfig
from deltasim.training.warm_start import SEEDED_MARKER, seed_store, seeded_frames


@pytest.fixture(scope="module")
def source_run(tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("warm") / "source"
    options = TrainAgentConfig(run_dir=run_dir, preset="tiny", device="cpu", progress=False, epochs=1)
    DynaLoop(options).run()
    return run_dir


def _component(ckpt, name: str) -> dict[str, torch.Tensor]:
    return ckpt.state_dict(name)


def test_warm_started_loop(source_run, tmp_path):
    source_ckpt = load_checkpoint(source_run / "latest.safetensors")
    source_store = EpisodeStore.open(source_run / "store")
    options = TrainAgentConfig(
        run_dir=tmp_path / "warm",
        device="cpu",
        progress=False,
        epochs=1,
        init_from=source_run / "latest.safetensors",
        init_store=source_run / "store",
        collect_steps=40,
        tokenizer_steps=0,
        world_model_steps=3,
        agent_updates=0,
    )
    loop = DynaLoop(options)
    assert loop.config.preset == "tiny"  # the checkpoint's config, no preset given
    loop.run()
    store = EpisodeStore.open(tmp_path / "warm" / "store")
    seeded = source_store.num_frames("train")
    assert seeded_frames(store) == seeded
    assert store.num_episodes("train") >= source_store.num_episodes("train")
    # epoch 1 of a warm start collects the per-epoch budget on top of the copied episodes
    assert store.num_frames("train") == seeded + 40
    ckpt = load_checkpoint(tmp_path / "warm" / "latest.safetensors")
    for name in ("tokenizer", "actor_critic"):  # loaded, then not updated (0 updates)
        ours, theirs = _component(ckpt, name), _component(source_ckpt, name)
        assert all(torch.equal(ours[k], theirs[k]) for k in theirs), name
    wm_ours, wm_theirs = _component(ckpt, "world_model"), _component(source_ckpt, "world_model")
    assert any(not torch.equal(wm_ours[k], wm_theirs[k]) for k in wm_theirs)  # 3 updates moved it
    assert ckpt.provenance["world_model_steps"] == 3 and ckpt.provenance["tokenizer_steps"] == 0
    # the tokenizer is frozen, so the world model trained on cached tokens, and epoch 1 counted its samples
    assert loop.wm_trainer.token_cache is not None and len(loop.wm_trainer.token_cache) > 0
    meta = read_json_header(tmp_path / "warm" / "train_state.safetensors")["__metadata__"]
    extra = json.loads(meta["state"])["extra"]
    wm = loop.config.world_model_optim
    assert sum(int(n) for n in extra["sampler"]["counts"]["world_model"].values()) == 3 * wm.batch_size


def test_seed_store_once_and_redo_after_a_partial_copy(source_run, tmp_path):
    source = source_run / "store"
    n_src = EpisodeStore.open(source).num_episodes("train")
    store = EpisodeStore.create(tmp_path / "dst", env_id="crafter", num_actions=17)
    assert seed_store(store, source, progress=False) == n_src
    assert seed_store(store, source, progress=False) == 0  # already seeded
    assert store.num_episodes("train") == n_src
    (store.root / SEEDED_MARKER).unlink()  # as if killed before the copy finished
    assert seed_store(store, source, progress=False) == n_src
    assert store.num_episodes("train") == n_src  # cleared and copied again, not doubled
    other = EpisodeStore.create(tmp_path / "other", env_id="crafter", num_actions=17)
    with pytest.raises(ValueError, match="seeded from"):
        seed_store(store, other.root, progress=False)
    with pytest.raises(ValueError, match="itself"):
        seed_store(other, other.root, progress=False)
    atari = EpisodeStore.create(tmp_path / "atari", env_id="atari:Pong", num_actions=6)
    with pytest.raises(ValueError, match="actions"):
        seed_store(atari, source, progress=False)


def test_warm_start_bad_input(source_run, tmp_path):
    ckpt = source_run / "latest.safetensors"
    with pytest.raises(ValueError, match="drop --preset"):
        DynaLoop(TrainAgentConfig(run_dir=tmp_path / "a", preset="tiny", init_from=ckpt, progress=False))
    with pytest.raises(ValueError, match="not an episode store"):
        DynaLoop(TrainAgentConfig(run_dir=tmp_path / "b", init_from=ckpt, init_store=tmp_path, progress=False))
    with pytest.raises(Exception, match="missing.safetensors"):
        DynaLoop(TrainAgentConfig(run_dir=tmp_path / "c", init_from=tmp_path / "missing.safetensors"))


def test_the_loop_writes_the_event_prior_of_its_grown_store(source_run, crafter_store, tmp_path):
    """With event-balanced world-model batches the loop sets the readout's prior shift from its own store (as it
    is at the world-model phase, after this epoch's collection) into the checkpoint it writes."""
    from deltasim.data.event_index import EventIndex
    from deltasim.training.event_prior import event_prior_shift

    options = TrainAgentConfig(
        run_dir=tmp_path / "events", device="cpu", progress=False, epochs=1,
        init_from=source_run / "latest.safetensors", init_store=crafter_store, collect_steps=40,
        tokenizer_steps=0, world_model_steps=2, agent_updates=0, achievement_memory=True, event_fraction=0.5,
    )
    DynaLoop(options).run()
    ckpt = load_checkpoint(tmp_path / "events" / "latest.safetensors")
    wm = ckpt.config.world_model
    store = EpisodeStore.open(tmp_path / "events" / "store")
    unlocks, end = event_prior_shift(EventIndex(store), 0.5, ckpt.config.world_model_optim.seq_len, 22)
    assert len(wm.unlock_prior_shift) == 22 and max(unlocks) > 0  # the random play's unlocks are oversampled
    assert wm.unlock_prior_shift == pytest.approx(unlocks) and wm.end_prior_shift == pytest.approx(end)
