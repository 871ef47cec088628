"""deltasim: Delta-IRIS world models as Gymnasium simulators.

Importing the package registers the dream envs (`DeltaIris-Crafter-v0`) with gymnasium.
"""

from deltasim.dream.registration import register_dream_envs

register_dream_envs()

__all__ = ["register_dream_envs"]
