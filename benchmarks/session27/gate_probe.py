"""How far a tokenizer's scroll gates open where the real view scrolled, and what one decoding step costs there.

    .venv/bin/python benchmarks/session27/gate_probe.py CKPT --store runs/s23/agentmix [--out JSON]

Every transition of the held-out (test split) episodes is decoded one step from its real frame with its true
tokens. A transition "scrolled in direction d" when the real previous frame moved one tile that way matches the
real next frame on d's mask (`scroll_masks`: the local view less the uncovered strip and the player's tiles) to
within 4 grey levels at every pixel while the unmoved frame does not (a creature in view breaks the match, so
this undercounts scrolls). Reports, for scrolled and other transitions: their count, the frame MSE of the
decoding against copying the previous frame, and (for a tokenizer with gates) the mean gate of each direction on
its mask, the right direction's apart; and the gate of the move's direction after Crafter's move actions (1-4:
left, right, up, down) that left the masked view unchanged (a move into an obstacle), which should stay shut.
Bootstrap intervals over transitions (`rollout_fidelity.bootstrap`).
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
from deltasim.eval.rollout_fidelity import bootstrap
from deltasim.models.build import build_components
from deltasim.models.scroll_gates import scroll_masks, scrolled_copies
from deltasim.training.token_cache import TokenCache

MATCH = 4 / 255
"""Largest pixel difference on the mask for a transition to count as a scroll."""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("ckpt", type=Path)
    parser.add_argument("--store", type=Path, required=True)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    ckpt = load_checkpoint(args.ckpt)
    components = build_components(ckpt.config)
    ckpt.load_into("tokenizer", components.tokenizer)
    tokenizer = components.tokenizer.eval()
    config = tokenizer.config
    masks = scroll_masks(7, config.scroll_region, config.scroll_still_box)  # (4, 64, 64)
    gates_seen: list[torch.Tensor] = []
    if tokenizer.scroll_gates is not None:  # record the gates of every decoding
        tokenizer.scroll_gates.register_forward_hook(
            lambda module, inputs, _: gates_seen.append(module.gates(*inputs[1:]).detach()))
    store = EpisodeStore.open(args.store)
    tokens = TokenCache(tokenizer, store, "cpu")
    rows = {"scrolled": [], "other": []}  # per transition: (decoded mse, copy mse, right gate, other gates)
    blocked: list[float] = []  # the gate of the move's direction after a move that did not scroll
    for episode in store.ids("test", complete_only=True):
        data = store.read(episode, 0, store.info(episode).length)
        frames = rearrange(torch.from_numpy(data["frames"]), "t h w c -> t c h w").float() / 255.0
        actions = torch.from_numpy(data["actions"]).long()[: len(frames) - 1]
        prev, nxt = frames[:-1], frames[1:]
        gates_seen.clear()
        with torch.no_grad():
            decoded = tokenizer.decode_ids(prev, actions, tokens.episode_tokens(episode))  # (L-1, 3, 64, 64)
        moved = rearrange(scrolled_copies(prev, 7), "n (d c) h w -> n d c h w", d=4)
        gap = (moved - nxt.unsqueeze(1)).abs().amax(2)  # (L-1, 4, 64, 64)
        match = torch.stack([gap[:, d][:, masks[d]].amax(1) < MATCH for d in range(4)], 1)  # (L-1, 4)
        still = (prev - nxt).abs().amax(1).flatten(1).amax(1) < MATCH  # (L-1,)
        gates = torch.cat(gates_seen) if gates_seen else None  # (L-1, 4, 64, 64)
        dec_mse = ((decoded - nxt) ** 2).mean((1, 2, 3))
        copy_mse = ((prev - nxt) ** 2).mean((1, 2, 3))
        for t in range(len(nxt)):
            scrolled = bool(match[t].any()) and not bool(still[t])
            d = int(match[t].float().argmax()) if scrolled else -1
            mean_gate = ([float(gates[t, k][masks[k]].mean()) for k in range(4)] if gates is not None
                         else [0.0] * 4)
            right = mean_gate[d] if d >= 0 else float("nan")
            others = [g for k, g in enumerate(mean_gate) if k != d]
            rows["scrolled" if scrolled else "other"].append((dec_mse[t].item(), copy_mse[t].item(), right,
                                                              float(np.mean(others))))
            move = int(actions[t]) - 1  # Crafter: moving left moves the view's content right, ...
            if 0 <= move < 4 and not scrolled and (prev[t] - nxt[t]).abs()[:, masks[move]].max() < MATCH:
                blocked.append(mean_gate[move])
    rng = np.random.default_rng(0)
    result = {"ckpt": str(args.ckpt), "store": str(args.store), "gates": tokenizer.scroll_gates is not None}
    for kind, values in rows.items():
        a = np.array(values)
        result[kind] = {"transitions": len(a), "decoded_mse": bootstrap(a[:, 0], rng, rounds=2000),
                        "copy_mse": bootstrap(a[:, 1], rng, rounds=2000)}
        if kind == "scrolled":
            result[kind]["right_gate"] = bootstrap(a[:, 2], rng, rounds=2000)
        result[kind]["other_gates"] = float(a[:, 3].mean())
    result["blocked_moves"] = {"transitions": len(blocked),
                               "gate": bootstrap(np.array(blocked), rng, rounds=2000) if blocked else None}
    print(json.dumps(result, indent=1))
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
