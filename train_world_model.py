"""Train the Delta-IRIS tokenizer and transformer world model on an episode store.

    python train_world_model.py --data STORE --preset cpu --out ckpt.safetensors --threads 2

(installed: `deltasim-train-world-model ...`; the code is `deltasim.entry_points.train_world_model_main`)
"""

import sys

from deltasim.entry_points import train_world_model_main

if __name__ == "__main__":
    sys.exit(train_world_model_main())
