"""What the dream's frames keep where the game pays a craft: the table next to the player and the inventory's wood.

    .venv/bin/python benchmarks/session29/craft_frames.py CKPT --store runs/s29/crafttest [--chain 16]
        [--png benchmarks/results/craft_frames_session29_shipped.png]

Session 28's dream, from live states, found the real `make_wood_sword` at the right step 1 time in 68 and the wood
pickaxe 1 in 24 (the game itself, resampled, 94%). Crafter makes a wood tool when the player has wood (>= 1) and a
table stands in the 3x3 tiles around it, and places a table with wood >= 2; the world model reads both from its
I-token frame of that step. Every test-split episode is decoded open loop with its true tokens in chains that
restart from the real frame every `--chain` steps (`DecodedFrameCache`, the frames the dream shows; a frame's age
is its distance from the chain's real frame), and at every step whose action really did one of EVENTS (the store's
`event_steps`, age > 0) this reports: the real frame's table tiles around the player (session 26's tile
classifier) and how many the decoded frame keeps; the wood count in the inventory's wood slot, read from the real
and the decoded frame (the slot's crop nearest to Crafter's own drawing of wood x n, n = 0..9) and how often they
agree; and the same wood agreement at all other decoded steps (age-matched), so a loss at crafts is told from a
loss everywhere; and, over every decoded step, the real table tiles anywhere in view kept by age. The tile classifier
finds no table in dark night frames (it reads them as stone), so the table figures count the tables it finds.
Writes a PNG of real | decoded frames (x3) at up to `--rows` tool-making steps and a JSON of the same name.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import torch

from deltasim.checkpoint import load_checkpoint
from deltasim.data.store import EpisodeStore
from deltasim.models.build import build_components
from deltasim.training.decoded_frame_cache import DecodedFrameCache
from deltasim.training.token_cache import TokenCache

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "session26"))
from wood_frames import MATERIALS, PLAYER, UNIT, classify_tiles, material_textures, save_pairs, spread  # noqa: E402

RESULTS = Path(__file__).resolve().parents[1] / "results"
EVENTS = ("collect_wood", "place_table", "make_wood_pickaxe", "make_wood_sword")
WOOD_NEEDED = {"collect_wood": 0, "place_table": 2, "make_wood_pickaxe": 1, "make_wood_sword": 1}
ITEM_TOP = 7 * UNIT  # the inventory's two rows of 9 slots start below the 7-row local view
WOOD_SLOT = 5  # Crafter draws inventory item i in slot i (health, food, drink, energy, sapling, wood, ...)


def wood_slot_references() -> np.ndarray:
    """(10, 7, 7, 3) float in [0, 1]: the wood slot as Crafter draws it with 0..9 wood (0: an empty slot)."""
    import crafter
    from crafter import engine

    textures = engine.Textures(Path(crafter.__file__).parent / "assets")
    view = engine.ItemView(textures, [9, 2])
    slots = []
    for n in range(10):
        inventory = {name: 0 for name in ("health", "food", "drink", "energy", "sapling")} | {"wood": n}
        canvas = view(inventory, [UNIT, UNIT]).transpose(1, 0, 2)  # (y, x, 3)
        slots.append(canvas[:UNIT, WOOD_SLOT * UNIT:(WOOD_SLOT + 1) * UNIT])
    return np.stack(slots) / 255.0


def wood_counts(frames: np.ndarray, references: np.ndarray) -> np.ndarray:
    """(N, 3, 64, 64) float frames -> (N,) the wood count 0..9 whose drawn slot is nearest the frame's wood slot."""
    x = WOOD_SLOT * UNIT
    crops = frames[:, :, ITEM_TOP:ITEM_TOP + UNIT, x:x + UNIT].transpose(0, 2, 3, 1)  # (N, 7, 7, 3)
    err = ((crops[:, None] - references[None]) ** 2).sum((2, 3, 4))  # (N, 10)
    return err.argmin(1)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("ckpt", type=Path)
    parser.add_argument("--store", type=Path, required=True)
    parser.add_argument("--chain", type=int, default=16)
    parser.add_argument("--rows", type=int, default=12)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--png", type=Path, default=RESULTS / "craft_frames_session29_shipped.png")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    ckpt = load_checkpoint(args.ckpt)
    components = build_components(ckpt.config)
    ckpt.load_into("tokenizer", components.tokenizer)
    store = EpisodeStore.open(args.store)
    decoded = DecodedFrameCache(TokenCache(components.tokenizer, store, "cpu"), chain=args.chain)
    textures, references, table = material_textures(), wood_slot_references(), MATERIALS.index("table")
    around = [(PLAYER[0] + dr, PLAYER[1] + dc) for dr in (-1, 0, 1) for dc in (-1, 0, 1) if dr or dc]
    per_event = {e: {"steps": 0, "ages": [], "real_table_tiles": 0, "kept_table_tiles": 0,
                     "steps_with_real_table": 0, "steps_with_decoded_table": 0, "real_wood_enough": 0,
                     "decoded_wood_enough": 0, "wood_count_agrees": 0} for e in EVENTS}
    agree_by_age = np.zeros((args.chain, 2))  # other steps, per age: steps, wood count agrees
    tables_by_age = np.zeros((args.chain, 2))  # every decoded step, per age: real table tiles, kept in decoded
    crops = []
    episodes = store.ids("test", complete_only=True)
    for episode in episodes:
        record = store.load(episode)
        if record.event_steps is None:
            raise SystemExit(f"{args.store}: episode {episode} records no event_steps")
        real = torch.from_numpy(record.frames).permute(0, 3, 1, 2).float() / 255.0  # (L, 3, 64, 64)
        fake = decoded.episode_frames(episode).float() / 255.0  # (L, 3, 64, 64), real at multiples of chain
        real_tables = classify_tiles(real.numpy(), textures) == table  # (L, 7, 9)
        fake_tables = classify_tiles(fake.numpy(), textures) == table
        real_wood, fake_wood = wood_counts(real.numpy(), references), wood_counts(fake.numpy(), references)  # (L,)
        event_at = {t: e for e in EVENTS for t in record.event_steps.get(e, [])}
        for age in range(1, args.chain):
            real_at, fake_at = real_tables[age :: args.chain], fake_tables[age :: args.chain]
            tables_by_age[age] += (real_at.sum(), (real_at & fake_at).sum())
        for t in range(len(real) - 1):  # frame t, before action t
            age = t % args.chain
            if age == 0:
                continue
            event = event_at.get(t)
            if event is None:
                agree_by_age[age] += (1, real_wood[t] == fake_wood[t])
                continue
            f = per_event[event]
            near_real = [rc for rc in around if real_tables[t][rc]]
            f["steps"] += 1
            f["ages"].append(age)
            f["real_table_tiles"] += len(near_real)
            f["kept_table_tiles"] += sum(bool(fake_tables[t][rc]) for rc in near_real)
            f["steps_with_real_table"] += bool(near_real)
            f["steps_with_decoded_table"] += any(fake_tables[t][rc] for rc in around)
            f["real_wood_enough"] += int(real_wood[t] >= WOOD_NEEDED[event])
            f["decoded_wood_enough"] += int(fake_wood[t] >= WOOD_NEEDED[event])
            f["wood_count_agrees"] += int(real_wood[t] == fake_wood[t])
            if event.startswith("make_"):
                crops.append((event, age, real[t], fake[t]))
    weights = {}
    for event, f in per_event.items():
        ages = np.array(f.pop("ages"), dtype=int)
        f["mean_age"] = float(ages.mean()) if len(ages) else None
        counts = np.bincount(ages, minlength=args.chain)[: args.chain]
        rate = np.divide(agree_by_age[:, 1], agree_by_age[:, 0], out=np.zeros(args.chain), where=agree_by_age[:, 0] > 0)
        weights[event] = float((counts * rate).sum() / max(counts.sum(), 1))
        f["wood_count_agrees_elsewhere_at_these_ages"] = weights[event]
    result = {"ckpt": str(args.ckpt), "store": str(args.store), "chain": args.chain, "test_episodes": len(episodes),
              "events": per_event, "other_steps": int(agree_by_age[:, 0].sum()),
              "wood_count_agrees_elsewhere": float(agree_by_age[:, 1].sum() / max(agree_by_age[:, 0].sum(), 1)),
              "wood_count_agrees_elsewhere_by_age": [round(float(k / n), 3) if n else None
                                                     for n, k in agree_by_age],
              "table_tiles_by_age": {str(a): {"real": int(r), "kept_in_decoded": int(k)}
                                     for a, (r, k) in enumerate(tables_by_age) if a > 0}}
    print(json.dumps(result, indent=1))
    args.png.parent.mkdir(parents=True, exist_ok=True)
    args.png.with_suffix(".json").write_text(json.dumps(result, indent=1))
    if not crops:
        return
    chosen = spread(sorted(crops, key=lambda c: c[1]), args.rows)  # spread over the ages
    save_pairs([(r, f) for _, _, r, f in chosen], args.png, scale=3)
    print(f"wrote {args.png} (rows: {[(c[0], c[1]) for c in chosen]})")


if __name__ == "__main__":
    main()
