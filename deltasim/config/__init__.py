"""Dataclass configs, one per component, and the presets `paper`, `cpu` and `tiny` as data.

Layout:
- `models`: the networks: `ConvNetConfig`, `TokenizerConfig`, `TransformerConfig`, `WorldModelConfig`
  (and `CRAFTER_NUM_ACTIONS`, the default action count).
- `training`: the learning: `OptimConfig`, `SamplerConfig`, `ActorCriticConfig`, `DynaConfig`.
- `delta_iris`: the root `DeltaIrisConfig` holding all of the above, with `to_json` / `from_json`.
- `presets`: `PRESETS`, the Atari overlays (`ATARI_PROTOCOL`, `ATARI_PAPER_SIZES`, `ENV_OVERLAYS`),
  `set_field` and `make_config`.

Every public name is re-exported here: import from `deltasim.config`, not from the submodules.
"""

from deltasim.config.delta_iris import DeltaIrisConfig
from deltasim.config.models import (
    CRAFTER_NUM_ACTIONS,
    ConvNetConfig,
    TokenizerConfig,
    TransformerConfig,
    WorldModelConfig,
)
from deltasim.config.presets import (
    ATARI_PAPER_SIZES,
    ATARI_PROTOCOL,
    ENV_OVERLAYS,
    PRESETS,
    make_config,
    set_field,
)
from deltasim.config.training import ActorCriticConfig, DynaConfig, OptimConfig, SamplerConfig

__all__ = [
    "ATARI_PAPER_SIZES",
    "ATARI_PROTOCOL",
    "CRAFTER_NUM_ACTIONS",
    "ENV_OVERLAYS",
    "PRESETS",
    "ActorCriticConfig",
    "ConvNetConfig",
    "DeltaIrisConfig",
    "DynaConfig",
    "OptimConfig",
    "SamplerConfig",
    "TokenizerConfig",
    "TransformerConfig",
    "WorldModelConfig",
    "make_config",
    "set_field",
]
