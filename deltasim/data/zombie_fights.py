"""Collection that fights zombies, so the world model sees what five hits do (Crafter; beyond the paper).

Neither uniform random play nor a trained agent fights: the shipped agent faces the zombie next to it in a quarter
of those steps and strikes in a quarter of those, and killed none in 32 real episodes
(`benchmarks/session17/zombie_response.py`). A store without kills teaches a dream in which striking a zombie does
nothing, so an agent trained there cannot learn the fight that saves it at night: from real states with a zombie
next to the player, facing it and pressing `do` kills it in 76 of 100 twenty-step game rows, but in 16 of 100
dream rows (`benchmarks/session17/zombie_fight_pay.py`). `ZombieFights` wraps the collecting policy: when a
zombie stands next to the player (`info["adjacent_zombie"]` of `deltasim.envs.crafter.CrafterEnv`, privileged
state the agent never reads), with probability `prob` it fights for up to `max_steps` steps: a move toward the
zombie (its tile is taken, so the player only turns to face it), then `do` while it stays on that side,
re-aiming when it moves, until it is gone (killed, or no longer next to the player).
"""

from __future__ import annotations

import numpy as np

from deltasim.data.policies import Policy, observe_infos, reset_policy
from deltasim.envs.crafter import ACTION_NAMES

DO = ACTION_NAMES.index("do")
MOVE_TOWARD = {(-1, 0): ACTION_NAMES.index("move_left"), (1, 0): ACTION_NAMES.index("move_right"),
               (0, -1): ACTION_NAMES.index("move_up"), (0, 1): ACTION_NAMES.index("move_down")}
"""Step to the zombie -> the move that faces it."""


class ZombieFights:
    """Follow `policy`, but fight the zombie next to the player with probability `prob` per encounter."""

    def __init__(self, policy: Policy, prob: float, max_steps: int = 12, seed: int | None = None) -> None:
        if not 0.0 <= prob <= 1.0:
            raise ValueError(f"ZombieFights: prob must be in [0, 1], got {prob}")
        if max_steps <= 0:
            raise ValueError(f"ZombieFights: max_steps must be positive, got {max_steps}")
        self.policy, self.prob, self.max_steps = policy, float(prob), int(max_steps)
        self.rng = np.random.default_rng(seed)
        self.zombie: np.ndarray | None = None  # (N, 2) step to the adjacent zombie, zeros where none
        self.left: np.ndarray | None = None  # (N,) fight steps left (0: not fighting)
        self.aimed: np.ndarray | None = None  # (N, 2) the side the player was last turned to in its fight
        self.fights = 0
        """Fights started so far."""
        self.last_fighting: np.ndarray | None = None
        """bool (N,): the rows of the previous call that fought."""

    def _ensure(self, n: int) -> None:
        if self.left is None or self.left.shape != (n,):
            self.left = np.zeros(n, dtype=np.int64)
            self.aimed = np.zeros((n, 2), dtype=np.int64)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """The wrapped policy's actions, replaced by a fight's in the envs that fight."""
        n = len(obs)
        self._ensure(n)
        actions = np.asarray(self.policy(obs), dtype=np.int64).copy()  # (N,) the policy sees every frame
        zombie = self.zombie if self.zombie is not None and self.zombie.shape == (n, 2) else np.zeros((n, 2), int)
        near = np.abs(zombie).sum(axis=1) == 1  # (N,)
        self.left[~near] = 0
        start = near & (self.left == 0) & (self.rng.random(n) < self.prob)
        self.left[start], self.aimed[start] = self.max_steps, 0
        self.fights += int(start.sum())
        fighting = self.left > 0
        for i in np.flatnonzero(fighting):
            side = tuple(int(v) for v in zombie[i])
            actions[i] = DO if tuple(self.aimed[i]) == side else MOVE_TOWARD[side]
            self.aimed[i] = side
        self.left[fighting] -= 1
        self.last_fighting = fighting
        return actions

    def reset(self, env_indices: np.ndarray) -> None:
        """End the fights of the envs that start a new episode; forward to the wrapped policy's reset hook."""
        if self.left is not None:
            self.left[np.asarray(env_indices, dtype=np.int64)] = 0
        reset_policy(self.policy, env_indices)

    def observe_infos(self, infos: dict) -> None:
        """Read `infos["adjacent_zombie"]` (N, 2) (none: no fights) and forward to the wrapped policy."""
        zombie = infos.get("adjacent_zombie")
        mask = infos.get("_adjacent_zombie")
        self.zombie = None if zombie is None else np.where(
            np.asarray(mask if mask is not None else True, dtype=bool).reshape(-1, 1), np.asarray(zombie), 0)
        observe_infos(self.policy, infos)
