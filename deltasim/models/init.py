"""Weight initialisation shared by the tokenizer and the transformer (facts sheet: minGPT-style init).

Linear and Embedding weights ~ N(0, 0.02), Linear biases 0, LayerNorm weight 1 and bias 0.
Convolutions and GroupNorm keep PyTorch's defaults.
"""

from __future__ import annotations

from torch import nn


def init_weights(module: nn.Module) -> None:
    """Initialise one module in place; use as `model.apply(init_weights)`."""
    if isinstance(module, nn.Linear):
        nn.init.normal_(module.weight, mean=0.0, std=0.02)
        if module.bias is not None:
            nn.init.zeros_(module.bias)
    elif isinstance(module, nn.Embedding):
        nn.init.normal_(module.weight, mean=0.0, std=0.02)
    elif isinstance(module, nn.LayerNorm):
        if module.weight is not None:
            nn.init.ones_(module.weight)
        if module.bias is not None:
            nn.init.zeros_(module.bias)
