"""Train a Delta-IRIS world model and an agent in its dream with the full Dyna loop, on real Crafter.

python train_agent.py --preset cpu --run-dir runs/cpu            # the native LSTM actor-critic
python train_agent.py --preset tiny --agent sb3:PPO             # any SB3 algorithm, trained in the dream
python train_agent.py --resume runs/cpu                          # continue after a stop or a kill
"""

import sys

import tyro

import deltasim  # noqa: F401  (first: sets the OpenMP wait policy before torch loads)
from deltasim.checkpoint import CheckpointError
from deltasim.data.store import StoreError
from deltasim.training.dyna import TrainAgentConfig, train_agent

if __name__ == "__main__":
    try:
        options = tyro.cli(TrainAgentConfig)
        run_dir = train_agent(options)
    except (StoreError, CheckpointError, ValueError, OSError) as err:
        sys.exit(f"train_agent.py: {err}")
    print(f"run finished: {run_dir} (summary in {run_dir / 'summary.md'})")
