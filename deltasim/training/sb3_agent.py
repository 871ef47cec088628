"""Any Stable-Baselines3 algorithm as a Dyna-loop agent: it learns in a numpy-mode `DreamVectorEnv` through the
`SB3VecEnv` adapter and acts in real envs through `model.predict` (the `DreamAgent` surface of `agents.py`).
SB3 policies are checkpointed as state dicts and rebuilt on resume (no pickle)."""

from __future__ import annotations

import inspect
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import torch
from gymnasium import spaces
from gymnasium.vector import AutoresetMode
from torch import nn

from deltasim.config import DeltaIrisConfig
from deltasim.dream.dream_env import DreamVectorEnv
from deltasim.dream.starts import StoreStarts
from deltasim.dream.unlocked_observation import UnlockedObservation, with_unlocked


class SB3Policy:
    """An SB3 model's `predict` as a collector policy (sampled actions unless `deterministic`).

    A model whose observation space is the `{"image", "unlocked"}` dict of `UnlockedObservation` reads the
    unlocked achievements from the env's info, which the collector and the real evaluation hand to
    `observe_infos` before each call (ValueError if they did not)."""

    def __init__(self, model, deterministic: bool = False) -> None:
        self.model, self.deterministic = model, deterministic
        self.reads_unlocked = isinstance(model.observation_space, spaces.Dict)
        self.unlocked: np.ndarray | None = None  # (N, A) achievement counts of the next observations

    def observe_infos(self, infos: dict) -> None:
        """Keep `infos["achievements_vector"]` (N, A) for the next call (a no-op for a frames-only model)."""
        if not self.reads_unlocked:
            return
        vector = infos.get("achievements_vector")
        if vector is None:
            raise ValueError("SB3Policy: this policy observes the unlocked achievements, but the env's info has no "
                             "'achievements_vector'")
        self.unlocked = np.asarray(vector)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        if self.reads_unlocked:
            if self.unlocked is None or len(self.unlocked) != len(obs):
                raise ValueError(f"SB3Policy: this policy observes the unlocked achievements; call observe_infos "
                                 f"with the env's info of these {len(obs)} observations first")
            obs = with_unlocked(obs, self.unlocked)
        actions, _ = self.model.predict(obs, deterministic=self.deterministic)
        return np.asarray(actions, dtype=np.int64)


def imagined_unlock_rates(paid: torch.Tensor, steps: int) -> dict[str, float]:
    """`imagined_unlocks_per_1k/<achievement>`: unlocks `paid` (A,) per 1 000 of `steps` imagined steps, for
    the achievements paid at least once (none for a dream without achievement memory or no steps)."""
    from deltasim.eval.crafter_score import ACHIEVEMENTS

    if steps <= 0 or paid.numel() == 0:
        return {}
    if paid.numel() != len(ACHIEVEMENTS):
        raise ValueError(f"expected {len(ACHIEVEMENTS)} unlock counts, got {paid.numel()}")
    rates = (paid.double().cpu() * 1000.0 / steps).tolist()
    return {f"imagined_unlocks_per_1k/{name}": rate for name, rate in zip(ACHIEVEMENTS, rates, strict=True) if rate > 0}


def sb3_algorithm(name: str):
    """`stable_baselines3.<name>` (e.g. PPO, A2C, DQN); ValueError naming the known algorithms otherwise."""
    import stable_baselines3

    algo = getattr(stable_baselines3, name, None)
    if not (inspect.isclass(algo) and hasattr(algo, "learn")):
        known = [
            n
            for n in dir(stable_baselines3)
            if inspect.isclass(getattr(stable_baselines3, n))
            and hasattr(getattr(stable_baselines3, n), "learn")
        ]
        raise ValueError(f"unknown SB3 algorithm {name!r}; stable_baselines3 has {known}")
    return algo


def check_discrete_actions(name: str, num_actions: int) -> None:
    """ValueError unless SB3 algorithm `name` accepts a Discrete(num_actions) action space (SAC, TD3 and DDPG
    are continuous-only). Asks the algorithm itself: builds it on a tiny Discrete-action env, no dream."""
    import gymnasium
    import numpy as np
    from stable_baselines3.common.vec_env import DummyVecEnv

    class _Probe(gymnasium.Env):
        observation_space = gymnasium.spaces.Box(0.0, 1.0, (2,), np.float32)
        action_space = gymnasium.spaces.Discrete(num_actions)

        def reset(self, *, seed=None, options=None):
            return np.zeros(2, np.float32), {}

        def step(self, action):
            return np.zeros(2, np.float32), 0.0, True, False, {}

    algo = sb3_algorithm(name)
    try:
        algo("MlpPolicy", DummyVecEnv([_Probe]), device="cpu")
    except AssertionError as err:  # SB3 asserts the supported action spaces
        raise ValueError(f"sb3:{name} cannot act in a Discrete({num_actions}) action space ({err})") from None


class SB3Agent:
    """Any SB3 algorithm with `CnnPolicy`, learning in a numpy-mode `DreamVectorEnv` through `SB3VecEnv`.

    With `config.dyna.sb3_unlocked_input` (a world model with achievement memory) the dream is wrapped in
    `UnlockedObservation` and the algorithm gets `MultiInputPolicy`: SB3's CNN on the frame, concatenated
    with the 22 unlocked flags, so a memoryless policy knows which achievements still pay."""

    def __init__(
        self,
        algorithm: str,
        config: DeltaIrisConfig,
        tokenizer,
        world_model,
        starts: StoreStarts,
        device,
        seed: int = 0,
        log_dir: Path | None = None,
    ) -> None:
        from stable_baselines3.common.logger import Logger, TensorBoardOutputFormat
        from stable_baselines3.common.vec_env import VecMonitor

        from deltasim.sb3 import SB3VecEnv

        self.name = f"sb3:{algorithm}"
        dyna, ac = config.dyna, config.actor_critic
        self.starts = starts
        self.steps_per_epoch = dyna.sb3_steps_per_epoch or ac.steps_per_epoch * ac.batch_size * ac.horizon
        self.dream = DreamVectorEnv(
            tokenizer,
            world_model,
            starts,
            num_envs=dyna.sb3_num_envs,
            device=device,
            horizon=dyna.sb3_dream_horizon,
            autoreset_mode=AutoresetMode.SAME_STEP,
            render_mode=None,
        )
        env, policy = self.dream, "CnnPolicy"
        if dyna.sb3_unlocked_input:
            if not world_model.config.num_achievements:
                raise ValueError("sb3_unlocked_input needs a world model with achievement memory "
                                 "(WorldModelConfig.num_achievements > 0)")
            env, policy = UnlockedObservation(self.dream, world_model.config.num_achievements), "MultiInputPolicy"
        self.venv = VecMonitor(SB3VecEnv(env))
        algo = sb3_algorithm(algorithm)
        accepted = inspect.signature(algo.__init__).parameters
        kwargs = {
            "n_steps": dyna.sb3_n_steps,
            "batch_size": dyna.sb3_batch_size,
            "buffer_size": dyna.sb3_buffer_size,
        }
        if dyna.sb3_entropy_coef is not None:
            if "ent_coef" not in accepted:
                raise ValueError(f"sb3_entropy_coef: sb3:{algorithm} takes no ent_coef")
            kwargs["ent_coef"] = dyna.sb3_entropy_coef
        kwargs = {k: v for k, v in kwargs.items() if k in accepted}
        self.model = algo(policy, self.venv, device=device, seed=seed, verbose=0, **kwargs)
        outputs = [] if log_dir is None else [TensorBoardOutputFormat(str(log_dir))]
        self.model.set_logger(Logger(None if log_dir is None else str(log_dir), outputs))

    def train_in_dream(self, update_counts: bool) -> dict[str, float]:
        """`steps_per_epoch` imagined steps of `model.learn`, dream episodes restarted from fresh real starts.

        Metrics: timesteps, the mean imagined return and length of SB3's recent episodes, the policy entropy of
        the last update (algorithms that log one, e.g. PPO, A2C), and what the dream
        paid in this call: imagined unlocks per 1 000 imagined steps by achievement
        (`imagined_unlocks_per_1k/<name>`, the achievements paid at least once)."""
        imagination = self.dream.dream
        paid_before, steps_before = imagination.paid_unlocks.clone(), imagination.imagined_steps
        self.starts.update_counts = update_counts
        self.model._last_obs = None  # SB3 resets the env on the next learn(): starts from the current model
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # e.g. PPO's batch-size divisibility notice
            with self.dream.cnn_layout():  # the models are frozen here: convert the CNN layout once
                self.model.learn(self.steps_per_epoch, reset_num_timesteps=False)
        episodes = list(self.model.ep_info_buffer or [])
        metrics = {"timesteps": float(self.model.num_timesteps)}
        if episodes:
            metrics["imagined_return"] = float(np.mean([e["r"] for e in episodes]))
            metrics["imagined_length"] = float(np.mean([e["l"] for e in episodes]))
        entropy_loss = self.model.logger.name_to_value.get("train/entropy_loss")  # the last update's, if any
        if entropy_loss is not None:
            metrics["policy_entropy"] = -float(entropy_loss)  # nats: SB3 logs the negative mean entropy
        metrics.update(imagined_unlock_rates(imagination.paid_unlocks - paid_before,
                                             imagination.imagined_steps - steps_before))
        return metrics

    def policy(self, num_envs: int, temperature: float = 1.0, seed: int = 0) -> SB3Policy:
        """`model.predict` on real frames (sampled, or greedy at temperature 0)."""
        return SB3Policy(self.model, deterministic=temperature == 0)

    def modules(self) -> dict[str, nn.Module]:
        return {"sb3_policy": self.model.policy}

    def state_modules(self) -> dict[str, nn.Module]:
        return self.modules()

    def optimizers(self) -> dict[str, torch.optim.Optimizer]:
        found = {}
        for name, module in self.model.policy.named_modules():
            optimizer = getattr(module, "optimizer", None)
            if isinstance(optimizer, torch.optim.Optimizer):
                found[f"sb3.{name or 'policy'}"] = optimizer
        return found

    @property
    def steps(self) -> int:
        """Imagined timesteps so far."""
        return int(self.model.num_timesteps)

    def state_extra(self) -> dict[str, Any]:
        return {
            "num_timesteps": int(self.model.num_timesteps),
            "n_updates": int(getattr(self.model, "_n_updates", 0)),
            "env_np_random": self.dream.np_random.bit_generator.state,
            "env_generator": self.dream.generator.get_state().tolist(),
        }

    def load_extra(self, extra: dict[str, Any]) -> None:
        self.model.num_timesteps = int(extra["num_timesteps"])
        if hasattr(self.model, "_n_updates"):
            self.model._n_updates = int(extra["n_updates"])
        self.dream.np_random.bit_generator.state = extra["env_np_random"]
        self.dream.generator.set_state(torch.tensor(extra["env_generator"], dtype=torch.uint8))
