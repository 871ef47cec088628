"""Open-loop rollout fidelity: does the dream beat "nothing moves" on real held-out data?

From real segments of an episode store (the test split: worlds never trained on), the dream is primed with
the real burn-in (`reset(options={"starts": ...})`) and then fed the real future actions for `horizon`
steps. Per horizon h the imagined frame is compared with the real one (MSE on [0, 1] pixels) beside two
trivial predictors on the same frames: the last real context frame (copy) and the training data's mean
frame. Imagined rewards and terminations are scored against the real ones: a reward event is |r| > 0.05
with its sign; a termination counts as found when the dream ends within one step of the real end.
Intervals are percentile bootstraps over segments.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch
from einops import rearrange
from gymnasium.vector import AutoresetMode
from PIL import Image

from deltasim.data.store import EpisodeStore
from deltasim.data.unlocks import NUM_ACHIEVEMENTS, segment_bits
from deltasim.dream.dream_env import DreamVectorEnv
from deltasim.dream.starts import StartBank, StartContexts
from deltasim.eval.event_recall import first_end_hits, reward_events

ACHIEVEMENT_EVENT = 0.5
"""A reward above this is an achievement unlock (+1 in Crafter, with or without a 0.1 health change)."""
HORIZONS = (1, 2, 5, 10, 15)
"""Horizons reported by default."""


@dataclass
class RealSegments:
    """S real segments: burn_in transitions of context, then up to `horizon` future steps."""

    frames: torch.Tensor  # (S, n+1+H, 64, 64, 3) uint8; frames[:, n] is the last context frame
    actions: torch.Tensor  # (S, n+H) int64; actions[:, j] is taken in frames[:, j]
    rewards: torch.Tensor  # (S, n+H) float32; reward of transition j -> j+1
    terminated: torch.Tensor  # (S, n+H) bool; transition j -> j+1 ends the episode by death
    valid: torch.Tensor  # (S, n+1+H) bool; False past the episode's last frame
    burn_in: int
    unlocked: torch.Tensor | None = None  # (S, n+1, A) bool achievements unlocked before each context frame's
    # action, where the store records unlock steps (read by world models with achievement memory)
    episode_ids: np.ndarray | None = None  # (S,) int64 store id of each segment's episode
    first_steps: np.ndarray | None = None  # (S,) int64 episode step of each segment's first context frame

    @property
    def horizon(self) -> int:
        """H: future steps per segment."""
        return self.actions.shape[1] - self.burn_in

    def select(self, index: np.ndarray) -> RealSegments:
        """The segments at `index` (S',), every per-segment field included."""
        rows = np.asarray(index, dtype=np.int64)

        def part(x):  # tensors and numpy arrays alike; None stays None
            return None if x is None else x[rows if isinstance(x, np.ndarray) else torch.from_numpy(rows)]

        return RealSegments(part(self.frames), part(self.actions), part(self.rewards), part(self.terminated),
                            part(self.valid), self.burn_in, part(self.unlocked), part(self.episode_ids),
                            part(self.first_steps))

    def starts(self) -> StartContexts:
        """The real burn-in contexts (n transitions, n + 1 frames) the dream starts from, with their rewards (the
        pay a `frames_given_pay` dream is primed with; repeat events are not recorded here)."""
        n = self.burn_in
        return StartContexts(self.frames[:, : n + 1].contiguous(), self.actions[:, :n].contiguous(),
                             torch.ones(len(self.frames), n + 1, dtype=torch.bool), self.unlocked,
                             self.rewards[:, :n].contiguous())


def sample_segments(store: EpisodeStore, split: str, num: int, burn_in: int, horizon: int,
                    seed: int = 0) -> RealSegments:
    """`num` segments with a start drawn uniformly over every (episode, step) that leaves a full burn-in; the
    future may run past the episode's end (those steps are invalid and carry the end)."""
    rng = np.random.default_rng(seed)
    ids, lengths = store.episode_lengths(split)  # frames per episode
    if len(ids) == 0:
        raise ValueError(f"{store.root}: no {split} episodes")
    room = np.maximum(lengths - burn_in - 1, 0)  # valid positions of the last context frame past burn_in
    if room.sum() == 0:
        raise ValueError(f"{store.root}: no {split} episode has more than {burn_in + 1} frames")
    picks = rng.choice(len(ids), size=num, p=room / room.sum())
    t_total = burn_in + 1 + horizon
    frames = torch.zeros(num, t_total, 64, 64, 3, dtype=torch.uint8)
    actions = torch.zeros(num, t_total - 1, dtype=torch.long)
    rewards = torch.zeros(num, t_total - 1)
    terminated = torch.zeros(num, t_total - 1, dtype=torch.bool)
    valid = torch.zeros(num, t_total, dtype=torch.bool)
    unlocked = torch.zeros(num, burn_in + 1, NUM_ACHIEVEMENTS, dtype=torch.bool)
    known = True
    first_steps = np.zeros(num, dtype=np.int64)
    for s, e in enumerate(picks):
        start = int(rng.integers(0, room[e]))  # first context frame
        first_steps[s] = start
        stop = min(start + t_total, int(lengths[e]))
        data = store.read(int(ids[e]), start, stop)
        m = stop - start
        frames[s, :m] = torch.from_numpy(np.ascontiguousarray(data["frames"]))
        frames[s, m:] = frames[s, m - 1]  # after the end: repeat the last frame (masked anyway)
        valid[s, :m] = True
        k = min(m, t_total - 1)  # transitions inside the segment
        actions[s, :k] = torch.from_numpy(data["actions"][:k].astype(np.int64))
        rewards[s, :k] = torch.from_numpy(data["rewards"][:k].astype(np.float32))
        terminated[s, :k] = torch.from_numpy(data["terminated"][:k].astype(bool))
        steps = store.info(int(ids[e])).unlock_steps
        known = known and steps is not None
        if steps is not None:
            unlocked[s] = torch.from_numpy(segment_bits(steps, start, burn_in + 1)[0])
    return RealSegments(frames, actions, rewards, terminated, valid, burn_in, unlocked if known else None,
                        np.asarray(ids)[picks].astype(np.int64), first_steps)


def mean_frame(store: EpisodeStore, split: str = "train", num: int = 2000, seed: int = 0) -> torch.Tensor:
    """(64, 64, 3) float mean in [0, 1] of `num` frames drawn uniformly from `split`."""
    rng = np.random.default_rng(seed)
    ids, lengths = store.episode_lengths(split)
    if len(ids) == 0:
        raise ValueError(f"{store.root}: no {split!r} episodes to take the mean frame baseline from "
                         f"(collect some with `python -m deltasim collect --split {split}`)")
    picks = rng.choice(len(ids), size=num, p=lengths / lengths.sum())
    total = torch.zeros(64, 64, 3, dtype=torch.float64)
    for e in picks:
        t = int(rng.integers(0, lengths[e]))
        total += torch.from_numpy(np.asarray(store.read(int(ids[e]), t, t + 1)["frames"][0])).double()
    return (total / num / 255.0).float()


@dataclass
class RolloutFidelity:
    """What `rollout_fidelity` measured; `frame_mse[name][h]` = (mean, low, high) over segments."""

    horizons: tuple[int, ...]
    frame_mse: dict[str, dict[int, tuple[float, float, float]]]
    """`dream`, `tokenizer_open_loop` (true tokens, see `true_token_rollout`), `copy_last_frame`, `mean_frame`
    -> horizon -> (mean, 2.5%, 97.5%)."""
    rewards: dict[str, float]
    """Reward-event precision / recall overall and by sign, and the counts behind them."""
    terminations: dict[str, float]
    """Termination precision / recall within one step, and the counts behind them."""
    segments: int
    dream_frames: torch.Tensor = field(repr=False)
    """(S, H, 64, 64, 3) uint8 imagined frames (for the PNG)."""

    def summary(self) -> dict[str, float]:
        """Flat figures for logging: `mse_h{h}/{name}`, `reward/...`, `termination/...`."""
        out = {f"mse_h{h}/{name}": v[h][0] for name, v in self.frame_mse.items() for h in self.horizons}
        out.update({f"reward/{k}": v for k, v in self.rewards.items()})
        out.update({f"termination/{k}": v for k, v in self.terminations.items()})
        return out

    def to_json(self) -> dict:
        """JSON-ready figures (intervals as [mean, low, high])."""
        return {
            "segments": self.segments,
            "frame_mse": {name: {str(h): list(v[h]) for h in self.horizons} for name, v in self.frame_mse.items()},
            "rewards": self.rewards,
            "terminations": self.terminations,
        }


def bootstrap(values: np.ndarray, rng: np.random.Generator, rounds: int = 1000) -> tuple[float, float, float]:
    """(mean, 2.5% and 97.5% percentiles of bootstrap means) of a 1-D array."""
    if len(values) == 0:
        return float("nan"), float("nan"), float("nan")
    means = values[rng.integers(0, len(values), size=(rounds, len(values)))].mean(axis=1)
    return float(values.mean()), float(np.percentile(means, 2.5)), float(np.percentile(means, 97.5))


def _ratio(num: int, den: int) -> float:
    return num / den if den else float("nan")


def reward_detection(imagined: np.ndarray, real: np.ndarray, valid: np.ndarray) -> dict[str, float]:
    """Precision/recall of imagined reward events against real ones (same step, same sign), (S, H) arrays;
    `*_recall_h1`: the recall at the first step alone, whose context is all real (the head's own quality);
    `achievement_*`: rewards above `ACHIEVEMENT_EVENT` alone (real vs imagined counts: are unlocks paid as
    often as the real game pays them under these actions?); `return_real` / `return_imagined`: the summed
    reward per segment, averaged (what an agent would be paid for these actions)."""
    out: dict[str, float] = {}
    real_ach, dream_ach = (real > ACHIEVEMENT_EVENT) & valid, (imagined > ACHIEVEMENT_EVENT) & valid
    out["achievement_real"], out["achievement_imagined"] = float(real_ach.sum()), float(dream_ach.sum())
    out["achievement_recall"] = _ratio(int((real_ach & dream_ach).sum()), int(real_ach.sum()))
    out["return_real"] = float((real * valid).sum(axis=1).mean()) if len(real) else float("nan")
    out["return_imagined"] = float((imagined * valid).sum(axis=1).mean()) if len(real) else float("nan")
    for name, sign in (("positive", 1.0), ("negative", -1.0)):
        real_ev, dream_ev = reward_events(real, sign, valid), reward_events(imagined, sign, valid)
        hits = int((real_ev & dream_ev).sum())
        out[f"{name}_real"], out[f"{name}_imagined"] = float(real_ev.sum()), float(dream_ev.sum())
        out[f"{name}_recall"], out[f"{name}_precision"] = _ratio(hits, int(real_ev.sum())), \
            _ratio(hits, int(dream_ev.sum()))
        out[f"{name}_hits"] = float(hits)
        first = real_ev[:, 0]  # the first imagined step, from an all-real context: the head without dream drift
        out[f"{name}_real_h1"] = float(first.sum())
        out[f"{name}_recall_h1"] = _ratio(int((first & dream_ev[:, 0]).sum()), int(first.sum()))
    hits = out["positive_hits"] + out["negative_hits"]
    out["recall"] = _ratio(int(hits), int(out["positive_real"] + out["negative_real"]))
    out["precision"] = _ratio(int(hits), int(out["positive_imagined"] + out["negative_imagined"]))
    return out


def termination_detection(imagined: np.ndarray, real: np.ndarray, valid: np.ndarray) -> dict[str, float]:
    """Precision/recall of the first imagined end within one step of the real end, (S, H) bool arrays."""
    real_any, _, dream_any, hit = first_end_hits(imagined, real, valid)
    hits = int(hit.sum())
    return {"real": float(real_any.sum()), "imagined": float(dream_any.sum()), "hits": float(hits),
            "recall": _ratio(hits, int(real_any.sum())), "precision": _ratio(hits, int(dream_any.sum()))}


@torch.no_grad()
def true_token_rollout(tokenizer, segments: RealSegments, device: str | torch.device = "cpu",
                       batch: int = 256) -> torch.Tensor:
    """The tokenizer alone, open loop: each future frame decoded from the *real* transition's Δ-tokens but the
    previously *decoded* frame, as the dream's decoder is used: (S, H, 64, 64, 3) float in [0, 1]. Its error
    is the dream's decoder drift without any world-model error."""
    n, horizon = segments.burn_in, segments.horizon
    tokenizer = tokenizer.eval()
    out = []
    for lo in range(0, len(segments.frames), batch):
        real = rearrange(segments.frames[lo:lo + batch], "s t h w c -> s t c h w").to(device).float() / 255.0
        actions = segments.actions[lo:lo + batch].to(device)
        prev, decoded = real[:, n], []
        for h in range(horizon):
            a = actions[:, n + h]
            q = tokenizer.encode(real[:, n + h], a, real[:, n + h + 1]).q
            prev = tokenizer.decode(prev, a, q, clamp=True)
            decoded.append(prev.float().cpu())
        out.append(rearrange(torch.stack(decoded, 1), "s t c h w -> s t h w c"))
    return torch.cat(out)


@torch.no_grad()
def rollout_fidelity(tokenizer, world_model, segments: RealSegments, mean: torch.Tensor,
                     horizons: tuple[int, ...] = HORIZONS, device: str | torch.device = "cpu",
                     seed: int = 0, batch: int = 256, temperature: float = 1.0,
                     tokenizer_row: bool = True) -> RolloutFidelity:
    """Open-loop dream of every segment (real burn-in, then its real actions) against the real future;
    `temperature` is the dream's Delta-token sampling temperature (0: greedy); `tokenizer_row` adds the
    tokenizer-alone open loop (`true_token_rollout`)."""
    n, horizon = segments.burn_in, segments.horizon
    if max(horizons) > horizon:
        raise ValueError(f"horizons {horizons} exceed the segments' horizon {horizon}")
    starts = segments.starts()
    dreams, d_rewards, d_ends = [], [], []
    for lo in range(0, len(starts), batch):
        rows = torch.arange(lo, min(lo + batch, len(starts)))
        chunk = starts.select(rows)
        env = DreamVectorEnv(tokenizer, world_model, StartBank(chunk), num_envs=len(rows),
                             device=device, horizon=horizon + 1, autoreset_mode=AutoresetMode.DISABLED,
                             tensor_mode=True, render_mode=None, temperature=temperature)
        env.reset(seed=seed + lo, options={"starts": chunk})
        frames, rewards, ends = [], [], []
        with env.cnn_layout():
            for h in range(horizon):
                obs, rew, term, _, _ = env.step(segments.actions[rows, n + h].to(env.device))
                frames.append(obs.cpu())
                rewards.append(rew.float().cpu())
                ends.append(term.cpu())
        env.close()
        dreams.append(torch.stack(frames, 1))
        d_rewards.append(torch.stack(rewards, 1))
        d_ends.append(torch.stack(ends, 1))
    dream = torch.cat(dreams)  # (S, H, 64, 64, 3) uint8
    real = segments.frames[:, n + 1:].float() / 255.0  # (S, H, 64, 64, 3)
    valid = segments.valid[:, n + 1:]  # (S, H)
    predictors = {
        "dream": dream.float() / 255.0,
        "copy_last_frame": segments.frames[:, n:n + 1].float().expand_as(real) / 255.0,
        "mean_frame": mean.to(real.dtype).expand_as(real),
    }
    if tokenizer_row:
        predictors["tokenizer_open_loop"] = true_token_rollout(tokenizer, segments, device, batch)
    rng = np.random.default_rng(seed)
    frame_mse: dict[str, dict[int, tuple[float, float, float]]] = {}
    for name, pred in predictors.items():
        per = ((pred - real) ** 2).mean(dim=(2, 3, 4)).numpy()  # (S, H)
        frame_mse[name] = {h: bootstrap(per[valid[:, h - 1].numpy(), h - 1], rng) for h in horizons}
    future = slice(n, n + horizon)
    valid_steps = segments.valid[:, n:n + horizon].numpy()  # the step starts on a real frame
    rewards = reward_detection(torch.cat(d_rewards).numpy(), segments.rewards[:, future].numpy(), valid_steps)
    ends = termination_detection(torch.cat(d_ends).numpy(), segments.terminated[:, future].numpy(), valid_steps)
    return RolloutFidelity(tuple(horizons), frame_mse, rewards, ends, len(starts), dream)


def save_strips(segments: RealSegments, fidelity: RolloutFidelity, path, rows: int = 6) -> None:
    """PNG: for `rows` segments, the real future (top) over the dream (bottom), one column per step."""
    n = segments.burn_in
    real = segments.frames[:rows, n + 1:]  # (R, H, 64, 64, 3)
    dream = fidelity.dream_frames[:rows]
    grid = torch.stack([real, dream], dim=1)  # (R, 2, H, 64, 64, 3)
    image = rearrange(grid, "r k t h w c -> (r k h) (t w) c").numpy()
    Image.fromarray(np.ascontiguousarray(image)).resize((image.shape[1] * 2, image.shape[0] * 2),
                                                         Image.NEAREST).save(path)
