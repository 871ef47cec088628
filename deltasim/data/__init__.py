"""Real experience on disk: episodes, the episode store and the segment sampler."""

from deltasim.data.episode import Episode
from deltasim.data.sampler import COMPONENTS, Batch, SegmentSampler
from deltasim.data.store import SPLITS, EpisodeInfo, EpisodeStore, StoreError

__all__ = [
    "COMPONENTS",
    "SPLITS",
    "Batch",
    "Episode",
    "EpisodeInfo",
    "EpisodeStore",
    "SegmentSampler",
    "StoreError",
]
