"""Session 9: per-epoch scalars of a Dyna run from its TensorBoard logs.

    .venv/bin/python benchmarks/session9/dyna_curve.py RUN_DIR
"""
import sys
from pathlib import Path

from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

TAGS = ("return/imagined_over_real_reward_per_step", "return/real_collect_reward_per_step", "eval/crafter_score")
run = Path(sys.argv[1])
acc = EventAccumulator(str(run / "tensorboard"), size_guidance={"scalars": 0})
acc.Reload()
available = acc.Tags()["scalars"]
for tag in TAGS:
    match = [t for t in available if t.endswith(tag.split("/", 1)[1])] if tag not in available else [tag]
    for t in match:
        print(t, [(e.step, round(e.value, 4)) for e in acc.Scalars(t)])
