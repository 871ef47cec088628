"""Session 19: the tokenizer's open-loop decoding error on the player's 3x3 tiles (what `do` acts on) and on the
rest of the frame, per chained step, for checkpoints whose tokenizers share one encoder (the tokens are the same).

    .venv/bin/python benchmarks/session19/focus_error.py CKPT [CKPT ...] --store runs/s19/agentmix [--chain 15]
        [--out benchmarks/results/focus_error_session19.json]

Every test-split episode is cut into chains of `--chain` transitions; each chain is decoded from its real first
frame with the true tokens (the first checkpoint's encoder), each step from the previous decoded frame, as the
dream's decoder runs (`head_diagnostics.py --inputs open_loop`). Reported per checkpoint and step: mean squared
error on [0, 1] pixels inside `TokenizerConfig.focus_box` and outside, beside copying the chain's first frame;
95% bootstrap intervals over chains at the last step.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import torch

from deltasim.checkpoint import load_checkpoint
from deltasim.config import TokenizerConfig
from deltasim.data.store import EpisodeStore
from deltasim.models.build import build_components
from deltasim.training.token_cache import TokenCache

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from head_diagnostics import test_episodes  # noqa: E402

RESULTS = Path(__file__).parents[1] / "results"


def region_errors(frames: torch.Tensor, target: torch.Tensor, box: tuple[int, int, int, int]) -> np.ndarray:
    """(N, 2): squared error inside and outside `box` per frame of frames, target (N, 3, 64, 64)."""
    top, bottom, left, right = box
    inside = torch.zeros(64, 64, dtype=torch.bool)
    inside[top:bottom, left:right] = True
    sq = (frames - target).pow(2).mean(1)  # (N, 64, 64)
    return torch.stack([sq[:, inside].mean(-1), sq[:, ~inside].mean(-1)], -1).numpy()


@torch.no_grad()
def chain_errors(tokenizers: list, store: EpisodeStore, chain: int, box) -> dict[str, np.ndarray]:
    """Per predictor: (chains, chain, 2) errors; `copy` repeats the chain's first frame."""
    cache = TokenCache(tokenizers[0], store, "cpu")
    out: dict[str, list] = {"copy": [], **{str(i): [] for i in range(len(tokenizers))}}
    for _, length, _, tokens, frames, actions in test_episodes(store, cache):
        starts = list(range(0, length - chain - 1, chain))
        if not starts:
            continue
        first = frames[starts]  # (C, 3, 64, 64)
        copies, decoded = [], [[] for _ in tokenizers]
        current = [first.clone() for _ in tokenizers]
        for j in range(chain):
            rows = [s + j for s in starts]
            target = frames[[r + 1 for r in rows]]
            copies.append(region_errors(first, target, box))
            for i, tok in enumerate(tokenizers):
                current[i] = tok.decode_ids(current[i], actions[rows], tokens[rows], clamp=True)
                decoded[i].append(region_errors(current[i], target, box))
        out["copy"].append(np.stack(copies, 1))
        for i in range(len(tokenizers)):
            out[str(i)].append(np.stack(decoded[i], 1))
    return {k: np.concatenate(v) for k, v in out.items()}


def interval(x: np.ndarray, seed: int = 0, rounds: int = 1000) -> list[float]:
    rng = np.random.default_rng(seed)
    boot = x[rng.integers(0, len(x), size=(rounds, len(x)))].mean(1)
    return [round(float(q), 5) for q in np.percentile(boot, [2.5, 97.5])]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("ckpts", type=Path, nargs="+")
    parser.add_argument("--store", type=Path, required=True)
    parser.add_argument("--chain", type=int, default=15)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--out", type=Path, default=RESULTS / "focus_error_session19.json")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    tokenizers = []
    for path in args.ckpts:
        ckpt = load_checkpoint(path)
        tok = build_components(ckpt.config).tokenizer.eval()
        ckpt.load_into("tokenizer", tok)
        tokenizers.append(tok)
    box = TokenizerConfig().focus_box
    errors = chain_errors(tokenizers, EpisodeStore.open(args.store), args.chain, box)
    names = {"copy": "copy the chain's first frame", **{str(i): str(p) for i, p in enumerate(args.ckpts)}}
    result = {"store": str(args.store), "chain": args.chain, "focus_box": box, "chains": len(errors["copy"]),
              "predictors": {}}
    for key, err in errors.items():
        result["predictors"][names[key]] = {
            "focus_mse_by_step": [round(float(v), 5) for v in err[:, :, 0].mean(0)],
            "rest_mse_by_step": [round(float(v), 5) for v in err[:, :, 1].mean(0)],
            "focus_mse_last_interval": interval(err[:, -1, 0]),
            "rest_mse_last_interval": interval(err[:, -1, 1]),
        }
        r = result["predictors"][names[key]]
        print(f"{names[key]}: focus h1 {r['focus_mse_by_step'][0]:.5f} h5 {r['focus_mse_by_step'][4]:.5f} "
              f"h{args.chain} {r['focus_mse_by_step'][-1]:.5f} {r['focus_mse_last_interval']} | rest h1 "
              f"{r['rest_mse_by_step'][0]:.5f} h{args.chain} {r['rest_mse_by_step'][-1]:.5f}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1))
    print("wrote", args.out)


if __name__ == "__main__":
    main()
