"""Train a Delta-IRIS world model and an agent in its dream with the full Dyna loop, on real Crafter.

python train_agent.py --preset cpu --run-dir runs/cpu            # the native LSTM actor-critic
python train_agent.py --preset tiny --agent sb3:PPO             # any SB3 algorithm, trained in the dream
python train_agent.py --resume runs/cpu                          # continue after a stop or a kill

(installed: `deltasim-train-agent ...`; the code is `deltasim.entry_points.train_agent_main`)
"""

import sys

from deltasim.entry_points import train_agent_main

if __name__ == "__main__":
    sys.exit(train_agent_main())
