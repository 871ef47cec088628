"""Two torch threads on a busy 2-core machine: OpenMP's active (spinning) vs passive wait policy.

    python benchmarks/threads_under_load.py [--seconds 20]

For each setting (2 torch threads with `OMP_WAIT_POLICY` ACTIVE, torch's default, or PASSIVE; 1 thread; deltasim's
default without `--threads`, which counts the busy cores when it starts) and each
load (none; one busy single-threaded process at `nice 19`; one at normal priority), a fresh process runs
`cpu`-preset tokenizer updates (batch 12 x 5) and then dream steps (16 envs, shipped checkpoint) for `--seconds`
each and reports their rates.
Writes `results/threads_under_load.json` and `.md`. Run it alone: it makes its own load.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

RESULTS = Path(__file__).parent / "results"
REPO = Path(__file__).resolve().parents[1]

WORKER = r"""
import json, sys, time
import torch
import deltasim
from deltasim.config import make_config
from deltasim.data.sampler import Batch
from deltasim.models.build import build_components
from deltasim.training.component_trainer import TokenizerTrainer
import gymnasium as gym
seconds = float(sys.argv[1])
from deltasim.threads import apply_threads
threads = apply_threads(None if sys.argv[2] == "default" else int(sys.argv[2]), announce=False)
torch.manual_seed(0)
config = make_config("cpu")
tok = build_components(config).tokenizer
trainer = TokenizerTrainer(tok, config.tokenizer_optim, torch.device("cpu"), False)
b, t = config.tokenizer_optim.batch_size, config.tokenizer_optim.seq_len
batch = Batch(frames=torch.randint(0, 256, (b, t, 3, 64, 64), dtype=torch.uint8),
              actions=torch.randint(0, 17, (b, t)), rewards=torch.zeros(b, t),
              terminated=torch.zeros(b, t, dtype=torch.bool), truncated=torch.zeros(b, t, dtype=torch.bool),
              mask=torch.ones(b, t, dtype=torch.bool), episode_ids=torch.zeros(b, dtype=torch.long),
              starts=torch.zeros(b, dtype=torch.long), unlocked=torch.zeros(b, t, 22, dtype=torch.bool),
              unlocks=torch.zeros(b, t, 22, dtype=torch.bool), unlocks_known=torch.zeros(b, dtype=torch.bool),
              events=torch.zeros(b, t, 22, dtype=torch.bool), events_known=torch.zeros(b, dtype=torch.bool))
trainer.train_step(batch)
n, start = 0, time.perf_counter()
while time.perf_counter() - start < seconds:
    trainer.train_step(batch); n += 1
tok_rate = n / (time.perf_counter() - start)
env = gym.make_vec("DeltaIris-Crafter-v0", num_envs=16, device="cpu")
env.reset(seed=0)
env.step(env.action_space.sample())
n, start = 0, time.perf_counter()
while time.perf_counter() - start < seconds:
    env.step(env.action_space.sample()); n += 16
print(json.dumps({"tokenizer_updates_per_s": tok_rate, "dream_frames_per_s": n / (time.perf_counter() - start),
                  "threads_used": threads}))
"""

SPIN = "import time\nwhile True:\n    sum(range(10000))\n"


def measure(policy: str, load: str, seconds: float, threads: int | None = 2) -> dict:
    """Rates of one worker process (`threads` torch threads; None: deltasim's default, `deltasim.threads`) under
    `load` (`none`, `nice19`, `normal`) with OMP_WAIT_POLICY=`policy`."""
    competitor = None
    if load != "none":
        prefix = ["nice", "-n", "19"] if load == "nice19" else []
        competitor = subprocess.Popen([*prefix, sys.executable, "-c", SPIN])
    try:
        env = {**os.environ, "OMP_WAIT_POLICY": policy}
        env.pop("OMP_NUM_THREADS", None)
        if threads is not None:
            env["OMP_NUM_THREADS"] = str(threads)
        time.sleep(0.5)  # the competitor is spinning before the worker counts busy cores
        arg = "default" if threads is None else str(threads)
        out = subprocess.run([sys.executable, "-c", WORKER, str(seconds), arg], cwd=REPO, env=env, check=True,
                             capture_output=True, text=True)
    finally:
        if competitor is not None:
            competitor.kill()
            competitor.wait()
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--out", type=Path, default=RESULTS / "threads_under_load.json")
    args = parser.parse_args()
    load_before = os.getloadavg()
    rows = []
    for load in ("none", "nice19", "normal"):
        for policy, threads in (("ACTIVE", 2), ("PASSIVE", 2), ("ACTIVE", 1), ("ACTIVE", None)):
            start = time.perf_counter()
            rates = measure(policy, load, args.seconds, threads)
            rows.append({"wait_policy": policy, "threads": "default" if threads is None else threads, "load": load, **rates,
                         "seconds": time.perf_counter() - start})
            print(json.dumps(rows[-1]), flush=True)
    result = {"rows": rows, "seconds_each": args.seconds, "load_average_before": load_before,
              "cpu_count": os.cpu_count()}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1))
    lines = [f"{os.cpu_count()} cores, load average before {load_before[0]:.2f}; "
             f"{args.seconds:.0f} s per measurement.", "",
             "| competing process | wait policy | torch threads | tokenizer updates/s | dream frames/s (16 envs) |",
             "|---|---|---|---|---|"]
    for r in rows:
        used = f" (chose {r['threads_used']})" if r["threads"] == "default" else ""
        lines.append(f"| {r['load']} | {r['wait_policy']} | {r['threads']}{used} | {r['tokenizer_updates_per_s']:.2f} | "
                     f"{r['dream_frames_per_s']:.1f} |")
    args.out.with_suffix(".md").write_text("\n".join(lines) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
