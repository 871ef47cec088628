"""Stable-Baselines3 on gymnasium vector envs (the dream env, real vector envs): `SB3VecEnv(vector_env)`.

    from stable_baselines3 import PPO
    from deltasim.sb3 import SB3VecEnv
    venv = SB3VecEnv(gym.make_vec("DeltaIris-Crafter-v0", num_envs=16, ckpt=PATH))
    PPO("CnnPolicy", venv).learn(100_000)

The implementation lives in `deltasim.dream.sb3_adapter`; see its docstring for the autoreset handling.
"""

from deltasim.dream.sb3_adapter import GymnasiumVecEnvAdapter, SB3VecEnv, unbatch_info

__all__ = ["GymnasiumVecEnvAdapter", "SB3VecEnv", "unbatch_info"]
