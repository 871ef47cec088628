"""Which actions does the dream pay? Small positive rewards, real vs imagined, by the action that preceded them.

    .venv/bin/python benchmarks/reward_by_action.py CKPT --store runs/agent_store [--segments 256]
        [--out results/reward_by_action.json]

On held-out segments of `--store` (test split; e.g. an agent's own play, `collect --epsilon 0 --agent-ckpt`),
the dream is primed with the real burn-in and fed the real actions for 15 steps (as in `rollout_fidelity.py`);
every step's real and imagined reward is binned by the action taken. A "small positive" reward is 0.05 < r < 0.5
(a +0.1 health change, or the expected value of a chance unlock). Run session 7 to find what the dream over-pays
an agent (benchmarks/README.md, "Under the agent's own actions").
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch
from gymnasium.vector import AutoresetMode

from deltasim.checkpoint import load_checkpoint
from deltasim.data.store import EpisodeStore
from deltasim.dream.dream_env import DreamVectorEnv
from deltasim.dream.registration import load_components
from deltasim.dream.starts import StartBank
from deltasim.envs.crafter import ACTION_NAMES
from deltasim.eval.rollout_fidelity import sample_segments

RESULTS = Path(__file__).parent / "results"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("ckpt", type=Path)
    parser.add_argument("--store", type=Path, required=True)
    parser.add_argument("--segments", type=int, default=256)
    parser.add_argument("--horizon", type=int, default=15)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--out", type=Path, default=RESULTS / "reward_by_action.json")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    ckpt = load_checkpoint(args.ckpt)
    components = load_components(ckpt, "cpu")
    n = ckpt.config.actor_critic.burn_in
    segments = sample_segments(EpisodeStore.open(args.store), "test", args.segments, n, args.horizon, seed=args.seed)
    starts = segments.starts()
    env = DreamVectorEnv(components.tokenizer, components.world_model, StartBank(starts), num_envs=len(starts),
                         device="cpu", horizon=args.horizon + 1, autoreset_mode=AutoresetMode.DISABLED,
                         tensor_mode=True, render_mode=None)
    env.reset(seed=args.seed, options={"starts": starts})
    imagined = []
    with torch.no_grad(), env.cnn_layout():
        for h in range(args.horizon):
            imagined.append(env.step(segments.actions[:, n + h])[1].float())
    dream = torch.stack(imagined, 1).numpy()  # (S, H)
    real = segments.rewards[:, n:n + args.horizon].numpy()
    valid = segments.valid[:, n:n + args.horizon].numpy()
    actions = segments.actions[:, n:n + args.horizon].numpy()

    def small(r: np.ndarray) -> np.ndarray:
        return (r > 0.05) & (r < 0.5) & valid

    rows = {}
    for a, name in enumerate(ACTION_NAMES):
        taken = (actions == a) & valid
        rows[name] = {"steps": int(taken.sum()), "real_small_positive": int((small(real) & taken).sum()),
                      "imagined_small_positive": int((small(dream) & taken).sum()),
                      "real_reward": float(real[taken].sum()), "imagined_reward": float(dream[taken].sum())}
    result = {"ckpt": str(args.ckpt), "store": str(args.store), "segments": len(starts), "valid_steps": int(valid.sum()),
              "real_small_positive": int(small(real).sum()), "imagined_small_positive": int(small(dream).sum()),
              "by_action": rows}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1))
    print(f"{'action':20s} {'steps':>6s} {'real small +':>13s} {'imagined small +':>17s} {'real sum':>9s} {'dream sum':>9s}")
    for name, r in rows.items():
        print(f"{name:20s} {r['steps']:6d} {r['real_small_positive']:13d} {r['imagined_small_positive']:17d} "
              f"{r['real_reward']:9.2f} {r['imagined_reward']:9.2f}")


if __name__ == "__main__":
    main()
