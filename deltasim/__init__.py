"""deltasim: Delta-IRIS world models as Gymnasium simulators.

Importing the package registers the dream envs (`DeltaIris-Crafter-v0`, `DeltaIris-Atari-v0`) with gymnasium.

Threads: unless `OMP_WAIT_POLICY` is already set, importing deltasim *before torch* sets it to `PASSIVE`, so
idle OpenMP threads sleep instead of spinning. With torch's default (active) waiting, two threads on a busy
2-core machine collapsed 3-6x (tokenizer updates, the dream); with passive waiting they degrade gracefully
(`benchmarks/threads_under_load.py`). Set `OMP_WAIT_POLICY=ACTIVE` to keep the spinning, and pass
`--threads N` (every CLI) or call `torch.set_num_threads(N)` to choose the thread count.
"""

import os

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")  # read by OpenMP when torch loads it: before any torch import

from deltasim.dream.registration import register_dream_envs  # noqa: E402

register_dream_envs()

__all__ = ["register_dream_envs"]
