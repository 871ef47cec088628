"""Build the tokenizer and world model from a config, checking that the two agree.

The world model predicts the tokenizer's tokens, so vocabulary, tokens per frame and action count must
match; a mismatch is a config error, reported before any tensor is allocated.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from deltasim.config import DeltaIrisConfig
from deltasim.models.tokenizer import make_tokenizer
from deltasim.models.world_model import WorldModel


@dataclass
class WorldModelComponents:
    """The two learned parts of the simulator."""

    tokenizer: nn.Module
    """`DeltaTokenizer` or `IrisTokenizer`."""
    world_model: WorldModel
    """The transformer world model."""

    def to(self, device: torch.device | str) -> WorldModelComponents:
        """Move both to `device` (in place) and return self."""
        self.tokenizer.to(device)
        self.world_model.to(device)
        return self

    def modules(self) -> dict[str, nn.Module]:
        """By checkpoint prefix."""
        return {"tokenizer": self.tokenizer, "world_model": self.world_model}


def check_config(config: DeltaIrisConfig) -> None:
    """Raise ValueError when the tokenizer and world-model configs disagree."""
    tok, wm = config.tokenizer, config.world_model
    pairs = {
        "vocab_size": (tok.vocab_size, wm.vocab_size),
        "tokens_per_frame": (tok.tokens_per_frame, wm.tokens_per_frame),
        "num_actions": (tok.num_actions, wm.num_actions),
    }
    bad = [f"{k}: tokenizer {a} vs world model {b}" for k, (a, b) in pairs.items() if a != b]
    if bad:
        raise ValueError("tokenizer and world-model configs disagree: " + "; ".join(bad))


def build_components(config: DeltaIrisConfig) -> WorldModelComponents:
    """Fresh, initialised tokenizer and world model for `config`."""
    check_config(config)
    return WorldModelComponents(make_tokenizer(config.tokenizer), WorldModel(config.world_model))
