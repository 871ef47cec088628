"""Can the Δ-tokens show an event at all? The tokenizer's ceiling on the dream's frame consistency.

A dream can only draw an inventory change the tokenizer's tokens can carry. For every transition of a store's test
split this encodes the real frames (the tokenizer's burn-in), decodes the next frame from the real previous frame,
the action and the true tokens, and reads the inventory from the three frames (`crafter_inventory.inventory_counts`,
exact on real frames): per item, how often a real rise (a fall, for health) is shown by the decoded frame, and how
often the decoded frame shows a change of that item where the real one has none. A share far below 100% means the
world model cannot draw the event however well it predicts the tokens; near 100%, the tokens can carry it and the
dream's misses are the world model's.

    .venv/bin/python benchmarks/session37/token_ceiling.py CKPT --store runs/s23/agentmix --out F.json
"""

from __future__ import annotations

import argparse
import json

import numpy as np
import torch
from tqdm.auto import tqdm

from deltasim.checkpoint import load_checkpoint
from deltasim.data.store import EpisodeStore
from deltasim.envs.crafter_inventory import ITEMS, inventory_counts, slot_references
from deltasim.models.build import build_components
from deltasim.models.reconstruction_loss import INVENTORY_ROWS
from deltasim.threads import apply_threads


def wilson_interval(hits: int, total: int, z: float = 1.96) -> list[float]:
    """The 95% Wilson score interval of a share hits / total."""
    p = hits / total
    centre = (p + z * z / (2 * total)) / (1 + z * z / total)
    half = z * np.sqrt(p * (1 - p) / total + z * z / (4 * total * total)) / (1 + z * z / total)
    return [float(centre - half), float(centre + half)]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("ckpt")
    parser.add_argument("--store", default="runs/s23/agentmix")
    parser.add_argument("--episodes", type=int, default=40, help="test episodes read (the first ones)")
    parser.add_argument("--chunk", type=int, default=256)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--no-still-gate-on-inventory", action="store_true",
                        help="ablation: close the decoder's unmoved-copy scroll gate on the inventory rows")
    parser.add_argument("--out", required=True)
    args = parser.parse_args()
    apply_threads(args.threads)
    ckpt = load_checkpoint(args.ckpt)
    tokenizer = build_components(ckpt.config).tokenizer
    ckpt.load_into("tokenizer", tokenizer)
    tokenizer.eval()
    if args.no_still_gate_on_inventory:  # the unmoved previous frame no longer mixed into the inventory strip
        gates = tokenizer.scroll_gates
        if gates is None or not gates.still:
            raise SystemExit(f"{args.ckpt}: its decoder has no unmoved-copy gate")
        gates.masks[4, INVENTORY_ROWS[0]:INVENTORY_ROWS[1]] = 0.0
    refs = slot_references()
    store = EpisodeStore.open(args.store)
    ids, lengths = store.episode_lengths("test")
    before, real, decoded = [], [], []
    for e, n in tqdm(list(zip(ids[: args.episodes], lengths[: args.episodes], strict=True)), desc="episodes"):
        data = store.read(int(e), 0, int(n))
        frames = torch.from_numpy(np.ascontiguousarray(data["frames"])).permute(0, 3, 1, 2).float() / 255.0
        actions = torch.from_numpy(data["actions"][: n - 1].astype(np.int64))
        for lo in range(0, int(n) - 1, args.chunk):
            hi = min(lo + args.chunk, int(n) - 1)
            x, a = frames[lo : hi + 1], actions[lo:hi]
            with torch.no_grad():
                z = tokenizer.burn_in(x[None], a[None])[0]  # (m, K)
                x_hat = tokenizer.decode_ids(x[:-1], a, z, clamp=True)  # (m, 3, 64, 64)
            before.append(inventory_counts(x[:-1], refs))
            real.append(inventory_counts(x[1:], refs))
            decoded.append(inventory_counts(x_hat, refs))
    before, real, decoded = (torch.cat(v).numpy() for v in (before, real, decoded))  # (N, 16)
    result = {"ckpt": args.ckpt, "store": args.store, "still_gate_on_inventory": not args.no_still_gate_on_inventory, "split": "test", "episodes": int(min(args.episodes, len(ids))),
              "transitions": int(len(before)), "items": {}}
    for i, item in enumerate(ITEMS):
        change = real[:, i] < before[:, i] if item == "health" else real[:, i] > before[:, i]
        shown = decoded[:, i] == real[:, i]
        still = real[:, i] == before[:, i]
        false = still & (decoded[:, i] != before[:, i])
        if change.sum() == 0:
            continue
        result["items"][item] = {
            "real_changes": int(change.sum()), "shown": int((change & shown).sum()),
            "shown_share": [float((change & shown).sum() / change.sum()),
                            *wilson_interval(int((change & shown).sum()), int(change.sum()))],
            "unchanged": int(still.sum()), "false_changes": int(false.sum()),
            "false_change_share": float(false.sum() / max(int(still.sum()), 1)),
        }
        print(item, result["items"][item])
    with open(args.out, "w") as f:
        json.dump(result, f, indent=1)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
