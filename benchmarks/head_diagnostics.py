"""The reward and termination heads with teacher forcing, on real frames and on the frames the dream would show.

    .venv/bin/python benchmarks/head_diagnostics.py CKPT --store runs/store [--raw-readout] [--threads 2]
        [--out benchmarks/results/head_diagnostics.json]

Every held-out (test split) episode is cut into windows of up to 20 blocks (stride 10, each step scored once, with
10 to 19 blocks of context); the world model reads the true Δ-tokens and, as I-token frames, either the real
frames (`real`), the tokenizer's one-step reconstructions from the real previous frame (`one_step`), or its
open-loop decodings of the true tokens from the window's first real frame (`open_loop`, the dream's decoder drift
without world-model error). Reported per input: recall and precision of reward events (|mean reward| > 0.05 with
the real sign, same step; positive split into +1 achievements and +0.1 health), of terminations (P(end) > 0.5),
and calibration (predicted reward and P(end) summed over all steps against the real sums). `--raw-readout`
reads the heads without undoing the training's event weighting (`reward_readout`), as the dream did before
session 6. Separates what the heads know from what the open-loop dream's divergent futures cost
(`rollout_fidelity.py`). With achievement memory the model reads the episode's real unlocked set and a step's
predicted reward is what the dream pays in expectation: the reward head's mean plus the unlock head's
probabilities summed over the achievements not yet unlocked. `pay_at_unlocks` / `pay_elsewhere`: that expected
pay summed over the steps with a real unlock (r > 0.5) and, positive part, over all others (the game pays
`real_pay_elsewhere` there: health gains). `unlocks_by_achievement` (with achievement memory): per achievement,
the unlock head's calibrated probability at the steps whose action really unlocked it (mean, and the share above
0.5) and its probability summed over all steps (against the real count). `repeats_by_achievement` (stores
that record every event step, collected since session 19): the same probability, read without the mask of the
unlocked set, at the steps that did it again after the unlock (a second drink): does the head know what the action
does there? A head with `unlock_targets="first"` never trains on those steps.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch
from einops import rearrange

from deltasim.checkpoint import load_checkpoint
from deltasim.data.store import EpisodeStore
from deltasim.data.unlocks import segment_bits, segment_events
from deltasim.envs.crafter import ACHIEVEMENTS
from deltasim.models.build import build_components
from deltasim.models.reward_readout import calibrated_end_logits, calibrated_unlock_logits
from deltasim.training.token_cache import TokenCache

RESULTS = Path(__file__).parent / "results"
WINDOW = 20


def test_episodes(store: EpisodeStore, cache: TokenCache):
    """Every test-split episode whole: (id, length L, its stored arrays, true tokens (L-1, K) from `cache`,
    frames (L, 3, 64, 64) float in [0, 1], actions (L-1,) int64)."""
    for episode in store.ids("test"):
        length = store.info(episode).length
        data = store.read(episode, 0, length)
        frames = rearrange(torch.from_numpy(data["frames"]), "t h w c -> t c h w").float() / 255.0
        yield episode, length, data, cache.episode_tokens(episode), frames, torch.from_numpy(data["actions"]).long()


def windows(length: int, tokens: torch.Tensor):
    """The teacher-forcing windows of an episode of `length` steps with true tokens (L-1, K): (lo, hi, ids
    (1, hi - lo, K) with the window's true tokens and zeros past the episode's last transition, scored: the
    slice of the window whose steps it scores). Window [lo, lo + 20) scores [lo + 10, lo + 20); the first all,
    so every step is scored once with 10 to 19 blocks of context."""
    for lo in range(0, length, WINDOW // 2):
        hi = min(length, lo + WINDOW)
        n = hi - lo
        ids = torch.zeros(1, n, tokens.shape[1], dtype=torch.long)
        m = min(n - 1, tokens.shape[0] - lo)
        ids[0, :m] = tokens[lo:lo + m]
        yield lo, hi, ids, slice(0 if lo == 0 else WINDOW // 2, n)
        if hi == length:
            return


@torch.no_grad()
def head_outputs(components, store: EpisodeStore, inputs: str) -> dict[str, np.ndarray]:
    """Per held-out step: real reward and end, the heads' mean reward and P(end) with `inputs` frames."""
    wm, tokenizer = components.world_model.eval(), components.tokenizer.eval()
    cache = TokenCache(tokenizer, store, "cpu")
    out: dict[str, list] = {"reward": [], "end": [], "pred_reward": [], "pred_end": []}
    memory = wm.num_achievements > 0
    for episode, length, data, tokens, frames, actions in test_episodes(store, cache):
        for lo, hi, ids, scored in windows(length, tokens):
            n, m = hi - lo, min(hi - lo - 1, tokens.shape[0] - lo)
            seen = frames[lo:hi].clone()
            if inputs != "real":
                prev = seen[0:1]
                for j in range(m):
                    source = prev if inputs == "open_loop" else frames[lo + j:lo + j + 1]
                    prev = tokenizer.decode_ids(source, actions[lo + j:lo + j + 1], ids[:, j], clamp=True)
                    seen[j + 1] = prev[0]
            unlocked = None
            if memory:
                bits = segment_bits(store.info(episode).unlock_steps, lo, n)
                unlocked = torch.from_numpy(bits[0])[None]
            heads = wm(seen[None], actions[None, lo:hi], ids, unlocked=unlocked)
            pay = wm.expected_rewards(heads.logits_rewards)
            if memory:  # + the expected number of unlocks among the achievements still open
                p_unlock = torch.sigmoid(calibrated_unlock_logits(wm.config, heads.logits_unlocks)) * ~unlocked
                pay = pay + p_unlock.sum(-1)
                out.setdefault("p_unlock", []).append(p_unlock[0, scored].numpy())  # (n, A)
                out.setdefault("unlocks", []).append(bits[1][scored])
                event_steps = store.info(episode).event_steps
                if event_steps is not None:
                    p_event = torch.sigmoid(calibrated_unlock_logits(wm.config, heads.logits_unlocks))
                    out.setdefault("p_event", []).append(p_event[0, scored].numpy())  # (n, A), unmasked
                    out.setdefault("repeats", []).append((segment_events(event_steps, lo, n) & bits[0])[scored])
            out["pred_reward"].append(pay[0, scored].numpy())
            ends = calibrated_end_logits(wm.config, heads.logits_ends).softmax(-1)[0, :, 1]
            out["pred_end"].append(ends[scored].numpy())
            out["reward"].append(data["rewards"][lo:hi][scored])
            out["end"].append(data["terminated"][lo:hi][scored].astype(bool))
    return {k: np.concatenate(v) for k, v in out.items()}


def figures(o: dict[str, np.ndarray]) -> dict[str, float]:
    """Recall/precision of events and calibration sums from `head_outputs`."""
    r, pr, e, pe = o["reward"], o["pred_reward"], o["end"], o["pred_end"]

    def rp(real: np.ndarray, pred: np.ndarray) -> tuple[float, float, int]:
        hits = int((real & pred).sum())
        return hits / max(int(real.sum()), 1), hits / max(int(pred.sum()), 1), int(real.sum())

    res: dict[str, float] = {"steps": float(len(r))}
    for name, real, pred in (
        ("positive", r > 0.05, pr > 0.05),
        ("positive_achievement", r > 0.5, pr > 0.05),
        ("positive_health", (r > 0.05) & (r < 0.5), pr > 0.05),
        ("negative", r < -0.05, pr < -0.05),
        ("termination", e, pe > 0.5),
    ):
        recall, precision, count = rp(real, pred)
        res.update({f"{name}_real": float(count), f"{name}_recall": recall, f"{name}_precision": precision})
    res.update({
        "reward_sum_positive_predicted": float(pr[pr > 0].sum()), "reward_sum_positive_real": float(r[r > 0].sum()),
        "reward_sum_negative_predicted": float(pr[pr < 0].sum()), "reward_sum_negative_real": float(r[r < 0].sum()),
        "end_sum_predicted": float(pe.sum()), "end_sum_real": float(e.sum()),
        "pay_at_unlocks": float(pr[r > 0.5].sum()), "pay_elsewhere": float(np.clip(pr[r <= 0.5], 0, None).sum()),
        "real_pay_elsewhere": float(np.clip(r[r <= 0.5], 0, None).sum()),
    })
    if "p_unlock" in o:  # per achievement: the unlock head's probability where the real step unlocked it
        p, real = o["p_unlock"], o["unlocks"]
        res["unlocks_by_achievement"] = {
            name: {"real": int(real[:, i].sum()), "mean_p_at_unlock": round(float(p[real[:, i], i].mean()), 3),
                   "recall_p_over_half": round(float((p[real[:, i], i] > 0.5).mean()), 3),
                   "p_summed_over_all_steps": round(float(p[:, i].sum()), 1)}
            for i, name in enumerate(ACHIEVEMENTS) if real[:, i].any()}
    if "p_event" in o and len(o["p_event"]) == len(r):  # every test episode records its event steps
        p, again = o["p_event"], o["repeats"]
        res["repeats_by_achievement"] = {
            name: {"repeats": int(again[:, i].sum()), "mean_p_at_repeat": round(float(p[again[:, i], i].mean()), 3),
                   "recall_p_over_half": round(float((p[again[:, i], i] > 0.5).mean()), 3)}
            for i, name in enumerate(ACHIEVEMENTS) if again[:, i].any()}
    return res


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("ckpt", type=Path)
    parser.add_argument("--store", type=Path, required=True)
    parser.add_argument("--raw-readout", action="store_true")
    parser.add_argument("--inputs", nargs="+", default=["real", "one_step", "open_loop"])
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--out", type=Path, default=RESULTS / "head_diagnostics.json")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    ckpt = load_checkpoint(args.ckpt)
    if args.raw_readout:  # the readout undoes these weights; at 1 it reads the raw heads
        ckpt.config.world_model.reward_event_weight = ckpt.config.world_model.end_event_weight = 1.0
    components = build_components(ckpt.config)
    ckpt.load_into("tokenizer", components.tokenizer)
    ckpt.load_into("world_model", components.world_model)
    store = EpisodeStore.open(args.store)
    result = {"ckpt": str(args.ckpt), "store": str(args.store), "raw_readout": args.raw_readout,
              "inputs": {name: figures(head_outputs(components, store, name)) for name in args.inputs}}
    for name, f in result["inputs"].items():
        print(name, json.dumps({k: round(v, 3) if isinstance(v, float) else v for k, v in f.items()}), flush=True)
    existing = json.loads(args.out.read_text()) if args.out.exists() else {}
    key = f"{args.ckpt}{' (raw readout)' if args.raw_readout else ''}"
    existing[key] = result
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(existing, indent=1))
    print(f"wrote {args.out} [{key}]")


if __name__ == "__main__":
    main()
