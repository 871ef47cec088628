"""Train the Delta-IRIS tokenizer and transformer world model on an episode store.

python train_world_model.py --data STORE --preset cpu --out ckpt.safetensors
"""

import tyro

from deltasim.training.world_model_stage import WorldModelStageConfig, train_world_model

if __name__ == "__main__":
    print(f"wrote {train_world_model(tyro.cli(WorldModelStageConfig))}")
