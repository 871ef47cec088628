"""The world model's training-only targets for its action-position state (beyond the paper), built from its config.

The unlock, reward and termination heads read the transformer's state at the action position. Two auxiliary
losses ask that state to keep what a Crafter action's outcome depends on: the tiles around the player
(`tile_target.TileTarget`, `WorldModelConfig.tile_target_weight`) and the inventory counts
(`inventory_target.InventoryTarget`, `WorldModelConfig.inventory_target_weight`). Both read the block's frame, so
both need I-tokens; neither changes a prediction directly.
"""

from __future__ import annotations

from deltasim.config import WorldModelConfig
from deltasim.models.inventory_target import InventoryTarget
from deltasim.models.tile_target import TileTarget


def state_targets(config: WorldModelConfig, frame_shape: tuple[int, int, int]
                  ) -> tuple[TileTarget | None, InventoryTarget | None]:
    """The tile and inventory heads `config` asks for (None where its weight is 0); ValueError for a negative
    weight or a target without I-tokens."""
    e = config.transformer.embed_dim
    for name in ("tile_target_weight", "inventory_target_weight"):
        weight = getattr(config, name)
        if weight < 0 or (weight and not config.use_i_tokens):
            raise ValueError(f"WorldModelConfig: {name} must be >= 0 and needs I-tokens (use_i_tokens), got {weight}")
    tiles = TileTarget(config.fovea_box, e, frame_shape, config.tile_target) if config.tile_target_weight else None
    inventory = InventoryTarget(e) if config.inventory_target_weight else None
    return tiles, inventory
