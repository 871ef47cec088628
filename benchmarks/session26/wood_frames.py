"""What the dream's frames show where the game pays wood: trees in the decoded frames, real against decoded.

    .venv/bin/python benchmarks/session26/wood_frames.py CKPT --store runs/s23/agentmix [--event collect_wood]
        [--chain 16] [--rows 16] [--png benchmarks/results/wood_frames_session26_shipped.png]

Session 18 found the unlock head's probability at a real `collect_wood` step 0.53 with real frames as I-tokens and
0.11 with the tokenizer's open-loop decodings of the true tokens (the frames the dream shows); session 26 found SB3
PPO trained in the dream 35 points behind the same PPO on the real game at wood and with it at the table,
pickaxe and sword. Every held-out (test split) episode is decoded open loop with its true tokens in chains that
restart from the real frame every `--chain` steps (`DecodedFrameCache`, as the world model sees decoded frames in
training; a frame's age is its distance from the chain's real frame), and each of the 9x7 local-view tiles
(7 px) of the real and the decoded frame is classified as the Crafter material texture nearest to it after a
brightness scale (`classify_tiles`; on real frames a tree is next to the player at 22 of 24 wood events). Reports:
tree tiles of the real frame kept as trees in the decoded one, by age; one step from a real frame, split by
whether the view scrolled (the player moved a tile); at every step whose action really did EVENT (the store's
`event_steps`), the real trees next to the player kept in the decoded frame; the focus box's MSE (the player's
3x3 tiles) there against other steps; and a PNG of real | decoded crops of that box (x4) at `--rows` event
steps, by age. Writes `--png` and a JSON of the same name
(session 26: `benchmarks/results/wood_frames_session26_{shipped,control,scroll7}`).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch
from PIL import Image

from deltasim.checkpoint import load_checkpoint
from deltasim.data.store import EpisodeStore
from deltasim.eval.rollout_fidelity import bootstrap
from deltasim.models.build import build_components
from deltasim.training.decoded_frame_cache import DecodedFrameCache
from deltasim.training.token_cache import TokenCache

RESULTS = Path(__file__).resolve().parents[1] / "results"
MATERIALS = ("water", "grass", "stone", "path", "sand", "tree", "lava", "coal", "iron", "diamond", "table", "furnace")
"""Crafter's ground materials (`crafter/data.yaml`), one texture each."""
UNIT, VIEW = 7, (7, 9)  # pixels per tile; the local view's tiles (rows, columns), drawn from pixel (0, 0)
PLAYER = (3, 4)  # the player's tile (row, column); the tiles it can face are its four neighbours
NEIGHBOURS = ((2, 4), (4, 4), (3, 3), (3, 5))


def material_textures() -> np.ndarray:
    """(M, 7, 7, 3) float in [0, 1]: each material's texture as Crafter draws it at 7 px (nearest resize)."""
    import crafter
    from crafter import engine

    textures = engine.Textures(Path(crafter.__file__).parent / "assets")
    # Crafter keeps textures (x, y); frames are (y, x).
    return np.stack([textures.get(m, (UNIT, UNIT))[..., :3].transpose(1, 0, 2) for m in MATERIALS]) / 255.0


def classify_tiles(frames: np.ndarray, textures: np.ndarray) -> np.ndarray:
    """(N, 3, 64, 64) float frames -> (N, 7, 9) index into MATERIALS of each local-view tile: the texture that,
    scaled by its best brightness factor (night darkens every tile), is nearest in squared error."""
    rows, cols = VIEW
    tiles = frames[:, :, : rows * UNIT, : cols * UNIT].reshape(len(frames), 3, rows, UNIT, cols, UNIT)
    tiles = tiles.transpose(0, 2, 4, 3, 5, 1).reshape(len(frames), rows, cols, -1)  # (N, 7, 9, 147)
    flat = textures.reshape(len(textures), -1)  # (M, 147)
    dots = tiles @ flat.T  # (N, 7, 9, M)
    scale = np.clip(dots / (flat**2).sum(1), 0.3, 1.5)
    err = (tiles**2).sum(-1, keepdims=True) - 2 * scale * dots + scale**2 * (flat**2).sum(1)
    return err.argmin(-1)


def spread(items: list, rows: int) -> list:
    """At most `rows` of `items` (already sorted), evenly spaced from the first to the last."""
    if len(items) <= rows:
        return items
    return [items[i] for i in np.linspace(0, len(items) - 1, rows).round().astype(int)]


def save_pairs(pairs: list[tuple[torch.Tensor, torch.Tensor]], png: Path, scale: int) -> None:
    """A PNG of (3, H, W) float [0, 1] image pairs, one row each, real | decoded, enlarged `scale` times (nearest)."""
    tiles = [torch.cat([r, torch.ones(3, r.shape[1], 2), f], dim=2) for r, f in pairs]  # real | decoded
    pad = torch.ones(3, 2, tiles[0].shape[2])
    grid = torch.cat([t for tile in tiles for t in (tile, pad)], dim=1)  # rows stacked
    image = (grid.permute(1, 2, 0).clamp(0, 1).numpy() * 255).round().astype(np.uint8)
    Image.fromarray(image).resize((image.shape[1] * scale, image.shape[0] * scale), Image.NEAREST).save(png)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("ckpt", type=Path)
    parser.add_argument("--store", type=Path, required=True)
    parser.add_argument("--event", default="collect_wood")
    parser.add_argument("--chain", type=int, default=16)
    parser.add_argument("--rows", type=int, default=16)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--png", type=Path, default=RESULTS / "wood_frames_session26_shipped.png")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    ckpt = load_checkpoint(args.ckpt)
    components = build_components(ckpt.config)
    ckpt.load_into("tokenizer", components.tokenizer)
    top, bottom, left, right = ckpt.config.tokenizer.focus_box
    store = EpisodeStore.open(args.store)
    decoded = DecodedFrameCache(TokenCache(components.tokenizer, store, "cpu"), chain=args.chain)
    event_err, other_err, event_age, other_age, crops = [], [], [], [], []
    textures, tree = material_textures(), MATERIALS.index("tree")
    facing = {"real_tree_neighbours": 0, "kept_in_decoded": 0, "events_with_a_real_tree_neighbour": 0}
    trees_by_age = np.zeros((args.chain, 3))  # per age: real tree tiles, of them decoded as tree, decoded trees
    one_step = np.zeros((2, 2))  # one step from a real frame, [view still, view scrolled]: real trees, kept
    episodes = store.ids("test", complete_only=True)
    for episode in episodes:
        record = store.load(episode)
        if record.event_steps is None:
            raise SystemExit(f"{args.store}: episode {episode} records no event_steps (stores collected since "
                             "session 19 do)")
        steps = set(record.event_steps.get(args.event, []))
        real = torch.from_numpy(record.frames).permute(0, 3, 1, 2).float() / 255.0  # (L, 3, 64, 64)
        fake = decoded.episode_frames(episode).float() / 255.0  # (L, 3, 64, 64), real at multiples of chain
        box_err = ((real - fake)[:, :, top:bottom, left:right] ** 2).mean((1, 2, 3)).numpy()  # (L,)
        classes = classify_tiles(real.numpy(), textures)  # (L, 7, 9) material of every tile
        real_tiles = classes == tree
        fake_tiles = classify_tiles(fake.numpy(), textures) == tree
        for age in range(1, args.chain):
            real_at, fake_at = real_tiles[age :: args.chain], fake_tiles[age :: args.chain]
            trees_by_age[age] += (real_at.sum(), (real_at & fake_at).sum(), fake_at.sum())
        for t in range(1, len(real), args.chain):  # decoded from the real frame t - 1
            scrolled = int((classes[t] != classes[t - 1]).mean() > 0.2)  # a move shifts most tiles by one
            one_step[scrolled] += (real_tiles[t].sum(), (real_tiles[t] & fake_tiles[t]).sum())
        for t in range(len(real) - 1):  # frame t, before action t
            age = t % args.chain
            if age == 0:
                continue
            if t in steps:
                near = [(r, c) for r, c in NEIGHBOURS if real_tiles[t, r, c]]
                facing["events_with_a_real_tree_neighbour"] += bool(near)
                facing["real_tree_neighbours"] += len(near)
                facing["kept_in_decoded"] += sum(bool(fake_tiles[t, r, c]) for r, c in near)
                event_err.append(box_err[t])
                event_age.append(age)
                crops.append((age, real[t, :, top:bottom, left:right], fake[t, :, top:bottom, left:right]))
            else:
                other_err.append(box_err[t])
                other_age.append(age)
    if not event_err:
        raise SystemExit(f"no {args.event} event at a decoded step in the test split of {args.store}")
    event_err, other_err = np.array(event_err), np.array(other_err)
    event_age, other_age = np.array(event_age), np.array(other_age)
    # Other steps reweighted to the events' age mix: decoder drift grows with age, so compare like with like.
    weights = np.bincount(event_age, minlength=args.chain) / len(event_age)
    other_by_age = np.array([other_err[other_age == a].mean() if (other_age == a).any() else 0.0
                             for a in range(args.chain)])
    result = {
        "ckpt": str(args.ckpt), "store": str(args.store), "event": args.event, "chain": args.chain,
        "test_episodes": len(episodes), "event_steps": int(len(event_err)), "other_steps": int(len(other_err)),
        "event_mean_age": float(event_age.mean()),
        "focus_box_mse_at_events": bootstrap(event_err, np.random.default_rng(0), rounds=2000),
        "focus_box_mse_elsewhere": bootstrap(other_err, np.random.default_rng(0), rounds=2000),
        "focus_box_mse_elsewhere_at_event_ages": float((weights * other_by_age).sum()),
        "facing_trees_at_events": facing,
        "one_step_trees": {kind: {"real": int(r), "kept_in_decoded": int(k)}
                           for kind, (r, k) in zip(("view_still", "view_scrolled"), one_step, strict=True)},
        "tree_tiles_by_age": {str(a): {"real": int(r), "kept_in_decoded": int(k), "decoded": int(d)}
                              for a, (r, k, d) in enumerate(trees_by_age) if a > 0},
    }
    print(json.dumps(result, indent=1))
    args.png.parent.mkdir(parents=True, exist_ok=True)
    args.png.with_suffix(".json").write_text(json.dumps(result, indent=1))
    chosen = spread(sorted(crops, key=lambda c: c[0]), args.rows)  # spread over the ages
    save_pairs([(r, f) for _, r, f in chosen], args.png, scale=4)
    print(f"wrote {args.png} and {args.png.with_suffix('.json')} (ages of the rows: {[c[0] for c in chosen]})")


if __name__ == "__main__":
    main()
