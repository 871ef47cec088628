"""Does the world model know a table is next to the player? Linear probes on its I-tokens and action-position states.

    .venv/bin/python benchmarks/session30/table_probe.py CKPT --train runs/s30/craftmix_train \
        --test runs/s29/craftonly [--out benchmarks/results/table_probe_session30_shipped.json]

`--train` of session 30: `session29/craft_store.py runs/s30/craftmix_train runs/s29/craftmix --split train` (the
craft episodes of session 29's craft-rich store's training split); `--test`: `session29/craft_probe.sh`'s store.

Session 29 found the unlock head giving a held-out wood pickaxe or sword 0.02-0.05 probability even with the real
frames as input, while it gives its own ~10 training examples of each 0.35-0.40: it memorised them. Crafter makes a
wood tool when the player holds wood and a table stands in the 3x3 tiles around it, so the head has to read both
from the world model's state at the action position. Two questions tell a representation that lacks the fact from a
head that never learnt to use it: can a linear probe, trained on many labelled frames, read "table next to the
player" and "can make a tool" (table next to it and wood >= 1) from (a) the I-token (`WorldModel.embed_frame` of the
real frame) and (b) the transformer's state at the action position (teacher forcing on the real frames and true
tokens, `head_diagnostics.py`'s windows of 20 steps); and at the steps where the action was a tool-making one,
does the probe's "can make a tool" score tell the presses that made a tool from those that did not better than the
unlock head's own probability does? Reference: the same probes on the real frame's raw pixels of the 3x3 tiles
around the player (what the label is read from).

Labels come from the real frames: session 26's tile classifier (a table in the 8 tiles around the player) and the
inventory's wood slot (session 29's reader). The classifier reads dark night frames as stone, so frames darker
than `--min-brightness` (mean pixel; day frames 0.18-0.28) are left out of every figure. Probes: logistic regression on standardised
features, classes weighted to balance, L2 penalty each of `--l2`, full-batch L-BFGS; trained on `--train`'s test split (episodes
copied there by `session29/craft_store.py`), scored on `--test`'s. Figures: ROC AUC and balanced accuracy at 0.5.
"""

from __future__ import annotations

import argparse
import json
import sys
from itertools import product
from pathlib import Path

import numpy as np
import torch
from einops import rearrange

from deltasim.checkpoint import load_checkpoint
from deltasim.data.store import EpisodeStore
from deltasim.data.unlocks import segment_bits
from deltasim.envs.crafter import ACHIEVEMENTS, ACTION_NAMES
from deltasim.models.build import build_components
from deltasim.models.reward_readout import calibrated_unlock_logits
from deltasim.training.token_cache import TokenCache

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "session26"))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "session29"))
from craft_frames import wood_counts, wood_slot_references  # noqa: E402
from head_diagnostics import test_episodes, windows  # noqa: E402
from wood_frames import MATERIALS, PLAYER, UNIT, classify_tiles, material_textures  # noqa: E402

RESULTS = Path(__file__).resolve().parents[1] / "results"
TOOLS = {ACTION_NAMES.index(f"make_wood_{t}"): ACHIEVEMENTS.index(f"make_wood_{t}") for t in ("pickaxe", "sword")}


@torch.no_grad()
def features(components, store: EpisodeStore, max_frames: int) -> dict[str, np.ndarray]:
    """Per test-split step (frame t, action t): I-token, action-position state, the unlock head's calibrated
    P(tool) for a tool action, labels from the real frame, and whether the step's action made a tool."""
    wm, tokenizer = components.world_model.eval(), components.tokenizer.eval()
    cache = TokenCache(tokenizer, store, "cpu")
    textures, references, table = material_textures(), wood_slot_references(), MATERIALS.index("table")
    around = [(PLAYER[0] + dr, PLAYER[1] + dc) for dr in (-1, 0, 1) for dc in (-1, 0, 1) if dr or dc]
    out: dict[str, list] = {k: [] for k in ("pixels", "itoken", "hidden", "p_tool", "table", "wood", "bright", "tool_action",
                                             "made_tool")}
    (r0, r1), (c0, c1) = ((UNIT * (p - 1), UNIT * (p + 2)) for p in PLAYER)  # the 3x3 tiles around the player
    frames_seen = 0
    for episode, length, _, tokens, frames, actions in test_episodes(store, cache):
        info = store.info(episode)
        tiles = classify_tiles(frames.numpy(), textures) == table  # (L, 7, 9)
        near = np.array([any(t[rc] for rc in around) for t in tiles])  # (L,)
        wood = wood_counts(frames.numpy(), references)  # (L,)
        made = np.zeros(length, bool)
        for name in ("make_wood_pickaxe", "make_wood_sword"):
            made[[s for s in (info.event_steps or {}).get(name, []) if s < length]] = True
        for lo, hi, ids, scored in windows(length, tokens):
            n = hi - lo
            unlocked = None
            if wm.num_achievements:
                unlocked = torch.from_numpy(segment_bits(info.unlock_steps, lo, n)[0])[None]
            heads = wm(frames[None, lo:hi], actions[None, lo:hi], ids, unlocked=unlocked)
            hidden = rearrange(heads.hidden, "b (t n) e -> b t n e", n=wm.tokens_per_block)[0, :, wm.action_offset]
            p = torch.sigmoid(calibrated_unlock_logits(wm.config, heads.logits_unlocks))[0]  # (n, A)
            steps = np.arange(lo, hi)[scored]
            act = actions[lo:hi][scored]
            out["pixels"].append(rearrange(frames[lo:hi][scored][:, :, r0:r1, c0:c1], "n c h w -> n (c h w)").numpy())
            out["itoken"].append(wm.embed_frame(frames[lo:hi][scored]).numpy())
            out["hidden"].append(hidden[scored].numpy())
            out["p_tool"].append(np.array([float(p[j, TOOLS[a]]) if a in TOOLS else np.nan
                                           for j, a in zip(range(n)[scored], act.tolist(), strict=True)]))
            out["table"].append(near[steps])
            out["wood"].append(wood[steps])
            out["bright"].append(frames[lo:hi][scored].mean((1, 2, 3)).numpy())
            out["tool_action"].append(np.isin(act.numpy(), list(TOOLS)))
            out["made_tool"].append(made[steps])
        frames_seen += length
        if frames_seen >= max_frames:
            break
    return {k: np.concatenate(v) for k, v in out.items()}


def cached_features(components, store: Path, max_frames: int, path: Path) -> dict[str, np.ndarray]:
    """`features` of `store`, kept in `path` (an .npz, no pickles) so probes refit without a
    forward pass; delete it after changing the checkpoint or the store."""
    if path.is_file():
        with np.load(path, allow_pickle=False) as f:
            return {k: f[k] for k in f.files}
    out = features(components, EpisodeStore.open(store), max_frames)
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez(path, **out)
    return out


def fit_probe(x: np.ndarray, y: np.ndarray, l2: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Class-balanced L2 logistic regression on standardised x (N, D), y (N,) bool: (mean, std, weights (D+1,))."""
    mean, std = x.mean(0), x.std(0) + 1e-6
    xt = torch.from_numpy((x - mean) / std).double()
    yt = torch.from_numpy(y.astype(np.float64))
    pos = max(float(yt.mean()), 1e-6)
    weight = torch.where(yt > 0, 0.5 / pos, 0.5 / (1 - pos))
    w = torch.zeros(x.shape[1] + 1, dtype=torch.float64, requires_grad=True)
    opt = torch.optim.LBFGS([w], max_iter=300, line_search_fn="strong_wolfe")

    def closure():
        opt.zero_grad()
        logits = xt @ w[:-1] + w[-1]
        loss = (weight * torch.nn.functional.binary_cross_entropy_with_logits(logits, yt, reduction="none")).mean()
        loss = loss + l2 * (w[:-1] ** 2).sum()
        loss.backward()
        return loss

    opt.step(closure)
    return mean, std, w.detach().numpy()


def score(x: np.ndarray, probe) -> np.ndarray:
    mean, std, w = probe
    return ((x - mean) / std) @ w[:-1] + w[-1]


def auc(s: np.ndarray, y: np.ndarray) -> float | None:
    """ROC AUC of scores s for labels y (ties count half); None without both classes."""
    pos, neg = s[y], s[~y]
    if not len(pos) or not len(neg):
        return None
    order = np.argsort(np.concatenate([pos, neg]), kind="mergesort")
    ranks = np.empty(len(order))
    ranks[order] = np.arange(1, len(order) + 1)
    allv = np.concatenate([pos, neg])
    for v in np.unique(allv):  # average ranks of ties
        tied = allv == v
        if tied.sum() > 1:
            ranks[tied] = ranks[tied].mean()
    return float((ranks[: len(pos)].sum() - len(pos) * (len(pos) + 1) / 2) / (len(pos) * len(neg)))


def balanced_accuracy(s: np.ndarray, y: np.ndarray) -> float:
    return float(((s[y] > 0).mean() + (s[~y] <= 0).mean()) / 2)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("ckpt", type=Path)
    parser.add_argument("--train", type=Path, required=True)
    parser.add_argument("--test", type=Path, required=True)
    parser.add_argument("--max-frames", type=int, default=40_000)
    parser.add_argument("--min-brightness", type=float, default=0.16)
    parser.add_argument("--l2", type=float, nargs="+", default=[1e-3, 1e-2, 1e-1])
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--cache", type=Path, default=Path("runs/table_probe"), help="features kept here (.npz)")
    parser.add_argument("--out", type=Path, default=RESULTS / "table_probe_session30_shipped.json")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    ckpt = load_checkpoint(args.ckpt)
    components = build_components(ckpt.config)
    for name in ("tokenizer", "world_model"):
        ckpt.load_into(name, getattr(components, name))
    train, test = (cached_features(components, store, args.max_frames, args.cache / f"{args.out.stem}.{split}.npz")
                   for split, store in (("train", args.train), ("test", args.test)))
    day_tr, day_te = train["bright"] >= args.min_brightness, test["bright"] >= args.min_brightness
    labels = {"table_near": lambda f: f["table"], "can_make_tool": lambda f: f["table"] & (f["wood"] >= 1)}
    result: dict = {"ckpt": str(args.ckpt), "train": str(args.train), "test": str(args.test),
                    "train_steps": int(day_tr.sum()), "test_steps": int(day_te.sum()),
                    "min_brightness": args.min_brightness, "probes": {}}
    presses = test["tool_action"] & day_te  # test steps whose action tried to make a tool
    made = test["made_tool"][presses]
    result["tool_presses"] = {"steps": int(presses.sum()), "made_tool": int(made.sum()),
                              "unlock_head_auc": auc(test["p_tool"][presses], made),
                              "unlock_head_mean_p_made": float(test["p_tool"][presses][made].mean()) if made.any()
                              else None,
                              "unlock_head_mean_p_not_made": float(test["p_tool"][presses][~made].mean())
                              if (~made).any() else None,
                              "unlock_head_share_above_half_made": float((test["p_tool"][presses][made] > 0.5).mean())
                              if made.any() else None}
    for feature, (label, get), l2 in product(("pixels", "itoken", "hidden"), labels.items(), args.l2):
        y_tr, y_te = get(train)[day_tr], get(test)[day_te]
        probe = fit_probe(train[feature][day_tr], y_tr, l2)
        s_tr, s_te = score(train[feature][day_tr], probe), score(test[feature][day_te], probe)
        entry = {"train_positive": int(y_tr.sum()), "test_positive": int(y_te.sum()),
                 "train_auc": auc(s_tr, y_tr), "test_auc": auc(s_te, y_te),
                 "test_balanced_accuracy": balanced_accuracy(s_te, y_te)}
        if label == "can_make_tool":  # does the probe tell the presses that made a tool?
            entry["tool_presses_auc"] = auc(score(test[feature][presses], probe), made)
        result["probes"][f"{feature}/{label}/l2={l2:g}"] = entry
        print(feature, label, l2, json.dumps(entry), flush=True)
    print(json.dumps(result, indent=1))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
