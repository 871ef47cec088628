"""`deltasim.sb3`: SB3 `VecEnv` adapter over gymnasium vector envs, on the real Crafter env and real SB3 agents.

The reference semantics are SB3's own `DummyVecEnv` over the same (identically seeded) Crafter envs:
the adapter must reproduce its observations, rewards, dones and infos whatever the autoreset mode of the
wrapped gymnasium vector env.
"""

from __future__ import annotations

import functools
import warnings

import gymnasium
import numpy as np
import pytest
import torch
from gymnasium.vector import AutoresetMode, SyncVectorEnv
from gymnasium.wrappers.vector import RecordEpisodeStatistics
from stable_baselines3 import DQN, PPO
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor

from deltasim.envs import make_real_env, make_real_vector_env, spawn_env_seeds
from deltasim.sb3 import GymnasiumVecEnvAdapter, SB3VecEnv, unbatch_info

LENGTHS = (10, 15)  # different episode lengths, so envs finish at different steps (partial resets)


def crafter_fns(lengths=LENGTHS, seed=0, wrap=None):
    """Env factories with the seeds `make_real_vector_env(..., seed=seed)` would use."""
    seeds = spawn_env_seeds(seed, len(lengths))
    fns = [
        functools.partial(make_real_env, "crafter", seed=s, length=n)
        for s, n in zip(seeds, lengths, strict=True)
    ]
    return fns if wrap is None else [lambda fn=fn: wrap(fn()) for fn in fns]


def crafter_vector(mode: AutoresetMode, lengths=LENGTHS, seed=0) -> SyncVectorEnv:
    return SyncVectorEnv(crafter_fns(lengths, seed), autoreset_mode=mode)


def test_alias_and_spaces():
    venv = SB3VecEnv(make_real_vector_env("crafter", 2, seed=0, length=15))
    assert SB3VecEnv is GymnasiumVecEnvAdapter
    assert venv.num_envs == 2
    assert venv.observation_space == gymnasium.spaces.Box(0, 255, (64, 64, 3), np.uint8)
    assert venv.action_space == gymnasium.spaces.Discrete(17)
    assert venv.autoreset_mode == AutoresetMode.SAME_STEP
    venv.close()


@pytest.mark.parametrize("mode", [AutoresetMode.SAME_STEP, AutoresetMode.NEXT_STEP, AutoresetMode.DISABLED])
def test_matches_dummy_vec_env_semantics(mode):
    reference = DummyVecEnv(crafter_fns())
    venv = GymnasiumVecEnvAdapter(crafter_vector(mode))
    ref_obs, obs = reference.reset(), venv.reset()
    assert obs.shape == (2, 64, 64, 3) and obs.dtype == np.uint8
    np.testing.assert_array_equal(obs, ref_obs)
    assert venv.reset_infos[0]["discount"] == 1.0
    rng = np.random.default_rng(0)
    done_steps: list[list[int]] = [[], []]
    for step in range(1, 32):
        actions = rng.integers(0, 17, size=2)
        ref_obs, ref_rewards, ref_dones, ref_infos = reference.step(actions)
        obs, rewards, dones, infos = venv.step(actions)
        assert rewards.shape == (2,) and rewards.dtype == np.float32
        assert dones.shape == (2,) and dones.dtype == bool
        np.testing.assert_array_equal(obs, ref_obs)
        np.testing.assert_array_equal(rewards, ref_rewards)
        np.testing.assert_array_equal(dones, ref_dones)
        for i in range(2):
            assert infos[i]["TimeLimit.truncated"] is ref_infos[i]["TimeLimit.truncated"]
            np.testing.assert_array_equal(
                infos[i]["achievements_vector"], ref_infos[i]["achievements_vector"]
            )
            assert ("terminal_observation" in infos[i]) == bool(dones[i])
            if dones[i]:
                done_steps[i].append(step)
                terminal = infos[i]["terminal_observation"]
                assert terminal.shape == (64, 64, 3) and terminal.dtype == np.uint8
                np.testing.assert_array_equal(terminal, ref_infos[i]["terminal_observation"])
                assert not np.array_equal(terminal, obs[i])  # the row already shows the new episode
                assert infos[i]["TimeLimit.truncated"] is True  # length limit reached alive
                assert venv.reset_infos[i]["discount"] == 1.0
                assert venv.reset_infos[i]["achievements_vector"].sum() == 0
    assert done_steps == [[10, 20, 30], [15, 30]]
    venv.close()


class TupleObservation(gymnasium.ObservationWrapper):
    """Crafter with a Tuple observation: (the frame, its top-left 8x8 corner as float32)."""

    def __init__(self, env: gymnasium.Env) -> None:
        super().__init__(env)
        corner = gymnasium.spaces.Box(0.0, 255.0, (8, 8, 3), np.float32)
        self.observation_space = gymnasium.spaces.Tuple((env.observation_space, corner))

    def observation(self, observation):
        return observation, observation[:8, :8].astype(np.float32)


@pytest.mark.parametrize("mode", [AutoresetMode.SAME_STEP, AutoresetMode.NEXT_STEP])
def test_tuple_observations_match_dummy_vec_env(mode):
    lengths = (4, 6)
    reference = DummyVecEnv(crafter_fns(lengths, wrap=TupleObservation))
    venv = GymnasiumVecEnvAdapter(SyncVectorEnv(crafter_fns(lengths, wrap=TupleObservation), autoreset_mode=mode))
    ref_obs, obs = reference.reset(), venv.reset()
    assert isinstance(obs, tuple) and obs[0].shape == (2, 64, 64, 3) and obs[1].shape == (2, 8, 8, 3)
    rng = np.random.default_rng(0)
    dones_seen = 0
    for _ in range(13):
        actions = rng.integers(0, 17, size=2)
        ref_obs, _, ref_dones, ref_infos = reference.step(actions)
        obs, _, dones, infos = venv.step(actions)
        np.testing.assert_array_equal(dones, ref_dones)
        for item, ref_item in zip(obs, ref_obs, strict=True):
            np.testing.assert_array_equal(item, ref_item)
        for i in np.flatnonzero(dones):
            dones_seen += 1
            terminal, ref_terminal = infos[i]["terminal_observation"], ref_infos[i]["terminal_observation"]
            assert isinstance(terminal, tuple) and terminal[1].dtype == np.float32
            for item, ref_item in zip(terminal, ref_terminal, strict=True):
                np.testing.assert_array_equal(item, ref_item)
    assert dones_seen == 5  # env 0 at steps 4, 8, 12 and env 1 at 6, 12: partial resets both ways
    venv.close()


def test_same_step_terminal_observation_is_the_real_final_obs():
    raw = make_real_vector_env("crafter", 2, seed=1, length=15)
    venv = SB3VecEnv(make_real_vector_env("crafter", 2, seed=1, length=15))
    np.testing.assert_array_equal(venv.reset(), raw.reset()[0])
    for _ in range(15):
        actions = np.array([3, 5])
        raw_obs, _, raw_terminated, raw_truncated, raw_info = raw.step(actions)
        obs, _, dones, infos = venv.step(actions)
    assert dones.all() and raw_truncated.all() and not raw_terminated.any()
    for i in range(2):
        np.testing.assert_array_equal(infos[i]["terminal_observation"], raw_info["final_obs"][i])
        np.testing.assert_array_equal(obs[i], raw_obs[i])
        assert infos[i]["TimeLimit.truncated"] is True
        np.testing.assert_array_equal(
            infos[i]["player_pos"], raw_info["final_info"]["player_pos"][i]
        )  # the terminal step's info, not the reset info


@pytest.mark.parametrize("mode", [AutoresetMode.SAME_STEP, AutoresetMode.NEXT_STEP])
def test_terminated_is_not_time_limit_truncated(mode):
    vector_env = gymnasium.make_vec(
        "CartPole-v1", num_envs=3, vectorization_mode="sync", vector_kwargs={"autoreset_mode": mode}
    )
    venv = SB3VecEnv(vector_env)
    venv.seed(0)
    obs = venv.reset()
    finished = 0
    for _ in range(60):
        obs, _, dones, infos = venv.step(np.ones(3, dtype=np.int64))  # always push right: falls fast
        for i in np.flatnonzero(dones):
            finished += 1
            assert infos[i]["TimeLimit.truncated"] is False
            assert abs(infos[i]["terminal_observation"][2]) > 0.2  # pole angle past the limit
            assert np.abs(obs[i]).max() <= 0.05  # a fresh reset state
    assert finished >= 3


def test_seeding_reproduces_the_first_observation():
    venv = SB3VecEnv(make_real_vector_env("crafter", 2, seed=0, length=15))
    assert venv.seed(7) == [7, 8]
    first = venv.reset()
    np.testing.assert_array_equal(first, make_real_vector_env("crafter", 2, length=15).reset(seed=[7, 8])[0])
    venv.step(np.array([1, 1]))
    assert not np.array_equal(venv.reset(), first)  # seeds are used once
    venv.seed(7)
    np.testing.assert_array_equal(venv.reset(), first)
    venv.seed(8)
    np.testing.assert_array_equal(venv.reset()[0], first[1])  # env 0 now gets env 1's former seed


def test_vec_monitor_records_episodes():
    venv = VecMonitor(SB3VecEnv(make_real_vector_env("crafter", 2, seed=0, length=15)))
    venv.reset()
    episodes = []
    for _ in range(30):
        _, _, dones, infos = venv.step(np.zeros(2, dtype=np.int64))
        episodes += [infos[i]["episode"] for i in np.flatnonzero(dones)]
    assert [episode["l"] for episode in episodes] == [15, 15, 15, 15]


def test_unbatch_info_respects_masks_and_nesting():
    info = {
        "a": np.array([1.0, 2.0, 3.0]),
        "_a": np.array([True, False, True]),
        "vec": torch.arange(6).reshape(3, 2),
        "final_info": {"x": np.array([0, 7, 0]), "_x": np.array([False, True, False])},
        "_final_info": np.array([False, True, False]),
        "_private": np.array([1, 2, 3]),  # no key "private": a plain value, not a mask
    }
    per_env = unbatch_info(info, 3)
    assert [sorted(d) for d in per_env] == [
        ["_private", "a", "vec"],
        ["_private", "final_info", "vec"],
        ["_private", "a", "vec"],
    ]
    assert per_env[2]["a"] == 3.0 and per_env[1]["final_info"] == {"x": 7}
    np.testing.assert_array_equal(per_env[1]["vec"], [2, 3])
    with pytest.raises(ValueError, match="_a"):
        unbatch_info({"a": np.zeros(3), "_a": np.ones(2, dtype=bool)}, 3)


def test_render_and_images():
    venv = SB3VecEnv(make_real_vector_env("crafter", 2, seed=0, length=15, render_mode="rgb_array"))
    obs = venv.reset()
    assert venv.render_mode == "rgb_array"
    images = venv.get_images()
    assert len(images) == 2
    np.testing.assert_array_equal(np.stack(images), obs)
    tiled = venv.render()
    assert tiled.shape == (128, 64, 3)
    np.testing.assert_array_equal(tiled[64:], obs[1])
    plain = SB3VecEnv(make_real_vector_env("crafter", 2, seed=0, length=15))
    plain.reset()
    with pytest.warns(UserWarning, match="rgb_array"):
        assert plain.get_images() == [None, None]


def test_attributes_methods_and_wrappers():
    vector_env = make_real_vector_env("crafter", 2, seed=0, length=15)
    venv = SB3VecEnv(vector_env)
    assert venv.get_attr("num_envs") == [2, 2]
    assert venv.get_attr("autoreset_mode", indices=1) == [AutoresetMode.SAME_STEP]
    assert venv.has_attr("render_mode") and not venv.has_attr("no_such_attribute")
    with pytest.raises(AttributeError):
        venv.get_attr("no_such_attribute")
    venv.set_attr("custom_flag", 5)
    assert vector_env.custom_flag == 5
    with pytest.raises(ValueError, match="shared by all 2 envs"):
        venv.set_attr("custom_flag", 6, indices=[0])
    # env_method calls the vector env's method once; SyncVectorEnv.get_attr reads every sub-env.
    assert venv.env_method("get_attr", "length") == [(15, 15), (15, 15)]
    assert venv.env_method("get_attr", "length", indices=[1]) == [(15, 15)]
    assert venv.env_is_wrapped(Monitor) == [False, False]
    monitored = SB3VecEnv(SyncVectorEnv(crafter_fns(wrap=Monitor), autoreset_mode=AutoresetMode.SAME_STEP))
    assert monitored.env_is_wrapped(Monitor) == [True, True]
    assert monitored.env_is_wrapped(Monitor, indices=[1]) == [True]
    recorded = SB3VecEnv(RecordEpisodeStatistics(make_real_vector_env("crafter", 2, seed=0, length=15)))
    assert recorded.env_is_wrapped(RecordEpisodeStatistics) == [True, True]
    assert recorded.env_is_wrapped(Monitor) == [False, False]


def test_error_cases():
    with pytest.raises(TypeError, match="gymnasium.vector.VectorEnv"):
        GymnasiumVecEnvAdapter(make_real_env("crafter", seed=0))
    vector_env = make_real_vector_env("crafter", 2, seed=0, length=15)
    del vector_env.metadata["autoreset_mode"]
    with pytest.raises(ValueError, match="autoreset_mode"):
        SB3VecEnv(vector_env)
    venv = SB3VecEnv(make_real_vector_env("crafter", 2, seed=0, length=15))
    venv.reset()
    with pytest.raises(RuntimeError, match="step_async"):
        venv.step_wait()
    with pytest.raises(ValueError, match=r"shape \(2,\).*got shape \(3,\)"):
        venv.step(np.zeros(3, dtype=np.int64))
    with pytest.raises(ValueError, match="integers"):
        venv.step(np.zeros(2, dtype=np.float32))
    with pytest.raises(ValueError, match=r"\[0, 17\)"):
        venv.step(np.array([0, 17]))
    venv.set_options([{"a": 1}, {"a": 2}])
    with pytest.raises(ValueError, match="options differ"):
        venv.reset()


def test_next_step_env_that_ignores_reset_mask_is_refused():
    # gymnasium's own vectorised CartPole has NEXT_STEP autoreset and resets every env on any reset().
    vector_env = gymnasium.make_vec("CartPole-v1", num_envs=4, vectorization_mode="vector_entry_point")
    assert vector_env.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    venv = SB3VecEnv(vector_env)
    venv.seed(0)
    venv.reset()
    assert venv.env_is_wrapped(Monitor) == [False] * 4
    rng = np.random.default_rng(0)
    with pytest.raises(RuntimeError, match="ignored reset.*SAME_STEP"):
        for _ in range(200):
            venv.step(rng.integers(0, 2, size=4))


def test_disabled_dream_env_presents_same_step_autoreset(tiny_ckpt):
    import deltasim  # noqa: F401  (registers the dream envs)
    from deltasim.checkpoint import load_checkpoint
    from deltasim.dream.starts import StartContexts

    def dream(mode):
        vector_env = gymnasium.make_vec("DeltaIris-Crafter-v0", num_envs=3, ckpt=tiny_ckpt, device="cpu",
                                        horizon=3, autoreset_mode=mode)
        return SB3VecEnv(vector_env)

    # A SAME_STEP dream with the same seed is the reference: its rows restart inside the ending step.
    venv, reference = dream(AutoresetMode.DISABLED), dream(AutoresetMode.SAME_STEP)
    assert venv.autoreset_mode == AutoresetMode.DISABLED
    bank = StartContexts.from_tensors(load_checkpoint(tiny_ckpt).tensors).frames[:, -1].numpy()  # (B, 64, 64, 3)
    venv.seed(5)
    reference.seed(5)
    np.testing.assert_array_equal(venv.reset(), reference.reset())
    rng = np.random.default_rng(0)
    finished = 0
    for _ in range(7):
        actions = rng.integers(0, 17, size=3)
        obs, rewards, dones, infos = venv.step(actions)
        ref_obs, ref_rewards, ref_dones, ref_infos = reference.step(actions)
        np.testing.assert_array_equal(obs, ref_obs)
        np.testing.assert_array_equal(rewards, ref_rewards)
        np.testing.assert_array_equal(dones, ref_dones)
        steps = venv.vector_env.unwrapped.steps  # the dream's own per-row step counters
        assert steps.max() < 3  # no row dreams past its end: finished rows were restarted in this step
        for i in range(3):
            assert infos[i]["TimeLimit.truncated"] is ref_infos[i]["TimeLimit.truncated"]
            assert infos[i]["episode_step"] == ref_infos[i]["episode_step"]  # the terminal step's info
            assert ("terminal_observation" in infos[i]) == bool(dones[i])
            if dones[i]:
                finished += 1
                terminal = infos[i]["terminal_observation"]
                assert terminal.shape == (64, 64, 3) and terminal.dtype == np.uint8
                np.testing.assert_array_equal(terminal, ref_infos[i]["terminal_observation"])
                assert infos[i]["episode_step"] >= 1
                assert venv.reset_infos[i]["episode_step"] == 0 and steps[i] == 0  # a fresh episode...
                assert (bank == obs[i]).all(axis=(1, 2, 3)).any()  # ...shown from a real start frame
    assert finished >= 6  # horizon 3 over 7 steps: every row ended at least twice
    venv.close()
    reference.close()


SMALL_CNN = dict(features_extractor_kwargs=dict(features_dim=64))


def test_ppo_cnn_policy_learns_through_the_adapter():
    venv = SB3VecEnv(make_real_vector_env("crafter", 2, seed=0, length=20))
    model = PPO(
        "CnnPolicy",
        venv,
        n_steps=32,
        batch_size=32,
        n_epochs=1,
        policy_kwargs=SMALL_CNN,
        device="cpu",
        seed=0,
    )
    before = [p.detach().clone() for p in model.policy.parameters()]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model.learn(total_timesteps=192)
    assert model.num_timesteps == 192
    assert any(not torch.equal(a, b) for a, b in zip(before, model.policy.parameters(), strict=True))
    actions, _ = model.predict(venv.reset(), deterministic=True)
    assert actions.shape == (2,)


def test_dqn_cnn_policy_learns_through_the_adapter():
    venv = SB3VecEnv(make_real_vector_env("crafter", 2, seed=0, length=20))
    model = DQN(
        "CnnPolicy",
        venv,
        buffer_size=500,
        learning_starts=64,
        batch_size=32,
        train_freq=4,
        target_update_interval=50,
        policy_kwargs=SMALL_CNN,
        device="cpu",
        seed=0,
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model.learn(total_timesteps=256)
    assert model.num_timesteps == 256
    assert model._n_updates > 0
    buffer = model.replay_buffer
    assert buffer.observations.shape[1:] == (2, 3, 64, 64)  # VecTransposeImage: channel-first storage
    assert buffer.dones[: buffer.pos].any()  # episode ends (truncations) reached the buffer
    assert buffer.timeouts[: buffer.pos][buffer.dones[: buffer.pos] > 0].all()  # ...as time-limit truncations
