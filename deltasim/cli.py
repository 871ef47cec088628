"""`python -m deltasim <command>`: one dataclass per subcommand, parsed with tyro.

Add a command by writing a dataclass with a docstring, documented fields and a `run() -> int` method,
and adding it to `COMMANDS`.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import tyro


@dataclass
class Collect:
    """Collect experience from a real env into an episode store (uniform random actions, or an agent's with
    `--epsilon` < 1 and `--agent-ckpt`) and print its score (Crafter score for crafter; mean return and
    human-normalised score for atari:<Game>)."""

    out: Path
    """Episode store folder (created if absent; an existing store is appended to)."""
    env: str = "crafter"
    """Real env name (see deltasim.envs.known_env_names)."""
    steps: int = 10_000
    """Real env steps to collect, all envs together (rounded up to a multiple of --num-envs)."""
    num_envs: int = 4
    """Envs stepped in lock-step."""
    split: Literal["train", "test"] = "train"
    """Store split to write to."""
    seed: int = 0
    """Seed of the env worlds and of the policy."""
    vectorization: Literal["sync", "async"] = "sync"
    """`sync`: envs in this process; `async`: one worker process per env."""
    epsilon: float = 1.0
    """Probability of a uniform random action per env and step; below 1 the other actions come from the native
    actor-critic of `--agent-ckpt` (sampled at temperature 1)."""
    agent_ckpt: Path | None = None
    """Checkpoint whose actor-critic acts when `--epsilon` < 1 (e.g. the shipped one)."""
    burst_length: int = 0
    """Random bursts (`deltasim.data.policies.RandomBursts`, needs `--epsilon` < 1): while following the agent,
    each env starts a burst of this many uniform random actions with probability `--burst-rate` per step
    (0: no bursts)."""
    burst_rate: float = 0.0
    """Probability per step and env of starting a random burst of `--burst-length` actions."""
    craft_prob: float = 0.0
    """Beyond the paper (crafter): per-step probability of making a wood tool where the game allows one (a table
    next to the player, wood in hand; `deltasim.data.tool_crafts.ToolCrafts`) instead of the policy's action,
    so the store holds tools made (0: never)."""
    threads: int | None = None
    """torch intra-op threads of the agent (default: the cores not busy with other work; README "Threads")."""
    length: int | None = None
    """Episode time limit (env default if unset). crafter: env steps (default 10000); atari:<Game>: raw
    frames since the game reset, 4 per agent step, no-ops included (the env's `max_raw_frames`; default
    20000)."""
    progress: bool = True
    """Show a progress bar."""
    flush_every: int = 512
    """Also write the running episodes (as incomplete) every that many steps, all envs together, so a kill
    loses at most that many steps: finished episodes are in the store, running ones up to the last write
    as incomplete episodes (0: write running episodes only at the end). Each write rewrites the running
    episodes' files: every 512 steps made a 2 000-step random Crafter collection ~1.6x slower."""
    report_json: Path | None = None
    """Also write the collection report as JSON to this file."""

    def run(self) -> int:
        """Collect, print the report; returns the exit code."""
        from deltasim.data.collector import Collector
        from deltasim.data.policies import RandomPolicy
        from deltasim.data.store import EpisodeStore
        from deltasim.envs import make_real_vector_env, split_env_kwargs

        if self.flush_every < 0:
            raise SystemExit(f"--flush-every must be >= 0, got {self.flush_every}")
        if self.steps <= 0 or self.num_envs <= 0:
            raise SystemExit(f"--steps and --num-envs must be positive, got {self.steps} and {self.num_envs}")
        if not 0.0 <= self.epsilon <= 1.0:
            raise SystemExit(f"--epsilon must be in [0, 1], got {self.epsilon}")
        if self.epsilon < 1.0 and self.agent_ckpt is None:
            raise SystemExit(f"--epsilon {self.epsilon} < 1 needs an agent to follow: pass --agent-ckpt PATH")
        if self.length is not None and self.length <= 0:
            raise SystemExit(f"--length must be positive, got {self.length}")
        if self.burst_length < 0 or not 0.0 <= self.burst_rate <= 1.0:
            raise SystemExit(
                f"--burst-length must be >= 0 and --burst-rate in [0, 1], got {self.burst_length}, {self.burst_rate}"
            )
        if (self.burst_length > 0) != (self.burst_rate > 0):
            raise SystemExit("--burst-length and --burst-rate go together: set both or neither")
        if self.burst_length > 0 and self.epsilon == 1.0:
            raise SystemExit("random bursts interrupt an agent: pass --epsilon < 1 and --agent-ckpt PATH")
        if not 0.0 <= self.craft_prob <= 1.0:
            raise SystemExit(f"--craft-prob must be in [0, 1], got {self.craft_prob}")
        if self.craft_prob > 0 and self.env != "crafter":
            raise SystemExit(f"--craft-prob makes Crafter's wood tools: it needs --env crafter, got {self.env!r}")
        # the store split is only where episodes go: every env follows its train protocol
        env_kwargs = split_env_kwargs(self.env, "train", self.length)  # atari: --length is max_raw_frames
        try:
            envs = make_real_vector_env(
                self.env, self.num_envs, seed=self.seed, vectorization_mode=self.vectorization, **env_kwargs
            )
        except ValueError as error:  # a bad env name or --length (e.g. Atari's limit is above 30 no-ops)
            raise SystemExit(f"collect: {error}") from error
        try:
            frame_shape = tuple(envs.single_observation_space.shape)
            num_actions = int(envs.single_action_space.n)
            store = EpisodeStore.create(
                self.out, env_id=self.env, exist_ok=True, frame_shape=frame_shape, num_actions=num_actions
            )
            policy = RandomPolicy(num_actions, seed=self.seed)
            if self.epsilon < 1.0:
                from deltasim.data.policies import EpsilonGreedy
                from deltasim.dream.registration import resolve_checkpoint
                from deltasim.training.agents import native_agent_from_checkpoint

                agent = native_agent_from_checkpoint(resolve_checkpoint(self.agent_ckpt, self.env), seed=self.seed)
                policy = EpsilonGreedy(agent.policy, self.epsilon, num_actions, seed=self.seed)
                if self.burst_length > 0:
                    from deltasim.data.policies import RandomBursts

                    policy = RandomBursts(policy, self.burst_rate, self.burst_length, num_actions, seed=self.seed + 1)
            if self.craft_prob > 0:
                from deltasim.data.tool_crafts import ToolCrafts

                policy = ToolCrafts(policy, self.craft_prob, seed=self.seed + 2)
            flush = self.flush_every if self.flush_every > 0 else None
            report = Collector(envs, store, split=self.split, flush_every=flush).collect(
                policy, num_steps=self.steps, progress=self.progress
            )
        finally:
            envs.close()
        print(report.format())
        print(
            f"store {self.out}: {store.num_episodes(self.split)} episodes, "
            f"{store.num_frames(self.split)} frames in split {self.split!r}"
        )
        if self.report_json is not None:
            self.report_json.parent.mkdir(parents=True, exist_ok=True)
            self.report_json.write_text(json.dumps(report.to_dict(), indent=1))
        return 0


@dataclass
class Play:
    """Play inside the dream with the keyboard (or watch the agent dream, or play the real env): Crafter, or the
    Atari game of an Atari checkpoint (keys: space fire, w/a/s/d, q/e/z/c diagonals, i/j/k/l move + fire)."""

    ckpt: Path | None = None
    """Checkpoint to dream with (default: the shipped one)."""
    agent: bool = False
    """Let the checkpoint's actor-critic act instead of the keyboard."""
    real: bool = False
    """Play the real Crafter env instead of the dream, for comparison."""
    fps: float = 5.0
    """Steps per second."""
    scale: int = 8
    """Window scale (64 px frames)."""
    device: str = "cpu"
    """Device of the world model."""
    threads: int | None = None
    """torch intra-op threads (default: the cores not busy with other work; see the README's "Threads" note)."""
    seed: int | None = None
    """Seed of the first episode."""
    record_dir: Path = Path("recordings")
    """Where `,` recordings go."""
    max_frames: int | None = None
    """Stop after this many frames (default: until Esc or the window closes; required without a display)."""
    record: bool = False
    """Record from the first frame (as pressing `,`); the MP4 is written when the session ends."""

    def run(self) -> int:
        """Open the window and play."""
        import gymnasium as gym

        import deltasim  # noqa: F401  (registers the dream env)
        from deltasim.dream.registration import resolve_checkpoint
        from deltasim.envs import make_real_env
        from deltasim.play import PlaySession, action_names_for

        if self.max_frames is not None and self.max_frames < 1:
            raise ValueError(f"--max-frames must be >= 1, got {self.max_frames}")
        ckpt = None if self.real and not self.agent and self.ckpt is None else resolve_checkpoint(self.ckpt, None)
        env_id = "crafter" if ckpt is None else ckpt.env_id  # the game comes from the checkpoint
        if self.real:
            env = make_real_env(env_id)
        else:
            dream_id = "DeltaIris-Crafter-v0" if env_id == "crafter" else "DeltaIris-Atari-v0"
            env = gym.make(dream_id, ckpt=ckpt, device=self.device)
        agent = None
        if self.agent:
            from deltasim.training.agents import native_agent_from_checkpoint

            agent = native_agent_from_checkpoint(ckpt, self.device)
        session = PlaySession(env, agent=agent, scale=self.scale, record_dir=self.record_dir, seed=self.seed,
                              action_names=action_names_for(env_id))
        if session.headless:
            driver = session.video_driver
            if self.max_frames is None:
                session.close()
                raise ValueError(
                    f"no display (SDL video driver {driver!r}): nothing would be seen and the session "
                    "would never end; run it where a display is, or pass --max-frames N (with --agent --record to "
                    "write an MP4 headless)"
                )
            print(f"no display (SDL video driver {driver!r}): running {self.max_frames} frames "
                  "headless", file=sys.stderr)
        if self.record:
            session.toggle_recording()
        session.run(fps=self.fps, max_frames=self.max_frames)
        for path in session.saved:
            print(f"saved {path}")
        return 0


@dataclass
class Video:
    """Write a dream video: real vs dream side by side, a grid of dreams, or the disentanglement figure."""

    out: Path
    """Output file, .mp4 or .gif."""
    ckpt: Path | None = None
    """Checkpoint (default: the shipped one)."""
    kind: Literal["compare", "grid", "disentangle"] = "compare"
    """compare: real | dream from the same start and actions; grid: n dreams from one start;
    disentangle: transformer Δ-tokens | uniformly random Δ-tokens."""
    steps: int = 60
    """Dreamed steps after the burn-in."""
    burn_in: int = 5
    """Real transitions that prime the world model."""
    n: int = 4
    """Dreams in the grid."""
    seed: int = 0
    """Seed of the real rollout and of the dream."""
    fps: int = 15
    """Frames per second of the video."""
    scale: int = 4
    """Upscaling of the 64 px frames."""
    device: str = "cpu"
    """Device of the world model."""
    threads: int | None = None
    """torch intra-op threads (default: the cores not busy with other work; see the README's "Threads" note)."""

    def run(self) -> int:
        """Render and write the video."""
        from deltasim.video import make_video

        if self.out.suffix.lower() not in (".mp4", ".gif"):  # before minutes of rendering
            raise ValueError(f"--out {self.out} must end in .mp4 or .gif")
        if self.steps < 1 or self.n < 1 or self.burn_in < 1 or self.fps < 1 or self.scale < 1:
            raise ValueError("--steps, --n, --burn-in, --fps and --scale must be >= 1")
        print(f"rendering {self.kind} video of {self.steps} dreamed steps (seconds to a minute on 2 CPU cores) ...",
              flush=True)

        path, frames = make_video(self.ckpt, self.out, self.kind, self.steps, self.burn_in, self.n, self.seed,
                                  self.fps, self.scale, self.device)
        print(f"wrote {path} ({frames} frames)")
        return 0


@dataclass
class Dream:
    """Step a batch of dreams with random actions (or the checkpoint's agent) and report what happened."""

    ckpt: Path | None = None
    """Checkpoint (default: the shipped one)."""
    num_envs: int = 16
    """Dreams stepped together."""
    steps: int = 100
    """Steps per dream."""
    agent: bool = False
    """Act with the checkpoint's actor-critic instead of uniform random actions."""
    horizon: int = 1000
    """Dream episodes are truncated after this many steps."""
    device: str = "cpu"
    """Device of the world model."""
    threads: int | None = None
    """torch intra-op threads (default: the cores not busy with other work; see the README's "Threads" note)."""
    seed: int = 0
    """Seed of the dreams and the random actions."""
    progress: bool = True
    """Show a progress bar over the dreamed steps."""

    def run(self) -> int:
        """Dream and print returns, episode ends and imagined frames/s."""
        import time

        import numpy as np
        from tqdm import tqdm

        from deltasim.dream.registration import make_dream_vector_env, resolve_checkpoint

        if self.steps < 1 or self.num_envs < 1 or self.horizon < 1:
            raise ValueError(
                f"--steps, --num-envs and --horizon must be >= 1, got {self.steps}, {self.num_envs}, {self.horizon}"
            )
        ckpt = resolve_checkpoint(self.ckpt, None)  # any env: the game comes from the checkpoint
        env = make_dream_vector_env(ckpt, num_envs=self.num_envs, device=self.device, horizon=self.horizon,
                                    env_id=None)
        obs, info = env.reset(seed=self.seed)
        rng = np.random.default_rng(self.seed)
        policy = None
        if self.agent:
            from deltasim.training.agents import native_agent_from_checkpoint

            policy = native_agent_from_checkpoint(ckpt, self.device).policy
            policy.observe_infos(info)
        returns, ends, running, total = [], 0, np.zeros(self.num_envs), 0.0
        start = time.perf_counter()
        for _ in tqdm(range(self.steps), desc=f"dreaming {self.num_envs} envs", disable=not self.progress):
            actions = policy(obs) if policy is not None else rng.integers(0, env.num_actions, self.num_envs)
            obs, rewards, terminated, truncated, info = env.step(actions)
            running += rewards
            total += float(rewards.sum())
            done = terminated | truncated
            ends += int(done.sum())
            returns += running[done].tolist()
            running[done] = 0.0
            if policy is not None and done.any():
                policy.reset(np.flatnonzero(done))
            if policy is not None:
                policy.observe_infos(info)
        seconds = time.perf_counter() - start
        print(f"dreamed {self.num_envs} x {self.steps} steps with {'the agent' if policy else 'random actions'} "
              f"from {ckpt.path}: {self.num_envs * self.steps / seconds:.1f} imagined frames/s")
        print(f"episodes ended: {ends}; mean imagined return of ended episodes: "
              f"{np.mean(returns) if returns else float('nan'):.2f}; mean reward per step: "
              f"{total / (self.num_envs * self.steps):.3f}")
        return 0


COMMANDS: dict[str, type] = {"collect": Collect, "play": Play, "video": Video, "dream": Dream}
"""Subcommand name -> its dataclass (with a `run() -> int` method)."""


def main(argv: Sequence[str] | None = None) -> int:
    """Parse `argv` (default: sys.argv[1:]) into a subcommand and run it; returns the exit code.

    Errors the user can fix (a missing or bad checkpoint or store, a bad value, an unwritable path) are one
    line on stderr naming the culprit and exit code 2, not a traceback."""
    from deltasim.checkpoint import CheckpointError
    from deltasim.data.store import StoreError

    command = tyro.extras.subcommand_cli_from_dict(
        COMMANDS, prog="python -m deltasim", args=None if argv is None else list(argv)
    )
    name = next(k for k, v in COMMANDS.items() if isinstance(command, v))
    if hasattr(command, "threads"):
        from deltasim.threads import apply_threads

        try:
            apply_threads(command.threads)  # None: the cores other work leaves free (deltasim/threads.py)
        except ValueError as err:
            print(f"deltasim {name}: {err}", file=sys.stderr)
            return 2
    try:
        return command.run()
    except (CheckpointError, StoreError, ValueError, OSError) as err:
        print(f"deltasim {name}: {err}", file=sys.stderr)
        return 2
