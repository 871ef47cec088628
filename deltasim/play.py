"""Play Crafter inside the dream with the keyboard, watch an agent dream, or play the real env to compare.

A pygame window shows the frame scaled up (nearest neighbour) under a header with the step, the last
action, reward and return. Keys (Crafter's map): a/d/w/s move, space = do, tab = sleep, r/t/f/p place
stone/table/furnace/plant, 1-6 make wood/stone/iron pickaxe and wood/stone/iron sword; no key = noop.
Enter resets, `.` pauses, `,` starts/stops recording (MP4 in `record_dir`), Esc quits. Runs headless
with SDL's dummy video driver (`SDL_VIDEODRIVER=dummy`), which is how it is tested.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Iterable
from pathlib import Path

import gymnasium
import numpy as np

os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
import pygame  # noqa: E402

from deltasim.envs.crafter import ACTION_NAMES  # noqa: E402
from deltasim.video import write_video  # noqa: E402

CRAFTER_KEYS: dict[int, str] = {
    pygame.K_a: "move_left", pygame.K_d: "move_right", pygame.K_w: "move_up", pygame.K_s: "move_down",
    pygame.K_SPACE: "do", pygame.K_TAB: "sleep", pygame.K_r: "place_stone", pygame.K_t: "place_table",
    pygame.K_f: "place_furnace", pygame.K_p: "place_plant", pygame.K_1: "make_wood_pickaxe",
    pygame.K_2: "make_stone_pickaxe", pygame.K_3: "make_iron_pickaxe", pygame.K_4: "make_wood_sword",
    pygame.K_5: "make_stone_sword", pygame.K_6: "make_iron_sword",
}
"""pygame key -> Crafter action name."""

ATARI_KEYS: dict[int, str] = {
    pygame.K_SPACE: "FIRE", pygame.K_w: "UP", pygame.K_s: "DOWN", pygame.K_a: "LEFT", pygame.K_d: "RIGHT",
    pygame.K_q: "UPLEFT", pygame.K_e: "UPRIGHT", pygame.K_z: "DOWNLEFT", pygame.K_c: "DOWNRIGHT",
    pygame.K_i: "UPFIRE", pygame.K_k: "DOWNFIRE", pygame.K_j: "LEFTFIRE", pygame.K_l: "RIGHTFIRE",
}
"""pygame key -> Atari action meaning (the game's minimal action set keeps the ones it has)."""


def action_names_for(env_id: str) -> list[str]:
    """Names of an env's actions, by index: Crafter's, or the Atari game's minimal action set."""
    if env_id == "crafter":
        return list(ACTION_NAMES)
    from deltasim.envs import make_real_env

    env = make_real_env(env_id)
    try:
        return list(env.unwrapped.get_action_meanings())
    finally:
        env.close()

HEADER = 24  # pixels of status text above the frame

Agent = Callable[[np.ndarray], int]
"""An agent maps one uint8 (64, 64, 3) observation to an action; it may keep its own memory."""


class PlaySession:
    """One env on screen; `tick()` advances it by one step (a person's key, the agent, or noop)."""

    def __init__(self, env: gymnasium.Env, agent: Agent | None = None, scale: int = 8,
                 record_dir: str | Path = "recordings", seed: int | None = None,
                 action_names: list[str] | None = None) -> None:
        """`action_names` (default Crafter's) picks the key map: Crafter's, or Atari's for ALE meanings."""
        self.env, self.agent, self.scale = env, agent, scale
        self.record_dir = Path(record_dir)
        self.action_names = list(action_names or ACTION_NAMES)
        keys = CRAFTER_KEYS if self.action_names == list(ACTION_NAMES) else ATARI_KEYS
        self.actions = {key: self.action_names.index(name) for key, name in keys.items() if name in self.action_names}
        self.noop = next(i for i, name in enumerate(self.action_names) if name.lower() == "noop")
        self.paused = False
        self.quit = False
        self.recording: list[np.ndarray] | None = None
        self.saved: list[Path] = []
        self.pending: int | None = None
        self.obs, _ = env.reset(seed=seed)
        self.steps, self.episode_return, self.last_reward, self.last_action = 0, 0.0, 0.0, 0
        self.total_steps = 0  # env steps over all episodes of the session
        pygame.display.init()  # no pygame.init(): the audio mixer is not needed (and noisy headless)
        pygame.font.init()
        side = 64 * scale
        self.screen = pygame.display.set_mode((side, side + HEADER))
        pygame.display.set_caption("deltasim play")
        self.font = pygame.font.Font(None, 20)

    def handle_key(self, key: int) -> None:
        """React to one key press."""
        if key == pygame.K_ESCAPE:
            self.quit = True
        elif key == pygame.K_RETURN:
            self.reset()
        elif key == pygame.K_PERIOD:
            self.paused = not self.paused
        elif key == pygame.K_COMMA:
            self.toggle_recording()
        elif key in self.actions:
            self.pending = self.actions[key]

    def reset(self) -> None:
        """Start a new episode."""
        self.obs, info = self.env.reset()
        self.steps, self.episode_return, self.last_reward = 0, 0.0, 0.0
        if hasattr(self.agent, "reset"):
            self.agent.reset()
        if hasattr(self.agent, "observe_info"):
            self.agent.observe_info(info)

    def toggle_recording(self) -> None:
        """Start recording, or stop and write the recorded frames as MP4."""
        if self.recording is None:
            self.recording = [self.obs]
            return
        frames, self.recording = np.stack(self.recording), None
        path = self.record_dir / f"recording_{time.strftime('%Y%m%d_%H%M%S')}_{len(self.saved)}.mp4"
        self.saved.append(write_video(frames, path, fps=15, scale=4))

    def tick(self) -> None:
        """One step of the env unless paused; resets after an episode ends."""
        if self.paused:
            return
        if self.agent is not None:
            action = int(self.agent(self.obs))
        else:
            action = self.pending if self.pending is not None else self.noop
        self.pending = None
        self.obs, reward, terminated, truncated, info = self.env.step(action)
        if hasattr(self.agent, "observe_info"):
            self.agent.observe_info(info)
        self.steps += 1
        self.total_steps += 1
        self.last_action, self.last_reward = action, float(reward)
        self.episode_return += float(reward)
        if self.recording is not None:
            self.recording.append(self.obs)
        if terminated or truncated:
            self.reset()

    def draw(self) -> None:
        """Blit the current frame and the header."""
        self.screen.fill((0, 0, 0))
        text = (f"step {self.steps}  {self.action_names[self.last_action]}  r {self.last_reward:+.1f}  "
                f"return {self.episode_return:.1f}{'  PAUSED' if self.paused else ''}"
                f"{'  REC' if self.recording is not None else ''}")
        self.screen.blit(self.font.render(text, True, (255, 255, 255)), (4, 4))
        frame = pygame.surfarray.make_surface(np.ascontiguousarray(self.obs.transpose(1, 0, 2)))
        side = 64 * self.scale
        self.screen.blit(pygame.transform.scale(frame, (side, side)), (0, HEADER))
        pygame.display.flip()

    @property
    def video_driver(self) -> str:
        """SDL's video driver (`x11`, `wayland`, `cocoa`, `windows`, ...; `offscreen` / `dummy` without a display)."""
        return pygame.display.get_driver()

    @property
    def headless(self) -> bool:
        """True when SDL runs without a display, so nobody can see the window or press a key."""
        return self.video_driver in ("offscreen", "dummy")

    def close(self) -> None:
        """Close the window without running."""
        pygame.quit()

    def run(self, fps: float = 5.0, max_frames: int | None = None, keys: Iterable[int] | None = None) -> int:
        """The loop: events, tick, draw at `fps`. `keys` scripts one key press per frame (None = no key).

        Returns the number of frames shown.
        """
        clock = pygame.time.Clock()
        scripted = iter(keys) if keys is not None else None
        frames = 0
        while not self.quit and (max_frames is None or frames < max_frames):
            if scripted is not None:
                key = next(scripted, pygame.K_ESCAPE)
                if key is not None:
                    pygame.event.post(pygame.event.Event(pygame.KEYDOWN, key=key))
            for event in pygame.event.get():
                if event.type == pygame.QUIT:
                    self.quit = True
                elif event.type == pygame.KEYDOWN:
                    self.handle_key(event.key)
            if self.quit:
                break
            self.tick()
            self.draw()
            frames += 1
            if fps > 0:
                clock.tick(fps)
        if self.recording is not None:
            self.toggle_recording()
        pygame.quit()
        return frames
