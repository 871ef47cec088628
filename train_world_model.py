"""Train the Delta-IRIS tokenizer and transformer world model on an episode store.

    python train_world_model.py --data STORE --preset cpu --out ckpt.safetensors --threads 2
"""

import sys

import tyro

import deltasim  # noqa: F401  (first: sets the OpenMP wait policy before torch loads)
from deltasim.checkpoint import CheckpointError
from deltasim.data.store import StoreError
from deltasim.training.world_model_stage import WorldModelStageConfig, train_world_model

if __name__ == "__main__":
    try:
        stage = tyro.cli(WorldModelStageConfig)
        path = train_world_model(stage)
    except (StoreError, CheckpointError, ValueError, OSError) as err:
        sys.exit(f"train_world_model.py: {err}")
    run_dir = stage.resolved_run_dir()
    print(f"wrote {path}")
    print(f"run dir {run_dir}: eval.json (held-out metrics per evaluation), reconstructions.png, "
          f"tensorboard/ (tensorboard --logdir {run_dir / 'tensorboard'}), train_state.safetensors (--resume)")
