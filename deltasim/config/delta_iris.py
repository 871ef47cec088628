"""The root config `DeltaIrisConfig`, which holds every component's config, and its JSON round trip."""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from typing import Any

from deltasim.config.models import TokenizerConfig, WorldModelConfig
from deltasim.config.training import ActorCriticConfig, DynaConfig, OptimConfig, SamplerConfig


@dataclass
class DeltaIrisConfig:
    """Everything needed to rebuild a trained system: components, optimisation and sampling."""

    preset: str = "cpu"
    """Name of the preset this config was built from."""
    env_id: str = "crafter"
    """Real environment the model is trained for."""
    tokenizer: TokenizerConfig = field(default_factory=TokenizerConfig)
    """The Delta-tokenizer (or the IRIS ablation)."""
    world_model: WorldModelConfig = field(default_factory=WorldModelConfig)
    """The transformer world model."""
    tokenizer_optim: OptimConfig = field(default_factory=OptimConfig)
    """Tokenizer optimisation."""
    world_model_optim: OptimConfig = field(
        default_factory=lambda: OptimConfig(steps_first_epoch=2500, steps_per_epoch=500)
    )
    """World-model optimisation."""
    sampler: SamplerConfig = field(default_factory=SamplerConfig)
    """Segment sampling."""
    actor_critic: ActorCriticConfig = field(default_factory=ActorCriticConfig)
    """The native LSTM actor-critic and its learning in imagination."""
    dyna: DynaConfig = field(default_factory=DynaConfig)
    """The epoch loop of `train_agent.py`."""
    autocast_bf16: bool = True
    """Train under bf16 autocast where the hardware runs it fast (CUDA; CPUs with AVX-512 BF16/AMX)."""

    def to_json(self) -> str:
        """Serialise to JSON (tuples become lists)."""
        return json.dumps(dataclasses.asdict(self), sort_keys=True)

    @classmethod
    def from_json(cls, text: str) -> DeltaIrisConfig:
        """Rebuild a config written by `to_json`; unknown keys are an error."""
        return _from_dict(cls, json.loads(text))


def _from_dict(cls: type, data: dict[str, Any]) -> Any:
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = set(data) - set(fields)
    if unknown:
        raise ValueError(f"{cls.__name__}: unknown config keys {sorted(unknown)}")
    kwargs = {}
    for name, value in data.items():
        default = getattr(cls(), name)
        if dataclasses.is_dataclass(default):
            kwargs[name] = _from_dict(type(default), value)
        elif isinstance(default, tuple):
            kwargs[name] = tuple(value)
        else:
            kwargs[name] = value
    return cls(**kwargs)
