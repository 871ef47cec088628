"""Session 21: append every episode of store B (both splits, complete or not) to store A under new ids, so that
two collections run side by side (one process per store) make one store.

    .venv/bin/python benchmarks/session21/merge_stores.py STORE_A STORE_B
"""
import sys

from deltasim.data.store import EpisodeStore

a, b = EpisodeStore.open(sys.argv[1]), EpisodeStore.open(sys.argv[2])
if a.env_id != b.env_id:
    raise SystemExit(f"{sys.argv[2]} holds {b.env_id} episodes, {sys.argv[1]} {a.env_id}")
for split in ("train", "test"):
    for episode_id in b.ids(split):
        a.put(b.load(episode_id), split, complete=b.info(episode_id).complete)
    print(f"{sys.argv[1]} {split}: {a.num_episodes(split)} episodes, {a.num_frames(split)} frames")
