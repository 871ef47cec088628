"""Session 29: the episodes of one or more stores in which the game placed a table or made a tool, copied into a
new store's test split, so the craft probes (`craft_frames.py`, `head_diagnostics.py`, which read test splits)
decode only episodes that hold a craft (the shipped agent crafts in about one episode in five). `--split train`
takes them from the sources' training split instead (what the world model trained on).

    .venv/bin/python benchmarks/session29/craft_store.py OUT STORE [STORE ...] [--split test]
"""
import argparse
from collections import Counter

from deltasim.data.store import EpisodeStore

CRAFTS = ("place_table", "make_wood_pickaxe", "make_wood_sword")
parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
parser.add_argument("out")
parser.add_argument("stores", nargs="+")
parser.add_argument("--split", choices=("train", "test"), default="test")
args = parser.parse_args()
sources = [EpisodeStore.open(p) for p in args.stores]
out = EpisodeStore.create(args.out, env_id=sources[0].env_id)
counts: Counter = Counter()
for store in sources:
    if store.env_id != out.env_id:
        raise SystemExit(f"{store.root}: {store.env_id} episodes, not {out.env_id}")
    for episode in store.ids(args.split, complete_only=True):
        record = store.load(episode)
        if record.event_steps and any(record.event_steps.get(c) for c in CRAFTS):
            out.put(record, "test", complete=True)
            counts.update({k: len(v) for k, v in record.event_steps.items() if k in CRAFTS + ("collect_wood",)})
print(f"{args.out}: {out.num_episodes('test')} episodes, {out.num_frames('test')} frames; events {dict(counts)}")
