"""Real-experience throughput: env frames/s (1, 2, 4 envs; sync vs async), Crafter reset time with and
without numba, and segment-sampler throughput (segments/s at batch 32 x 21 frames).

    .venv/bin/python benchmarks/collect.py [--steps 3000] [--out benchmarks/results/collect.json]

Writes the JSON results and prints a markdown table (copied into benchmarks/README.md).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from deltasim.data.collector import Collector
from deltasim.data.policies import RandomPolicy
from deltasim.data.sampler import SegmentSampler
from deltasim.data.store import EpisodeStore
from deltasim.envs import make_real_vector_env

RESET_PROBE = """
import sys, time
if sys.argv[1] == "off":
    sys.modules["numba"] = None  # opensimplex falls back to pure Python
import crafter
env = crafter.Env(seed=0)
env.reset()  # first reset pays numba's compile/cache load
times = []
for _ in range(int(sys.argv[2])):
    t = time.perf_counter(); env.reset(); times.append(time.perf_counter() - t)
print(sum(times) / len(times))
"""


def env_throughput(num_envs: int, mode: str, total_steps: int) -> dict:
    """Frames/s of random actions in a real vector env, autoresets included."""
    env = make_real_vector_env("crafter", num_envs, seed=1, vectorization_mode=mode)
    rng = np.random.default_rng(0)
    env.reset()
    env.step(rng.integers(17, size=num_envs))  # warm-up (workers start, numba loads)
    steps = max(1, total_steps // num_envs)
    start = time.perf_counter()
    for _ in range(steps):
        env.step(rng.integers(17, size=num_envs))
    seconds = time.perf_counter() - start
    env.close()
    return {"num_envs": num_envs, "mode": mode, "frames": steps * num_envs, "frames_per_s": steps * num_envs / seconds}


def reset_time(numba: bool, resets: int) -> float:
    """Mean crafter reset seconds in a fresh process, with numba importable or blocked."""
    out = subprocess.run(
        [sys.executable, "-c", RESET_PROBE, "on" if numba else "off", str(resets)],
        capture_output=True, text=True, check=True,
    )
    return float(out.stdout.strip().splitlines()[-1])


def sampler_throughput(frames: int, batches: int) -> dict:
    """Collect `frames` random frames into a temp store, then time batch-32 x 21-frame segment sampling."""
    with tempfile.TemporaryDirectory() as tmp:
        store = EpisodeStore.create(Path(tmp) / "store", env_id="crafter")
        env = make_real_vector_env("crafter", 4, seed=2)
        Collector(env, store).collect(RandomPolicy(17, seed=0), num_steps=frames, progress=False)
        env.close()
        sampler = SegmentSampler(store, alpha=5.0, seed=0)
        sampler.sample("tokenizer", 32, 21)
        start = time.perf_counter()
        for _ in range(batches):
            sampler.sample("tokenizer", 32, 21)
        seconds = time.perf_counter() - start
        return {
            "store_frames": store.num_frames(),
            "store_episodes": store.num_episodes(),
            "batch": [32, 21],
            "segments_per_s": 32 * batches / seconds,
            "batches_per_s": batches / seconds,
        }


def markdown(results: dict) -> str:
    """The table for benchmarks/README.md."""
    lines = ["| envs | mode | frames/s |", "|---|---|---|"]
    lines += [f"| {r['num_envs']} | {r['mode']} | {r['frames_per_s']:.0f} |" for r in results["env"]]
    r = results["reset_s"]
    lines += [
        "",
        "| Crafter reset | seconds |",
        "|---|---|",
        f"| with numba | {r['numba']:.3f} |",
        f"| pure Python | {r['no_numba']:.3f} |",
    ]
    s = results["sampler"]
    lines += [
        "",
        "| sampler (batch 32 x 21, store of "
        f"{s['store_frames']} frames / {s['store_episodes']} episodes) | value |",
        "|---|---|",
        f"| segments/s | {s['segments_per_s']:.0f} |",
        f"| batches/s | {s['batches_per_s']:.1f} |",
    ]
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=3000, help="env frames per configuration")
    parser.add_argument("--resets", type=int, default=5, help="resets timed per numba setting")
    parser.add_argument("--sampler-frames", type=int, default=6000)
    parser.add_argument("--sampler-batches", type=int, default=50)
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "collect.json")
    args = parser.parse_args()
    results = {
        "machine": {"cpus": os.cpu_count(), "platform": platform.platform(), "python": platform.python_version()},
        "env": [env_throughput(n, mode, args.steps) for mode in ("sync", "async") for n in (1, 2, 4)],
        "reset_s": {"numba": reset_time(True, args.resets), "no_numba": reset_time(False, args.resets)},
        "sampler": sampler_throughput(args.sampler_frames, args.sampler_batches),
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(results, indent=1))
    print(markdown(results))


if __name__ == "__main__":
    main()
