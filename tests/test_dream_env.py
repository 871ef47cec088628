"""The dream as a Gymnasium vector env, on a real tiny checkpoint trained from real Crafter data."""

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env
from gymnasium.vector import AutoresetMode

import deltasim  # noqa: F401  (registers the dream envs)
from deltasim.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from deltasim.dream import registration
from deltasim.dream.dream_env import DreamVectorEnv
from deltasim.dream.imagination import BatchedImagination
from deltasim.dream.registration import load_components
from deltasim.dream.starts import StartContexts
from deltasim.models.build import build_components


def _vec(ckpt, n=4, **kw) -> DreamVectorEnv:
    return gym.make_vec("DeltaIris-Crafter-v0", num_envs=n, ckpt=ckpt, device="cpu", **kw)


def test_gym_make_passes_env_checker(tiny_ckpt):
    env = gym.make("DeltaIris-Crafter-v0", ckpt=tiny_ckpt, device="cpu")
    check_env(env.unwrapped)
    check_env(env)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (64, 64, 3) and obs.dtype == np.uint8
    obs, reward, terminated, truncated, _ = env.step(3)
    assert isinstance(reward, float) and isinstance(terminated, bool) and isinstance(truncated, bool)
    assert env.render().shape == (64, 64, 3)


def test_make_vec_is_one_batched_env(tiny_ckpt):
    env = _vec(tiny_ckpt, n=5)
    assert isinstance(env, DreamVectorEnv) and env.num_envs == 5
    obs, info = env.reset(seed=1)
    assert obs.shape == (5, 64, 64, 3) and obs.dtype == np.uint8
    assert info["episode_step"].shape == (5,)
    grid = env.render()
    assert grid.ndim == 3 and grid.shape[0] >= 128 and grid.shape[1] >= 128


def _bank_last_frames(ckpt_path) -> np.ndarray:
    bank = StartContexts.from_tensors(load_checkpoint(ckpt_path).tensors)
    return bank.frames[:, -1].numpy()


def _is_bank_frame(frame: np.ndarray, bank_frames: np.ndarray) -> bool:
    return bool((bank_frames == frame[None]).all(axis=(1, 2, 3)).any())


def test_next_step_autoreset_resets_only_finished_rows(tiny_ckpt):
    env = _vec(tiny_ckpt, n=6, horizon=3)
    assert env.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    bank = _bank_last_frames(tiny_ckpt)
    env.reset(seed=2)
    finished_before = np.zeros(6, dtype=bool)
    saw_reset = False
    for _ in range(12):
        obs, rewards, terminated, truncated, info = env.step(np.arange(6) % 17)
        steps = info["episode_step"]
        # rows that finished on the previous call restart now: step 0, reward 0, no flags, a bank frame
        assert np.all(steps[finished_before] == 0)
        assert np.all(rewards[finished_before] == 0) and not np.any(terminated[finished_before])
        assert not np.any(truncated[finished_before])
        for row in np.flatnonzero(finished_before):
            assert _is_bank_frame(obs[row], bank)
            saw_reset = True
        assert np.all(steps[~finished_before] >= 1)  # the others kept going
        assert np.all(truncated == (steps >= 3))
        finished_before = terminated | truncated
    assert saw_reset


def test_same_step_autoreset_gives_final_obs(tiny_ckpt):
    env = _vec(tiny_ckpt, n=6, horizon=2, autoreset_mode=AutoresetMode.SAME_STEP)
    assert env.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    bank = _bank_last_frames(tiny_ckpt)
    env.reset(seed=3)
    first_done = None
    for step in range(2):
        obs, _, terminated, truncated, info = env.step(np.full(6, step, dtype=np.int64))
        done = terminated | truncated
        if step == 1:
            assert done[~first_done].all()  # horizon 2 truncates every row still in its first episode
        if done.any():
            assert np.array_equal(info["_final_obs"], done) and info["final_obs"].shape == (6, 64, 64, 3)
            assert np.all(info["final_info"]["episode_step"][done] == step + 1 - (0 if step == 0 else
                                                                                  first_done[done]))
        assert np.all(info["episode_step"][done] == 0) and np.all(info["episode_step"][~done] >= 1)
        for row in np.flatnonzero(done):
            assert _is_bank_frame(obs[row], bank)  # the reset observation already, in the same step
        first_done = done if first_done is None else first_done


def test_disabled_autoreset_dreams_on_until_a_partial_reset(tiny_ckpt):
    env = _vec(tiny_ckpt, n=4, horizon=2, autoreset_mode=AutoresetMode.DISABLED)
    assert env.metadata["autoreset_mode"] == AutoresetMode.DISABLED
    bank = _bank_last_frames(tiny_ckpt)
    env.reset(seed=4)
    for step in range(1, 5):
        obs, _, _, truncated, info = env.step(np.full(4, 3, dtype=np.int64))
        assert np.all(info["episode_step"] == step)  # nobody restarted, ended or not
        assert np.all(truncated == (step >= 2)) and "final_obs" not in info
    mask = np.array([True, False, True, False])
    obs_before = obs
    obs, info = env.reset(options={"reset_mask": mask})
    assert np.all(info["episode_step"] == np.where(mask, 0, 4))
    assert all(_is_bank_frame(obs[row], bank) for row in (0, 2))
    assert np.array_equal(obs[~mask], obs_before[~mask])  # the other rows are untouched


def test_seeding_reproduces_rollouts(tiny_ckpt):
    def rollout(seed):
        env = _vec(tiny_ckpt, n=3)
        frames = [env.reset(seed=seed)[0]]
        rng = np.random.default_rng(0)
        for _ in range(6):
            frames.append(env.step(rng.integers(0, 17, size=3))[0])
        return np.stack(frames)

    a, b, c = rollout(7), rollout(7), rollout(8)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)


def test_tensor_mode_stays_on_device(tiny_ckpt):
    env = _vec(tiny_ckpt, n=2, tensor_mode=True)
    obs, _ = env.reset(seed=0)
    obs, rewards, terminated, truncated, _ = env.step(torch.tensor([1, 2]))
    assert isinstance(obs, torch.Tensor) and obs.dtype == torch.uint8 and obs.shape == (2, 64, 64, 3)
    assert rewards.dtype == torch.float32 and terminated.dtype == torch.bool and truncated.dtype == torch.bool


def _recomputed_action_hidden(imag: BatchedImagination, row: int) -> torch.Tensor:
    """Uncached: a full causal pass over the row's cached blocks; hidden at its last action position."""
    wm, tpb = imag.world_model, imag.tpb
    length = int(imag.cache.host_lengths[row])
    assert length % tpb == tpb - 1  # between steps a row's cache stops just before its last z^K
    m = (length + 1) // tpb
    iembs, actions, tokens = imag.history.last(np.array([row]), m)
    hidden = wm.forward_embeddings(wm._blocks(iembs, actions, tokens))  # no cache
    return hidden[0, (m - 1) * tpb + imag.world_model.action_offset]


@pytest.mark.parametrize("use_i_tokens", [True, False])
def test_cached_imagination_equals_uncached_recomputation(tiny_ckpt, use_i_tokens):
    ckpt = load_checkpoint(tiny_ckpt)
    if use_i_tokens:
        components = load_components(ckpt, "cpu")
    else:  # the ablation: a fresh world model without I-tokens beside the trained tokenizer
        ckpt.config.world_model.use_i_tokens = False
        torch.manual_seed(0)
        components = build_components(ckpt.config)
        ckpt.load_into("tokenizer", components.tokenizer)
    imag = BatchedImagination(components.tokenizer, components.world_model, 4, torch.device("cpu"))
    bank = StartContexts.from_tensors(ckpt.tensors)
    gen = torch.Generator().manual_seed(0)
    imag.start_rows(np.arange(4), bank.select([0, 1, 2, 3]))
    max_blocks = components.world_model.config.transformer.max_blocks
    for step in range(3 * max_blocks):  # far past the context: sliding re-primes and staggered restarts
        if step % 5 == 2:
            imag.start_rows(np.array([step % 4]), bank.select([step % len(bank)]))
        with torch.no_grad():
            imag.step(torch.randint(0, 17, (4,), generator=gen), gen)
            for row in range(4):
                expected = _recomputed_action_hidden(imag, row)
                assert torch.allclose(imag.last_action_hidden[row], expected, atol=1e-4), (step, row)
    assert imag.reprimes > 0
    assert len(set(imag.cache.host_lengths.tolist())) > 1  # rows really had different lengths


def test_sliding_window_keeps_stepping(tiny_ckpt):
    # DISABLED autoreset: an imagined termination must not restart a row (and its cache) before it slides
    env = _vec(tiny_ckpt, n=2, horizon=10_000, autoreset_mode=AutoresetMode.DISABLED)
    env.reset(seed=0)
    max_blocks = env.dream.world_model.config.transformer.max_blocks
    for _ in range(4 * max_blocks):
        obs, *_ = env.step(np.array([5, 6]))
    assert env.dream.reprimes > 0
    assert int(env.dream.cache.host_lengths.max()) <= env.dream.cache.max_tokens


def test_store_starts(tiny_ckpt, crafter_store):
    env = _vec(tiny_ckpt, n=3, store=crafter_store)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (3, 64, 64, 3)
    env.step(np.zeros(3, dtype=np.int64))


def test_bad_actions(tiny_ckpt):
    env = _vec(tiny_ckpt, n=2)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(2, dtype=np.int64))
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(2,\)"):
        env.step(np.zeros(3, dtype=np.int64))
    with pytest.raises(TypeError, match="integers"):
        env.step(np.zeros(2, dtype=np.float32))
    with pytest.raises(ValueError, match=r"\[0, 17\)"):
        env.step(np.array([0, 17]))
    single = gym.make("DeltaIris-Crafter-v0", ckpt=tiny_ckpt)
    single.reset(seed=0)
    with pytest.raises(TypeError, match="action must be an int"):
        single.unwrapped.step(1.5)


def test_bad_checkpoints(tiny_ckpt, tmp_path, monkeypatch):
    with pytest.raises(CheckpointError, match="not found"):
        gym.make("DeltaIris-Crafter-v0", ckpt=tmp_path / "missing.safetensors")
    junk = tmp_path / "junk.safetensors"
    junk.write_bytes(b"garbage" * 10)
    with pytest.raises(CheckpointError, match="junk.safetensors"):
        gym.make_vec("DeltaIris-Crafter-v0", num_envs=2, ckpt=junk)
    ckpt = load_checkpoint(tiny_ckpt)
    ckpt.config.env_id = "atari:Breakout"
    components = load_components(ckpt, "cpu")
    other = save_checkpoint(tmp_path / "atari.safetensors", ckpt.config, components.modules())
    with pytest.raises(CheckpointError, match="trained for env 'atari:Breakout'"):
        gym.make("DeltaIris-Crafter-v0", ckpt=other)
    monkeypatch.setitem(registration.DEFAULT_CHECKPOINTS, "crafter", tmp_path / "no-default.safetensors")
    with pytest.raises(CheckpointError, match="no ckpt given"):
        gym.make("DeltaIris-Crafter-v0")
    nobank = save_checkpoint(tmp_path / "nobank.safetensors", load_checkpoint(tiny_ckpt).config,
                             load_components(load_checkpoint(tiny_ckpt), "cpu").modules())
    with pytest.raises(CheckpointError, match="no start bank"):
        gym.make("DeltaIris-Crafter-v0", ckpt=nobank)


@pytest.mark.parametrize("algo", ["PPO", "DQN"])
def test_sb3_agents_learn_in_the_dream(tiny_ckpt, algo):
    import stable_baselines3 as sb3

    from deltasim.sb3 import SB3VecEnv

    venv = SB3VecEnv(_vec(tiny_ckpt, n=2, horizon=20))
    kwargs = {"policy_kwargs": {"features_extractor_kwargs": {"features_dim": 32}}, "device": "cpu", "seed": 0}
    if algo == "PPO":
        model = sb3.PPO("CnnPolicy", venv, n_steps=32, batch_size=32, n_epochs=1, **kwargs)
    else:
        model = sb3.DQN("CnnPolicy", venv, buffer_size=500, learning_starts=32, train_freq=4, **kwargs)
    before = [p.detach().clone() for p in model.policy.parameters()]
    model.learn(total_timesteps=160)
    after = list(model.policy.parameters())
    assert any(not torch.equal(a, b) for a, b in zip(before, after, strict=True))
    assert model.num_timesteps >= 160
