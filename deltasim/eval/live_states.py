"""Live states: real Crafter worlds played by an agent and copied mid-episode, so that the game and the dream can
be run from the very same state under the very same actions.

A stored frame cannot be restored into a real env, but a running one can be copied (`copy.deepcopy`: the same
world, creatures and hidden counters). `play_to_snapshots` plays test worlds with a checkpoint's actor-critic and
copies them with their last `burn_in` transitions, the context any dream starts from (`snapshot_contexts`).
`reference_futures` plays the agent on from each copy once (the reference), and `replay_in_game` /
`replay_in_dream` replay the reference's actions in further copies of the game (the ceiling of any simulator:
Crafter's creatures move at random) and in the dream. `benchmarks/event_ceiling.py` and
`benchmarks/option_pay.py` are built on these.
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch

from deltasim.checkpoint import Checkpoint
from deltasim.dream.registration import make_dream_vector_env
from deltasim.dream.starts import StartContexts
from deltasim.envs.crafter import ACHIEVEMENTS, CrafterEnv
from deltasim.training.agents import native_agent_from_checkpoint


@dataclass
class Snapshot:
    """A copied real state and the real context that leads to it."""

    env: CrafterEnv
    """The copied env, ready to step from the state."""
    frames: np.ndarray  # (n+1, 64, 64, 3) uint8, the last one the current observation
    """The context's frames; the last is the state's observation."""
    actions: np.ndarray  # (n,) int64
    """The actions between the context's frames."""
    unlocked: np.ndarray  # (n+1, A) bool
    """The achievements unlocked before each frame's action (the agent's and the dream's memory input)."""
    inventory: dict
    """The player's inventory at the copy."""
    step: int
    """The episode's step count at the copy (Crafter's day: dusk from ~150, the darkest at 210)."""
    rewards: np.ndarray | None = None  # (n,) float32
    """The rewards the context's actions earned (the pay a `frames_given_pay` dream is primed with)."""
    events: np.ndarray | None = None  # (n, A) bool
    """The achievements whose count each context action raised, first time or not."""


def play_to_snapshots(ckpt: Checkpoint, envs: int, snapshots: list[int], burn_in: int, seed: int,
                      should_copy: Callable[[int, CrafterEnv, int], bool] | None = None,
                      limit: int | None = None) -> list[Snapshot]:
    """Play `envs` real worlds (seeds seed, seed + 1, ...) with the checkpoint's agent for max(snapshots) steps;
    copy every episode that has run >= burn_in steps at each step of `snapshots`, or, with `should_copy`,
    wherever `should_copy(k, env, t)` is True (world k's env after step t; asked only once the context is full);
    at most `limit` copies. An episode that ends is reset and needs `burn_in` steps again before a copy."""
    policy = native_agent_from_checkpoint(ckpt, seed=seed).policy
    real = [CrafterEnv(seed=seed + i) for i in range(envs)]
    first = [e.reset() for e in real]
    obs = np.stack([o for o, _ in first])
    infos = [i for _, i in first]
    history = [([o], [], [i["achievements_vector"] > 0]) for o, i in first]  # frames, actions, unlocked
    paid = [([], []) for _ in first]  # rewards, events of each world's context actions
    counts = [i["achievements_vector"].copy() for _, i in first]
    out: list[Snapshot] = []
    for t in range(1, max(snapshots) + 1):
        policy.observe_infos({"achievements_vector": np.stack([i["achievements_vector"] for i in infos])})
        actions = policy(obs)
        for k, env in enumerate(real):
            o, reward, terminated, truncated, info = env.step(int(actions[k]))
            frames, acts, unlocked = history[k]
            rewards, events = paid[k]
            acts.append(int(actions[k]))
            rewards.append(float(reward))
            events.append(info["achievements_vector"] > counts[k])
            if terminated or truncated:
                o, info = env.reset()
                policy.reset(np.array([k]))
                history[k] = frames, acts, unlocked = [], [], []
                paid[k] = rewards, events = [], []
            counts[k] = info["achievements_vector"].copy()
            frames.append(o)
            unlocked.append(info["achievements_vector"] > 0)
            del frames[: -(burn_in + 1)], acts[: -burn_in], unlocked[: -(burn_in + 1)]
            del rewards[: -burn_in], events[: -burn_in]
            obs[k], infos[k] = o, info
            if len(frames) != burn_in + 1 or len(acts) != burn_in or (limit is not None and len(out) >= limit):
                continue
            if (t in snapshots) if should_copy is None else should_copy(k, env, t):
                out.append(Snapshot(copy.deepcopy(env), np.stack(frames), np.array(acts), np.stack(unlocked),
                                    dict(info["inventory"]), int(env.crafter_env._step),
                                    np.array(rewards, dtype=np.float32), np.stack(events)))
        if limit is not None and len(out) >= limit:
            break
    return out


def snapshot_contexts(snaps: list[Snapshot], last: int | None = None) -> StartContexts:
    """The real contexts of the snapshots, as dream starts (`reset(options={"starts": ...})`); `last`: only each
    context's last `last` transitions (a shorter real context from the same states; None: all)."""
    n = snaps[0].actions.shape[0]
    if last is not None and not 1 <= last <= n:
        raise ValueError(f"snapshot_contexts: last must be in [1, {n}] (the snapshots' context), got {last}")
    keep = n - (n if last is None else last)  # leading transitions dropped
    recorded = all(s.rewards is not None and s.events is not None for s in snaps)
    return StartContexts(torch.as_tensor(np.stack([s.frames[keep:] for s in snaps])),
                         torch.as_tensor(np.stack([s.actions[keep:] for s in snaps])),
                         torch.ones(len(snaps), n + 1 - keep, dtype=torch.bool),
                         torch.as_tensor(np.stack([s.unlocked[keep:] for s in snaps])),
                         torch.as_tensor(np.stack([s.rewards[keep:] for s in snaps])) if recorded else None,
                         torch.as_tensor(np.stack([s.events[keep:] for s in snaps])) if recorded else None)


class AgentActor:
    """The checkpoint's actor-critic acting for the snapshots' rows, burned in on their contexts (temperature 1,
    sampling seeded by `seed`): call it with the (N, 64, 64, 3) observations and (N, A) unlocked flags."""

    def __init__(self, ckpt: Checkpoint, snaps: list[Snapshot], seed: int) -> None:
        self.policy = native_agent_from_checkpoint(ckpt, seed=seed).policy
        frames = np.stack([s.frames[:-1] for s in snaps])
        self.policy.arm_burn_in(frames, np.ones(frames.shape[:2], dtype=bool))

    def __call__(self, obs: np.ndarray, unlocked: np.ndarray) -> np.ndarray:
        self.policy.observe_infos({"achievements_vector": unlocked.astype(np.int64)})
        return self.policy(obs)


StepHook = Callable[[int, int, CrafterEnv, np.ndarray], None]
"""Called after a real step as hook(row, step, env, obs): the copy's env and its new observation."""


def reference_futures(ckpt: Checkpoint, snaps: list[Snapshot], horizon: int, seed: int,
                      on_step: StepHook | None = None) -> dict[str, np.ndarray]:
    """The agent's own `horizon` steps from a copy of every state: `actions`, `rewards`, `terminated` (S, H),
    `valid` (S, H): the step starts on a real frame (alive, or the step right after the end, as in
    `rollout_fidelity`), and `unlocks` (S, H, A): the achievements each step unlocked. Actions after the end
    are noop (0). `on_step`: see `StepHook`."""
    envs = [copy.deepcopy(s.env) for s in snaps]
    actor = AgentActor(ckpt, snaps, seed)
    n = len(snaps)
    obs = np.stack([s.frames[-1] for s in snaps])
    unlocked = np.stack([s.unlocked[-1] for s in snaps])
    out = {"actions": np.zeros((n, horizon), np.int64), "rewards": np.zeros((n, horizon), np.float32),
           "terminated": np.zeros((n, horizon), bool), "valid": np.zeros((n, horizon), bool),
           "unlocks": np.zeros((n, horizon, len(ACHIEVEMENTS)), bool)}
    alive, ended_at = np.ones(n, bool), np.full(n, -10)
    for t in range(horizon):
        actions = actor(obs, unlocked)
        out["valid"][:, t] = alive | (ended_at == t - 1)
        for k in np.flatnonzero(alive):
            o, r, terminated, truncated, info = envs[k].step(int(actions[k]))
            out["actions"][k, t], out["rewards"][k, t], out["terminated"][k, t] = actions[k], r, terminated
            out["unlocks"][k, t] = (info["achievements_vector"] > 0) & ~unlocked[k]
            obs[k], unlocked[k] = o, info["achievements_vector"] > 0
            if on_step is not None:
                on_step(k, t, envs[k], o)
            if terminated or truncated:
                alive[k], ended_at[k] = False, t
    return out


def replay_in_game(snaps: list[Snapshot], actions: np.ndarray, reseed: int | None,
                   on_step: StepHook | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(S, H) rewards and terminated and (S, H, A) unlocks of `actions` (S, H) replayed in fresh copies of the
    states, up to each copy's end; `reseed`: reseed copy k's world generator with reseed + k (None: keep the
    copied generator, a check of the replay). `on_step`: see `StepHook`."""
    n, horizon = actions.shape
    rewards, ends = np.zeros((n, horizon), np.float32), np.zeros((n, horizon), bool)
    unlocks = np.zeros((n, horizon, len(ACHIEVEMENTS)), bool)
    for k, snap in enumerate(snaps):
        env = copy.deepcopy(snap.env)
        if reseed is not None:
            env.crafter_env._world.random.seed(reseed + k)  # one generator, shared by the world and its objects
        unlocked = snap.unlocked[-1].copy()
        for t in range(horizon):
            o, r, terminated, truncated, info = env.step(int(actions[k, t]))
            rewards[k, t], ends[k, t] = r, terminated
            if on_step is not None:
                on_step(k, t, env, o)
            unlocks[k, t] = (info["achievements_vector"] > 0) & ~unlocked
            unlocked |= unlocks[k, t]
            if terminated or truncated:
                break
    return rewards, ends, unlocks


def replay_in_dream(ckpt: Checkpoint, snaps: list[Snapshot], actions: np.ndarray, seed: int, batch: int = 256,
                    temperature: float = 1.0, context: int | None = None,
                    on_step: Callable[[slice, int, np.ndarray], None] | None = None,
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(S, H) imagined rewards and terminated and (S, H, A) imagined unlocks of `actions` in the dream from the
    states' real contexts (`context`: only their last `context` transitions; None: all), `batch` dreams per
    vector env (`temperature`: of the dream's Δ-token sampling, 0 = the most likely tokens). Nothing is paid, ended or unlocked after a dream's own first end; a dream
    without achievement memory unlocks nothing. `on_step(rows, step, obs)`: called after each dream step with the
    rows of the batch and their (N, 64, 64, 3) imagined observations."""
    n, horizon = actions.shape
    rewards, ends = np.zeros((n, horizon), np.float32), np.zeros((n, horizon), bool)
    unlocks = np.zeros((n, horizon, len(ACHIEVEMENTS)), bool)
    for lo in range(0, n, batch):
        part = snaps[lo:lo + batch]
        rows = slice(lo, lo + len(part))
        env = make_dream_vector_env(ckpt, num_envs=len(part), horizon=horizon + 1, temperature=temperature)
        env.reset(seed=seed + lo, options={"starts": snapshot_contexts(part, context)})
        alive = np.ones(len(part), bool)
        for t in range(horizon):
            obs, r, terminated, _, _ = env.step(actions[rows, t])
            if on_step is not None:
                on_step(rows, t, np.asarray(obs))
            rewards[rows, t] = np.asarray(r) * alive
            ends[rows, t] = np.asarray(terminated) & alive
            new = env.dream.last_unlocks.cpu().numpy()  # (N, A); (N, 0) for a dream without achievement memory
            if new.shape[1]:
                unlocks[rows, t] = new & alive[:, None]
            alive &= ~np.asarray(terminated)
        env.close()
    return rewards, ends, unlocks
