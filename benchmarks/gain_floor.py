"""Where does the world model's reward head pay, and what does a floor on imagined gains keep?

    .venv/bin/python benchmarks/gain_floor.py CKPT --stores runs/agent_store runs/store [--episodes 24]
        [--floors 0 0.1 0.2 0.3 0.5] [--out results/gain_floor.json]

On held-out episodes (test split of each store), the world model reads every real step with the real context
(true tokens, real frames, 20-step windows, the first 5 steps of a window as context only). Its readout of
each step's reward (`WorldModel.imagined_rewards`, the calibrated two-hot mean) is split into what it pays at
the real unlocks (real reward > 0.5) and what it pays elsewhere, for each `imagined_gain_floor` (imagined
positive rewards below it are paid as 0). A floor that removes the payments elsewhere and keeps those at the
unlocks makes the dream pay what the game pays (benchmarks/README.md, "Dyna loop from a checkpoint").
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from einops import rearrange

from deltasim.checkpoint import load_checkpoint
from deltasim.data.store import EpisodeStore
from deltasim.dream.registration import load_components

WINDOW, CONTEXT = 20, 5


@torch.no_grad()
def teacher_forced_rewards(components, store: EpisodeStore, episodes: int) -> tuple[np.ndarray, np.ndarray]:
    """(readout logits (N, C), real rewards (N,)) of every scored step of the first `episodes` test episodes."""
    tok, wm = components.tokenizer.eval(), components.world_model.eval()
    logits, real = [], []
    for episode_id in sorted(store.ids("test"))[:episodes]:
        data = store.read(episode_id, 0, store.info(episode_id).length)
        for start in range(0, len(data["actions"]) - WINDOW, WINDOW):
            frames = rearrange(torch.from_numpy(data["frames"][start:start + WINDOW]), "t h w c -> 1 t c h w")
            frames = frames.float() / 255.0
            actions = torch.from_numpy(data["actions"][start:start + WINDOW])[None]
            tokens = F.pad(tok.burn_in(frames, actions[:, :-1]), (0, 0, 0, 1))  # (1, T, K), last block padding
            out = wm(frames, actions, tokens)
            logits.append(out.logits_rewards[0, CONTEXT:])
            real.append(data["rewards"][start + CONTEXT:start + WINDOW])
    return torch.cat(logits), np.concatenate(real)


def payments(wm, logits: torch.Tensor, real: np.ndarray, floor: float) -> dict:
    """What the readout pays at the real unlocks and elsewhere under `floor`."""
    wm.set_gain_floor(floor)
    paid = wm.imagined_rewards(logits).clamp(min=0).numpy()
    unlock = real > 0.5
    return {"floor": floor, "paid_at_unlocks": float(paid[unlock].sum()),
            "unlocks_paid_over_0.05": float(np.mean(paid[unlock] > 0.05)) if unlock.any() else None,
            "paid_elsewhere": float(paid[~unlock].sum()), "paid_total": float(paid.sum())}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("ckpt", type=Path)
    parser.add_argument("--stores", type=Path, nargs="+", required=True)
    parser.add_argument("--episodes", type=int, default=24)
    parser.add_argument("--floors", type=float, nargs="+", default=[0.0, 0.1, 0.2, 0.3, 0.5])
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "gain_floor.json")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    components = load_components(load_checkpoint(args.ckpt), "cpu")
    result = {"ckpt": str(args.ckpt), "stores": {}}
    for path in args.stores:
        logits, real = teacher_forced_rewards(components, EpisodeStore.open(path), args.episodes)
        rows = [payments(components.world_model, logits, real, f) for f in args.floors]
        result["stores"][str(path)] = {"steps": len(real), "unlocks": int((real > 0.5).sum()),
                                       "real_positive_sum": float(real[real > 0].sum()), "floors": rows}
        print(f"{path}: {len(real)} steps, {int((real > 0.5).sum())} unlocks, real positive sum "
              f"{real[real > 0].sum():.1f}")
        for r in rows:
            print(f"  floor {r['floor']:.2f}: paid at unlocks {r['paid_at_unlocks']:.1f}, elsewhere "
                  f"{r['paid_elsewhere']:.1f}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
