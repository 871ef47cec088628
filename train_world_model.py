"""Train the Delta-IRIS tokenizer and transformer world model on an episode store.

    python train_world_model.py --data STORE --preset cpu --out ckpt.safetensors
"""

import sys

import tyro

from deltasim.checkpoint import CheckpointError
from deltasim.data.store import StoreError
from deltasim.training.world_model_stage import WorldModelStageConfig, train_world_model

if __name__ == "__main__":
    stage = tyro.cli(WorldModelStageConfig)
    try:
        path = train_world_model(stage)
    except (StoreError, CheckpointError, ValueError) as err:
        sys.exit(f"train_world_model.py: {err}")
    print(f"wrote {path}")
