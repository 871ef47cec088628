"""Which achievements does a checkpoint's dream pay, against what the real game paid from the same starts?

    .venv/bin/python benchmarks/dream_unlocks.py CKPT --store STORE [--segments 512] [--first-id N] [--envs 64]
        [--out benchmarks/results/dream_unlocks.json]

For world models with achievement memory. From `--segments` real starts of `--store`'s train split (5 real
transitions of burn-in; only episodes with id >= `--first-id`, e.g. a Dyna run's own episodes), 15 steps each,
counted up to the first end and per achievement:

- `real`: what the real episode unlocked in its next 15 steps (the collecting policy's actions; from the
  store's unlock steps);
- `dream_real_actions`: what the dream unlocked when fed those same actions (open loop);
- `dream_agent`: what the dream unlocked with the checkpoint's actor-critic acting (temperature 1, burned in on
  the real context, as the actor-critic trainer does): what the agent is paid for in imagination.

If the agent collected the store's episodes, `real` is what it earns in the game from those starts and
`dream_agent` what its dream pays it; the gap by achievement is where the dream teaches something the game does
not pay (the "imagined / real reward per step" of a Dyna run, broken down). The summed reward per 100 episodes and
its health part (reward minus unlocks) are reported beside the unlocks.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

from deltasim.checkpoint import load_checkpoint
from deltasim.data.store import EpisodeStore
from deltasim.data.unlocks import ACHIEVEMENTS, segment_bits
from deltasim.dream.registration import make_dream_vector_env
from deltasim.eval.rollout_fidelity import sample_segments
from deltasim.training.agents import native_agent_from_checkpoint

RESULTS = Path(__file__).parent / "results"


def real_unlocks(store: EpisodeStore, segments, horizon: int) -> tuple[np.ndarray, np.ndarray]:
    """(S, A) unlocks and (S,) summed rewards of the real futures, over valid steps up to the first end."""
    n, total = segments.burn_in, np.zeros((len(segments.episode_ids), len(ACHIEVEMENTS)))
    paid = np.zeros(len(segments.episode_ids))
    for s, (episode_id, first) in enumerate(zip(segments.episode_ids, segments.first_steps, strict=True)):
        steps = store.info(int(episode_id)).unlock_steps
        unlocks = segment_bits(steps, int(first) + n, horizon)[1]  # (H, A): unlocked by future action h
        live = segments.valid[s, n + 1 : n + 1 + horizon].numpy()  # the transition exists
        ends = segments.terminated[s, n : n + horizon].numpy()
        before_end = (np.cumsum(ends) - ends) == 0  # up to and including the first end
        total[s] = (unlocks & (live & before_end)[:, None]).sum(axis=0)
        paid[s] = float((segments.rewards[s, n : n + horizon].numpy() * (live & before_end)).sum())
    return total, paid


def dream_unlocks(ckpt, segments, rows: np.ndarray, horizon: int, agent: bool,
                  seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(R, A) unlocks and (R,) summed rewards the dream sampled from the segments `rows`, fed the real actions or
    the agent's."""
    n = segments.burn_in
    env = make_dream_vector_env(ckpt, num_envs=len(rows), horizon=horizon + 1)
    sub = segments.select(rows)
    obs, info = env.reset(seed=seed, options={"starts": sub.starts()})
    policy = native_agent_from_checkpoint(ckpt, seed=seed).policy if agent else None
    if policy is not None:
        policy.arm_burn_in(sub.frames[:, :n].numpy(), np.ones((len(rows), n), dtype=bool))
        policy.observe_infos(info)
    alive = np.ones(len(rows), dtype=bool)
    total, paid = np.zeros((len(rows), len(ACHIEVEMENTS))), np.zeros(len(rows))
    for h in range(horizon):
        if agent:
            actions = policy(obs)
        else:
            actions = sub.actions[:, n + h].numpy()
            alive &= sub.valid[:, n + 1 + h].numpy()  # real actions exist only inside the episode
        obs, rewards, terminated, _, info = env.step(actions)
        if policy is not None:
            policy.observe_infos(info)
        total += env.dream.last_unlocks.cpu().numpy() & alive[:, None]
        paid += np.asarray(rewards) * alive
        alive &= ~np.asarray(terminated)
    env.close()
    return total, paid


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("ckpt", type=Path)
    parser.add_argument("--store", type=Path, required=True)
    parser.add_argument("--segments", type=int, default=512)
    parser.add_argument("--first-id", type=int, default=0)
    parser.add_argument("--envs", type=int, default=64)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--out", type=Path, default=RESULTS / "dream_unlocks.json")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    ckpt = load_checkpoint(args.ckpt)
    if ckpt.config.world_model.num_achievements == 0:
        raise SystemExit(f"{args.ckpt}: its world model has no achievement memory (no unlocks to count)")
    store, horizon, burn_in = EpisodeStore.open(args.store), 15, ckpt.config.actor_critic.burn_in
    segments = sample_segments(store, "train", 4 * args.segments, burn_in, horizon, seed=args.seed)
    keep = np.flatnonzero(segments.episode_ids >= args.first_id)[: args.segments]
    if len(keep) == 0 or segments.unlocked is None:
        raise SystemExit(f"{args.store}: no train episodes with id >= {args.first_id} and recorded unlock steps")
    segments = segments.select(keep)
    parts = {"real": [real_unlocks(store, segments, horizon)], "dream_real_actions": [], "dream_agent": []}
    for start in range(0, len(keep), args.envs):
        rows = np.arange(start, min(start + args.envs, len(keep)))
        for key, agent in (("dream_real_actions", False), ("dream_agent", True)):
            parts[key].append(dream_unlocks(ckpt, segments, rows, horizon, agent, args.seed + start))
    counts = {k: np.concatenate([u for u, _ in v]) for k, v in parts.items()}  # (S, A) each
    paid = {k: np.concatenate([r for _, r in v]) for k, v in parts.items()}  # (S,) each
    picks = np.random.default_rng(args.seed).integers(0, len(keep), size=(2000, len(keep)))  # bootstrap rows
    total = {}
    for key, c in counts.items():
        boot = 100.0 * c.sum(axis=1)[picks].mean(axis=1)
        total[key] = [round(100.0 * float(c.sum(axis=1).mean()), 1),
                      [round(float(q), 1) for q in np.percentile(boot, [2.5, 97.5])]]
    health = {k: round(100.0 * float((paid[k] - counts[k].sum(axis=1)).mean()), 1) for k in counts}
    per_100 = {k: 100.0 * v.mean(axis=0) for k, v in counts.items()}  # (A,) unlocks per 100 episodes
    by_achievement = {name: {k: round(float(v[i]), 1) for k, v in per_100.items()}
                      for i, name in enumerate(ACHIEVEMENTS) if any(v[i] > 0 for v in per_100.values())}
    result = {"ckpt": str(args.ckpt), "store": str(args.store), "first_id": args.first_id, "segments": len(keep),
              "horizon": horizon, "unit": "unlocks per 100 fifteen-step episodes (total: mean [95% bootstrap])",
              "total": total, "reward_per_100": {k: round(100.0 * float(v.mean()), 1) for k, v in paid.items()},
              "health_reward_per_100": health, "by_achievement": by_achievement}
    print(json.dumps(result, indent=1))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
