"""Warm starts: a run that begins from a checkpoint's weights and from another store's episodes.

`load_weights` copies named components of a checkpoint into freshly built models (strict names and shapes, a
tokenizer of another kind refused); the world-model stage and the Dyna loop both use it. A world model without
achievement memory may start one with it: its tensors are copied, the memory's new ones keep their fresh init with
the unlocked-set embedding at zero, so the warm-started model first predicts exactly as the source did, a fovea
and a pay input (`frames_given_pay`) the same way, and a longer context from a shorter one (`load_world_model`); an actor-critic may gain an unlocked-achievement input (`load_actor_critic`). `seed_store` copies the
complete episodes of one store's split into another, once: a marker file records that the copy finished, so a
run killed mid-copy redoes it on resume instead of training on part of the data.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from pathlib import Path

import torch
from torch import nn
from tqdm.auto import tqdm

from deltasim.checkpoint import CheckpointError, load_checkpoint, load_state_strict
from deltasim.config import DeltaIrisConfig
from deltasim.data.atomic_files import atomic_write
from deltasim.data.store import EpisodeStore

MEMORY_PREFIXES = ("unlocked_embedding.", "head_unlocks.")
"""Tensors of a world model's achievement memory (`WorldModelConfig.num_achievements`)."""
POSITIONS = "position_embedding.weight"
"""A world model's learned absolute positions, (max_blocks * tokens_per_block, E)."""
FOVEA_PREFIX = ("fovea.",)
"""Tensors of a world model's fovea (`WorldModelConfig.fovea_dim`)."""
TILE_TARGET_PREFIX = ("tile_target.",)
"""Tensors of a world model's training-only tile head (`WorldModelConfig.tile_target_weight`)."""
INVENTORY_TARGET_PREFIX = ("inventory_target.",)
"""Tensors of a world model's training-only inventory head (`WorldModelConfig.inventory_target_weight`)."""
PAY_PREFIX = ("pay.",)
"""Tensors of a world model's pay input (`WorldModelConfig.frames_given_pay`)."""
UNLOCKED_INPUT_PREFIX = "unlocked_proj."
"""Tensors of an actor-critic's unlocked-achievement input (`ActorCriticConfig.unlocked_input`)."""
SCROLL_SKIP_PREFIX = ("scroll_gates.",)
"""Tensors of a tokenizer's scroll gates (`TokenizerConfig.scroll_skip_px`)."""
SEEDED_MARKER = "seeded_from.json"
"""File in a store's root written once `seed_store` has copied every episode: the source path and the frames
and episodes copied."""


def with_own_tensors(module: nn.Module, state: dict[str, torch.Tensor], prefixes) -> dict[str, torch.Tensor]:
    """`state` (a file's tensors) plus `module`'s own tensors whose names start with `prefixes`: an input the
    file's model did not have, kept at the module's init (zero, so the module first computes as the file's)."""
    return {**state, **{k: v for k, v in module.state_dict().items() if k.startswith(prefixes)}}


def load_weights(
    path: str | Path,
    modules: dict[str, nn.Module],
    config: DeltaIrisConfig,
    components: Iterable[str] | None = None,
) -> list[str]:
    """Load `components` of checkpoint `path` into `modules[name]`; returns the names loaded.

    `components=None` loads every one of `modules` that the checkpoint holds (at least one). ValueError for an
    empty or unknown component list; CheckpointError when the checkpoint lacks a component, when a tensor's name
    or shape differs, or when its tokenizer is of another kind than `config`'s."""
    ckpt = load_checkpoint(path)
    if components is None:
        components = [name for name in modules if name in ckpt.components()]
        if not components:
            raise CheckpointError(f"{path}: holds none of {sorted(modules)}")
    components = list(components)
    unknown = sorted(set(components) - set(modules))
    if unknown or not components:
        raise ValueError(f"init_components {components}: choose one or more of {sorted(modules)}")
    if "tokenizer" in components and config.tokenizer.kind != ckpt.config.tokenizer.kind:
        raise CheckpointError(
            f"{path}: holds a {ckpt.config.tokenizer.kind!r} tokenizer, this run builds {config.tokenizer.kind!r}"
        )
    for name in components:
        module = modules[name]
        gained = (ckpt.config.tokenizer.scroll_skip_px == 0
                  and any(k.startswith(SCROLL_SKIP_PREFIX) for k in module.state_dict()))
        if name == "world_model":
            load_world_model(ckpt, module)
        elif name == "actor_critic":
            load_actor_critic(ckpt, module)
        elif name == "tokenizer" and gained:  # zero scroll gates: the decoder first decodes as the file's did
            state = with_own_tensors(module, ckpt.state_dict(name), SCROLL_SKIP_PREFIX)
            load_state_strict(module, state, f"{path} [{name}] + zero scroll gates")
        else:
            ckpt.load_into(name, module)
    return components


def load_world_model(ckpt, net: nn.Module) -> None:
    """Load a `Checkpoint`'s world model into `net`. A net with achievement memory may start from a file without
    it (the unlocked-set embedding at zero), a net with a fovea from a file without one (its zero output), a net
    with a tile or inventory head from a file without one (training-only heads, freshly initialised), and a net with a longer
    context (`transformer.max_blocks`) from a file with a shorter one (`longer_positions`): all
    first predict exactly as the file's model on what the file's context holds; anything else must match exactly
    (CheckpointError)."""
    source, own = ckpt.config.world_model, net.state_dict()
    state, gained = ckpt.state_dict("world_model"), []
    if net.config.transformer.max_blocks > source.transformer.max_blocks:
        state = {**state, POSITIONS: longer_positions(state[POSITIONS], net.tokens_per_block,
                                                      net.config.transformer.max_blocks)}
        gained.append(f"context {source.transformer.max_blocks} -> {net.config.transformer.max_blocks} blocks")
    if source.num_achievements == 0 and any(k.startswith(MEMORY_PREFIXES) for k in own):
        state = with_own_tensors(net, state, MEMORY_PREFIXES)
        state["unlocked_embedding.weight"] = state["unlocked_embedding.weight"].clone().zero_()
        gained.append("fresh achievement memory")
    if source.fovea_dim == 0 and any(k.startswith(FOVEA_PREFIX) for k in own):
        state = with_own_tensors(net, state, FOVEA_PREFIX)
        gained.append("a zero fovea")
    if source.tile_target_weight == 0 and any(k.startswith(TILE_TARGET_PREFIX) for k in own):
        state = with_own_tensors(net, state, TILE_TARGET_PREFIX)  # a training-only head: no prediction changes
        gained.append("a fresh tile head")
    if source.inventory_target_weight == 0 and any(k.startswith(INVENTORY_TARGET_PREFIX) for k in own):
        state = with_own_tensors(net, state, INVENTORY_TARGET_PREFIX)  # training-only too
        gained.append("a fresh inventory head")
    if not source.frames_given_pay and any(k.startswith(PAY_PREFIX) for k in own):
        state = with_own_tensors(net, state, PAY_PREFIX)  # zero maps: the frames first ignore the pay
        gained.append("a zero pay input")
    if gained:
        load_state_strict(net, state, f"{ckpt.path} [world_model] + {' + '.join(gained)}")
    else:
        ckpt.load_into("world_model", net)


def longer_positions(table: torch.Tensor, tokens_per_block: int, max_blocks: int) -> torch.Tensor:
    """A position-embedding table (file_blocks * tokens_per_block, E) extended to max_blocks blocks: the file's rows
    kept, every new block a copy of the file's last block (positions the model knows, until training tells the new
    blocks apart). (max_blocks * tokens_per_block, E)."""
    file_blocks, remainder = divmod(table.shape[0], tokens_per_block)
    if remainder or not 1 <= file_blocks <= max_blocks:
        raise CheckpointError(f"position table of {table.shape[0]} rows does not extend to {max_blocks} blocks of "
                              f"{tokens_per_block} tokens")
    last = table[-tokens_per_block:]  # (tokens_per_block, E)
    return torch.cat([table, last.repeat(max_blocks - file_blocks, 1)])


def load_actor_critic(ckpt, net: nn.Module) -> None:
    """Load a `Checkpoint`'s actor-critic into `net`. A net that reads the unlocked achievements
    (`unlocked_input`) may start from a frames-only one: its `unlocked_proj` keeps its zero init, so it first
    acts exactly as the source did; anything else must match exactly (CheckpointError)."""
    gained = any(k.startswith(UNLOCKED_INPUT_PREFIX) for k in net.state_dict())
    if gained and ckpt.config.actor_critic.unlocked_input == 0:
        state = with_own_tensors(net, ckpt.state_dict("actor_critic"), UNLOCKED_INPUT_PREFIX)
        load_state_strict(net, state, f"{ckpt.path} [actor_critic] + a zero unlocked-achievement input")
    else:
        ckpt.load_into("actor_critic", net)


def seed_store(store: EpisodeStore, source: str | Path, split: str = "train", progress: bool = True) -> int:
    """Copy the complete `split` episodes of the store at `source` into `store` (once); returns how many.

    A store already seeded from `source` is left alone (0 copied). A store seeded only in part (a kill during
    the copy) has its `split` cleared and is copied again. ValueError when `source` is not a store of the same
    env and action count, or is `store` itself."""
    source = Path(source)
    seeded = _read_marker(store)
    if seeded is not None:
        if seeded["source"] != str(source.resolve()):
            raise ValueError(f"{store.root} was seeded from {seeded['source']}, not {source}")
        return 0
    with EpisodeStore.open(source) as src:
        if src.root.resolve() == store.root.resolve():
            raise ValueError(f"cannot seed {store.root} from itself")
        actions_differ = None not in (src.num_actions, store.num_actions) and src.num_actions != store.num_actions
        if src.env_id != store.env_id or actions_differ:
            raise ValueError(
                f"{source}: a store of {src.env_id!r} with {src.num_actions} actions; this run needs "
                f"{store.env_id!r} with {store.num_actions}"
            )
        store.clear(split)
        ids = src.ids(split, complete_only=True)
        frames = 0
        for episode_id in tqdm(ids, desc=f"seeding the store from {source}", disable=not progress):
            episode = src.load(episode_id)
            store.put(episode, split)
            frames += len(episode)
    record = {"source": str(source.resolve()), "split": split, "episodes": len(ids), "frames": frames}
    atomic_write(store.root / SEEDED_MARKER, [json.dumps(record, indent=2).encode()])
    return len(ids)


def seeded_frames(store: EpisodeStore) -> int:
    """Frames `seed_store` copied into `store` (0 for a store never seeded)."""
    seeded = _read_marker(store)
    return 0 if seeded is None else int(seeded["frames"])


def _read_marker(store: EpisodeStore) -> dict | None:
    path = store.root / SEEDED_MARKER
    return json.loads(path.read_text()) if path.is_file() else None
