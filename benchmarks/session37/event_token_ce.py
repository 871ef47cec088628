"""How well does each world model predict the real next frame's Δ-tokens at the steps where something is paid?

Session 36's next step 2: the dream draws the health fall of a zombie's strike at the right step far less often than
its heads pay it (1 of 13 at h = 1 from a real context). Teacher-forced on held-out segments of a store's test split
(half of them centred on a recorded event, `SamplerConfig.event_fraction`), this reports for each checkpoint the
cross-entropy of the real Δ-tokens (summed over the K tokens of a transition, in nats) and the probability the model
gives the real z^1, per kind of transition: a health fall (rest reward < -0.05), an achievement event (a count the
action raised), a health gain, and the rest; with bootstrap intervals over segments, and each further checkpoint's
paired difference to the first. A `frames_given_pay` model is fed the real pay (what its dream feeds is the pay it
drew); `--no-pay` feeds it none (zero pay), which shows how much of its prediction comes from the pay.

    .venv/bin/python benchmarks/session37/event_token_ce.py CKPT [CKPT ...] --store runs/s33/craftmix --out F.json
"""

from __future__ import annotations

import argparse
import json

import numpy as np
import torch
import torch.nn.functional as F
from einops import rearrange

from deltasim.checkpoint import load_checkpoint
from deltasim.data.sampler import SegmentSampler
from deltasim.data.store import EpisodeStore
from deltasim.models.build import build_components
from deltasim.models.pay_input import REST_THRESHOLD, segment_pays
from deltasim.threads import apply_threads
from deltasim.training.warm_start import load_world_model

KINDS = ("health_fall", "event", "health_gain", "other")


def load(path: str):
    ckpt = load_checkpoint(path)
    comps = build_components(ckpt.config)
    ckpt.load_into("tokenizer", comps.tokenizer)
    load_world_model(ckpt, comps.world_model)
    return comps.tokenizer.eval(), comps.world_model.eval()


@torch.no_grad()
def transition_scores(wm, batch, tokens, feed_pay: bool) -> tuple[torch.Tensor, torch.Tensor]:
    """Per transition (B, T-1): the summed CE of the real Δ-tokens and the probability of the real z^1."""
    frames, mask = batch.float_frames(), batch.mask
    unlocked = batch.unlocked & mask.unsqueeze(-1) if wm.num_achievements else None
    rest = batch.rewards - batch.unlocks.sum(-1).float() if wm.num_achievements else batch.rewards
    pays = None
    if wm.pay is not None and feed_pay:
        pays = segment_pays(wm.config.unlock_targets, rest, batch.unlocks if wm.num_achievements else None,
                            batch.events, F.pad(mask[:, :-1] & mask[:, 1:], (0, 1)))
    elif wm.pay is not None:
        pays = torch.zeros(*batch.actions.shape, wm.pay.width)
    out = wm(frames, batch.actions, F.pad(tokens, (0, 0, 0, 1)), unlocked=unlocked, pays=pays)
    logits = out.logits_tokens[:, :-1].float()  # (B, T-1, K, V)
    ce = F.cross_entropy(rearrange(logits, "b t k v -> b v t k"), tokens, reduction="none").sum(-1)  # (B, T-1)
    p_first = logits[:, :, 0].softmax(-1).gather(-1, tokens[:, :, :1]).squeeze(-1)  # (B, T-1)
    return ce, p_first


def kinds(batch) -> torch.Tensor:
    """(B, T-1) index into KINDS of each transition (-1 where it is padding)."""
    rest = batch.rewards - batch.unlocks.sum(-1).float()
    real = batch.mask[:, :-1] & batch.mask[:, 1:]
    kind = torch.full(real.shape, 3)
    kind[(rest > REST_THRESHOLD)[:, :-1]] = 2
    kind[batch.events.any(-1)[:, :-1]] = 1
    kind[(rest < -REST_THRESHOLD)[:, :-1]] = 0
    return torch.where(real, kind, torch.full_like(kind, -1))


def bootstrap(values: np.ndarray, groups: np.ndarray, rng, reps: int = 2000) -> list[float] | None:
    """Mean of `values` and its 95% interval, resampling the segments (`groups`) they come from; None if empty."""
    if len(values) == 0:
        return None
    ids = np.unique(groups)
    by = [values[groups == g] for g in ids]
    means = []
    for _ in range(reps):
        pick = rng.integers(0, len(ids), len(ids))
        vals = np.concatenate([by[i] for i in pick])
        means.append(vals.mean())
    return [float(values.mean()), *np.percentile(means, [2.5, 97.5]).tolist()]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("ckpts", nargs="+")
    parser.add_argument("--store", default="runs/s33/craftmix")
    parser.add_argument("--batches", type=int, default=16)
    parser.add_argument("--batch-size", type=int, default=16)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--no-pay", action="store_true", help="feed frames_given_pay models a zero pay")
    parser.add_argument("--out", required=True)
    args = parser.parse_args()
    apply_threads(args.threads)
    models = [load(p) for p in args.ckpts]
    tokenizer = models[0][0]
    seq_len = models[0][1].config.transformer.max_blocks
    sampler = SegmentSampler(EpisodeStore.open(args.store), "test", alpha=0.0, seed=args.seed)
    ce = [[] for _ in models]
    p1 = [[] for _ in models]
    kind_all, seg_all = [], []
    for b in range(args.batches):
        batch = sampler.sample("world_model", args.batch_size, seq_len, update_counts=False, event_fraction=0.5)
        with torch.no_grad():
            tokens = tokenizer.burn_in(batch.float_frames(), batch.actions[:, :-1])  # (B, T-1, K)
        k = kinds(batch)
        keep = k >= 0
        kind_all.append(k[keep].numpy())
        seg_all.append((torch.arange(len(k))[:, None].expand_as(k) + b * args.batch_size)[keep].numpy())
        for m, (_, wm) in enumerate(models):
            c, p = transition_scores(wm, batch, tokens, not args.no_pay)
            ce[m].append(c[keep].numpy())
            p1[m].append(p[keep].numpy())
        print(f"batch {b + 1}/{args.batches}", flush=True)
    kind_all, seg_all = np.concatenate(kind_all), np.concatenate(seg_all)
    rng = np.random.default_rng(args.seed)
    result = {"store": args.store, "split": "test", "segments": int(args.batches * args.batch_size),
              "seq_len": seq_len, "fed_pay": not args.no_pay,
              "transitions": {name: int((kind_all == i).sum()) for i, name in enumerate(KINDS)}, "models": {}}
    ce = [np.concatenate(c) for c in ce]
    p1 = [np.concatenate(p) for p in p1]
    for m, path in enumerate(args.ckpts):
        row = {}
        for i, name in enumerate(KINDS):
            sel = kind_all == i
            row[name] = {"token_ce": bootstrap(ce[m][sel], seg_all[sel], rng),
                         "p_real_first_token": bootstrap(p1[m][sel], seg_all[sel], rng)}
            if m:
                row[name]["token_ce_minus_first"] = bootstrap(ce[m][sel] - ce[0][sel], seg_all[sel], rng)
        result["models"][path] = row
        print(path, {k: v["token_ce"] and [round(x, 3) for x in v["token_ce"]] for k, v in row.items()})
    with open(args.out, "w") as f:
        json.dump(result, f, indent=1)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
