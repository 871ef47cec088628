"""Session 14: write the event-balanced batches' prior shift into a checkpoint's config (for checkpoints trained
before the readout undid it; the world-model stage and the Dyna loop now write it themselves).

    .venv/bin/python benchmarks/session14/set_event_prior.py IN OUT --store STORE

Same correction as `benchmarks/session13/undo_event_prior.py` (log r_k off the unlock and end logits), but as
`WorldModelConfig.unlock_prior_shift` / `end_prior_shift`, applied by every readout, instead of baked into the
head biases; the tensors are copied unchanged.
"""

import argparse
import json
from pathlib import Path

from deltasim.checkpoint import load_checkpoint, save_checkpoint
from deltasim.data.event_index import EventIndex
from deltasim.data.store import EpisodeStore
from deltasim.training.event_prior import set_event_prior_shift

parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
parser.add_argument("inp", type=Path)
parser.add_argument("out", type=Path)
parser.add_argument("--store", type=Path, required=True)
args = parser.parse_args()
ckpt = load_checkpoint(args.inp)
set_event_prior_shift(ckpt.config, EventIndex(EpisodeStore.open(args.store)))
wm = ckpt.config.world_model
save_checkpoint(args.out, ckpt.config, {}, extra_tensors=ckpt.tensors,
                provenance={**ckpt.provenance, "event_prior_from": str(args.store), "from": str(args.inp)})
print(json.dumps({"unlock_prior_shift": [round(v, 3) for v in wm.unlock_prior_shift],
                  "end_prior_shift": round(wm.end_prior_shift, 3)}))
