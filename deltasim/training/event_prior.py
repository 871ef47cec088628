"""The prior shift of event-balanced world-model batches, written into the config for the readout to undo.

With a share F of each world-model batch centred on a recorded event (`SamplerConfig.event_fraction`), kind k
(an achievement's first unlock, or the episode's end) sits at a batch position r_k = 1 + F q_k / (T p_k) times
as often as in the data (`EventIndex.batch_rate_ratios`), so the unlock and end heads learn odds r_k times too
high: in session 13 such a dream paid 1.44x the game's unlocks under the agent's own actions. The heads train
on the raw logits; `set_event_prior_shift` writes log r_k into `WorldModelConfig.unlock_prior_shift` and
`end_prior_shift`, which every readout subtracts (`deltasim.models.reward_readout`), so a checkpoint dreams
with calibrated odds. The ratios come from the store the batches were drawn from, so the world-model stage
writes them once and the Dyna loop again before each epoch's world-model updates (its store grows).
"""

from __future__ import annotations

import math

from deltasim.config import DeltaIrisConfig
from deltasim.data.event_index import END_KIND, KIND_NAMES, EventIndex


def event_prior_shift(index: EventIndex, event_fraction: float, seq_len: int,
                      num_achievements: int, every: bool = False) -> tuple[tuple[float, ...], float]:
    """(log r_k per achievement (num_achievements values; () without achievement memory), log r of the end)
    for batches drawn with `event_fraction` and segments of `seq_len` steps from `index`'s store split; `every`:
    for an unlock head that learns every event step (`WorldModelConfig.unlock_targets`)."""
    if event_fraction <= 0 or len(index) == 0:
        return (), 0.0
    ratios = index.batch_rate_ratios(event_fraction, seq_len, every=every)
    logs = [math.log(ratios.get(name, 1.0)) for name in KIND_NAMES]
    unlocks = tuple(logs[:num_achievements]) if num_achievements else ()
    return unlocks, logs[END_KIND]


def set_event_prior_shift(config: DeltaIrisConfig, index: EventIndex | None) -> None:
    """Write the shift of `config`'s event-balanced world-model batches, drawn from `index`'s split, into
    `config.world_model` (no shift when `config.sampler.event_fraction` is 0 or `index` is None)."""
    wm = config.world_model
    if index is None or config.sampler.event_fraction <= 0:
        wm.unlock_prior_shift, wm.end_prior_shift = (), 0.0
        return
    if wm.num_achievements not in (0, len(KIND_NAMES) - 1):
        raise ValueError(f"event prior: the world model tracks {wm.num_achievements} achievements, the event "
                         f"index {len(KIND_NAMES) - 1}")
    wm.unlock_prior_shift, wm.end_prior_shift = event_prior_shift(
        index, config.sampler.event_fraction, config.world_model_optim.seq_len, wm.num_achievements,
        every=wm.unlock_targets == "every",
    )
