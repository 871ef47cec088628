"""Suite-wide test settings."""

import os

import torch

# One intra-op thread for the whole suite: small-batch CNN and transformer tests ran 10-80x slower with two
# OpenMP threads on a busy 2-core machine (spinning). Set DELTASIM_TEST_THREADS to change it.
torch.set_num_threads(int(os.environ.get("DELTASIM_TEST_THREADS", "1")))


import pytest  # noqa: E402


@pytest.fixture(autouse=True)
def _keep_suite_threads():
    """Commands run in-process (`cli.main`, the stages) pick their own thread count; restore the suite's."""
    threads = torch.get_num_threads()
    yield
    torch.set_num_threads(threads)


@pytest.fixture(scope="session")
def crafter_store(tmp_path_factory):
    """A small real Crafter store (random policy, short episodes) with train and test splits."""
    from deltasim.data.collector import Collector
    from deltasim.data.policies import RandomPolicy
    from deltasim.data.store import EpisodeStore
    from deltasim.envs import make_real_vector_env

    root = tmp_path_factory.mktemp("crafter") / "store"
    store = EpisodeStore.create(root, env_id="crafter")
    for split, seed, steps in (("train", 0, 240), ("test", 1, 80)):
        env = make_real_vector_env("crafter", 2, seed=seed, length=60)
        Collector(env, store, split=split).collect(RandomPolicy(17, seed=seed), num_steps=steps, progress=False)
        env.close()
    return root


@pytest.fixture(scope="session")
def tiny_ckpt(crafter_store, tmp_path_factory):
    """A real tiny-preset checkpoint (a few updates) with a start bank, written to disk."""
    from deltasim.training.world_model_stage import WorldModelStageConfig, train_world_model

    out = tmp_path_factory.mktemp("ckpt") / "tiny.safetensors"
    stage = WorldModelStageConfig(data=crafter_store, out=out, preset="tiny", device="cpu", tokenizer_steps=3,
                                  world_model_steps=3, eval_every=100, eval_batches=1, progress=False)
    return train_world_model(stage)
