"""deltasim: Delta-IRIS world models as Gymnasium simulators.

Importing the package registers the dream envs (`DeltaIris-Crafter-v0`, `DeltaIris-Atari-v0`) with gymnasium.

Threads: every command takes `--threads N` (`torch.set_num_threads`; by default the cores that other work of equal
or higher priority leaves free, `deltasim.threads`); OpenMP's wait policy is left to the user
(`OMP_WAIT_POLICY`, read when torch loads). Measured trade-offs on 2 cores: `benchmarks/threads_under_load.py`
and the README's "Threads" note.
"""

from deltasim.dream.registration import register_dream_envs

register_dream_envs()

__all__ = ["register_dream_envs"]
