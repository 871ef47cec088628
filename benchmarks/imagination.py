"""Imagination throughput: frames/s of `DreamVectorEnv` (tensor mode) beside IRIS-64, real Crafter and peak FLOP/s.

    .venv/bin/python benchmarks/imagination.py [--device cpu|cuda] [--budget-s 840] [--threads 2]
        [--batches 1 16 64 256] [--presets cpu paper] [--dtypes fp32 bf16] [--profile-batch 64]
        [--no-channels-last] [--cnn-chunk 0]    # turn off the dream's CPU defaults (channels_last, 32-row CNN chunks)

Speed does not depend on training, so every model is built with random init from its preset config
(`build_components(make_config(preset))`) and dreams from a `StartBank` of random uint8 contexts. Two
changes to the random model keep the measurement about imagination: the termination head's output bias is
set to (+20, -20) (random init ends ~50% of the rows every step, which would time resets instead of dreams)
and the horizon is 10^9. Each configuration runs in a fresh subprocess (peak memory = its `ru_maxrss`, or
`torch.cuda.max_memory_allocated` on GPU):

1. reset (burn-in 5 transitions), one warm-up step under `FlopCounterMode` (conv + matmul + attention FLOPs);
2. timed steps with random actions; a step whose sliding window re-primed the KV cache is flagged. Cheap
   configurations run until they have seen three re-primes; expensive ones time fewer steps (at least 2) as
   the per-configuration time budget allows;
3. one re-prime timed on its own (`WorldModel.prime` of `window_keep` blocks for every row, then
   `RowKVCache.load_rows` into a spare cache), so that the steady state is known even when no re-prime fell
   into the timed window.

Steady-state step time = mean regular step + (re-prime cost) / P, where P is the re-prime period of the
sliding window (simulated from the cache sizes) and the re-prime cost is the observed excess of re-prime steps
over regular ones when there were any, else the separately timed one.

IRIS-64 (`iris64`) is the same transformer as the preset with `tokenizer.kind="iris"`, 64 tokens per frame
(tokenizer and world model) and no I-tokens, so a block is [a, z^1..z^64] = 65 tokens. Its `max_blocks`
defaults to 8 (520 tokens): the 5 burn-in blocks plus room to step, sliding window 4 blocks. A 21-block window
like Delta-IRIS's would be 1365 tokens per row and slower per token, so the measured ratio favours IRIS-64.
`iris64-iris` (with the `paper` preset only) is the paper's comparison: the same, with IRIS's own transformer
(10 layers, 4 heads, 256 wide; facts sheet section 10) instead of Delta-IRIS's 3 x 512.

bf16 runs the step under `torch.autocast(device, torch.bfloat16)`. The peak probe times a 2048^3 matmul and
a 64-channel 3x3 conv (N=64, 64x64) in fp32 and bf16 in the same run (sizes shrink where a kernel has no
fast path, e.g. bf16 on an AVX2 CPU). The whole run aims at `--budget-s`: configurations run most important
first (fp32 `cpu`, fp32 `paper`, bf16 at batch 1, ...), expensive ones start from a 1-transition burn-in,
and one whose projected cost exceeds what is left is listed as not run. Workers get OMP_WAIT_POLICY=PASSIVE
(on a shared machine spinning OpenMP threads make 2-thread steps 3-10x slower). Writes
`results/imagination.json` and `results/imagination.md`.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

import torch
from imagination_probes import crafter_worker, peak_worker, profile_worker
from imagination_report import markdown
from imagination_workers import cpu_info, dream_worker

RESULTS = Path(__file__).parent / "results"
WORKERS = {"dream": dream_worker, "peak": peak_worker, "crafter": crafter_worker, "profile": profile_worker}


JEMALLOC = (
    "/usr/lib/x86_64-linux-gnu/libjemalloc.so.2",
    "/usr/lib/aarch64-linux-gnu/libjemalloc.so.2",
    "/usr/lib64/libjemalloc.so.2",
    "/usr/local/lib/libjemalloc.so.2",
)
JEMALLOC_CONF = "dirty_decay_ms:-1,muzzy_decay_ms:-1"  # keep freed pages: no re-faulting of big activations


def worker_environment(omp_wait_policy: str, malloc: str) -> dict[str, str]:
    """The workers' environment: OMP_WAIT_POLICY and, for `malloc="jemalloc"`, jemalloc preloaded.

    Raises FileNotFoundError when jemalloc is asked for and not installed (Debian: `apt-get install
    libjemalloc2`).
    """
    env = dict(os.environ)
    if omp_wait_policy:
        env["OMP_WAIT_POLICY"] = omp_wait_policy
    if malloc == "jemalloc":
        found = [path for path in JEMALLOC if os.path.exists(path)]
        if not found:
            raise FileNotFoundError(f"--malloc jemalloc: none of {JEMALLOC} exists (apt-get install libjemalloc2)")
        env["LD_PRELOAD"] = " ".join(filter(None, [found[0], env.get("LD_PRELOAD", "")]))
        env["MALLOC_CONF"] = JEMALLOC_CONF
    return env


def run_worker(spec: dict, timeout: float, env: dict[str, str]) -> dict:
    """Run one worker in a fresh interpreter (environment `env`); returns its result (or an error) with load
    averages."""
    load_before = os.getloadavg()
    cmd = [sys.executable, __file__, "--worker", json.dumps(spec)]
    start = time.perf_counter()
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=env)
        lines = [x for x in proc.stdout.splitlines() if x.startswith("RESULT ")]
        result = (
            json.loads(lines[-1][7:]) if lines else {"error": proc.stderr[-2000:] or f"rc {proc.returncode}"}
        )
    except subprocess.TimeoutExpired:
        result = {"error": f"timed out after {timeout:.0f} s"}
    result.update(
        spec=spec,
        load_before=load_before,
        load_after=os.getloadavg(),
        process_wall_s=time.perf_counter() - start,
    )
    return result


def projected_step_s(done: list[dict], spec: dict) -> float | None:
    """Step seconds of `spec`, guessed from what ran before (None when nothing relates to it).

    Linear in batch from the largest smaller batch of the same preset, model and dtype (an over-estimate:
    per-frame cost falls with batch); for a first bf16 batch, the fp32 time times the worst bf16/fp32 ratio
    measured so far.
    """
    ok = [r for r in done if "error" not in r and "skipped" not in r]
    key = ("preset", "model", "dtype")
    same = [r for r in ok if all(r[k] == spec[k] for k in key) and r["batch"] < spec["batch"]]
    if same:
        ref = max(same, key=lambda r: r["batch"])
        return ref["steady_step_s"] * spec["batch"] / ref["batch"]
    if spec["dtype"] != "bf16":
        return None
    fp32 = {(r["preset"], r["model"], r["batch"]): r for r in ok if r["dtype"] == "fp32"}
    ratios = [
        r["steady_step_s"] / fp32[r["preset"], r["model"], r["batch"]]["steady_step_s"]
        for r in ok
        if r["dtype"] == "bf16" and (r["preset"], r["model"], r["batch"]) in fp32
    ]
    base = fp32.get((spec["preset"], spec["model"], spec["batch"]))
    return base["steady_step_s"] * max(ratios) if ratios and base else None


# ---------------------------------------------------------------------------------------------- main
def plan(args) -> list[dict]:
    """Configurations in the order they run, most important first, so a tight budget drops the least useful.

    fp32 `cpu` (every batch), fp32 `paper` below batch 256, bf16 at batch 1, fp32 `paper` at 256, other bf16.
    Within a tier, presets, batches and then Delta-IRIS before the IRIS-64s (run back to back).
    """
    specs = []
    for dtype in args.dtypes:
        for preset in args.presets:
            for batch in args.batches:
                for model in args.models:
                    if model == "iris64-iris" and preset != "paper":
                        continue  # IRIS's transformer beside the cpu preset's would compare unlike sizes
                    specs.append(
                        {
                            "kind": "dream",
                            "preset": preset,
                            "model": model,
                            "batch": batch,
                            "dtype": dtype,
                            "device": args.device,
                            "threads": args.threads,
                            "burn_in": 5,
                            "iris_max_blocks": args.iris_max_blocks,
                            "channels_last": args.channels_last,
                            "cnn_chunk": args.cnn_chunk,
                            "fused_norm": args.fused_norm,
                            "max_steps": args.max_steps,
                            # the target row (cpu preset, largest batch, fp32) re-probes the peak in-process
                            "local_peak": preset == "cpu" and dtype == "fp32" and batch == max(args.batches),
                        }
                    )
    largest = max(args.batches)

    def tier(spec: dict) -> int:
        if spec["dtype"] == "fp32":
            return 0 if spec["preset"] == "cpu" else 1 if spec["batch"] < largest else 3
        return 2 if spec["batch"] == min(args.batches) else 4

    return sorted(specs, key=tier)  # stable: keeps the loop order inside a tier


def projected_worker_s(spec: dict, guess: float) -> float:
    """Rough seconds of a worker: reset (~half a step per burn-in transition), 1 warm-up, 2 steps, re-prime."""
    return (0.5 * spec["burn_in"] + 3.5) * guess


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--threads", type=int, default=2, help="torch intra-op threads in every worker")
    parser.add_argument("--batches", type=int, nargs="+", default=[1, 16, 64, 256])
    parser.add_argument("--presets", nargs="+", default=["cpu", "paper"])
    parser.add_argument("--dtypes", nargs="+", default=["fp32", "bf16"], choices=["fp32", "bf16"])
    parser.add_argument("--budget-s", type=float, default=840.0, help="aim for this much wall time in total")
    parser.add_argument("--bf16-share", type=float, default=0.25, help="bf16 timed-loop budget vs fp32's")
    parser.add_argument(
        "--max-steps", type=int, default=0, help="cap on timed steps per configuration (0: none)"
    )
    parser.add_argument("--iris-max-blocks", type=int, default=8)
    parser.add_argument("--models", nargs="+", default=["delta", "iris64", "iris64-iris"],
                        choices=["delta", "iris64", "iris64-iris"])
    parser.add_argument("--channels-last", action=argparse.BooleanOptionalAction, default=True,
                        help="channels_last conv weights (the dream's CPU default; --no-channels-last: off)")
    parser.add_argument("--cnn-chunk", type=int, default=None,
                        help="rows per CNN call (default: the dream's, 32 on CPU; 0: one call)")
    parser.add_argument("--fused-norm", action=argparse.BooleanOptionalAction, default=None,
                        help="fused GroupNorm+SiLU kernel (default: the dream's, on for CPU; --no-fused-norm: off)")
    parser.add_argument("--profile-batch", type=int, default=64, help="profile the cpu preset here (0: skip)")
    parser.add_argument("--profile-steps", type=int, default=15)
    parser.add_argument("--crafter-steps", type=int, default=1000)
    parser.add_argument("--out", type=Path, default=RESULTS / "imagination.json")
    parser.add_argument(
        "--omp-wait-policy",
        default="PASSIVE",
        help="OMP_WAIT_POLICY for the workers ('' keeps the environment's); PASSIVE stops idle "
        "OpenMP threads from spinning, which on a shared machine is 3-10x faster",
    )
    parser.add_argument(
        "--malloc",
        default="system",
        choices=["system", "jemalloc"],
        help="the workers' allocator: the system's (glibc) or jemalloc preloaded (libjemalloc2), which keeps "
        "freed pages instead of returning and re-faulting them",
    )
    parser.add_argument("--worker", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        spec = json.loads(args.worker)
        torch.set_num_threads(spec.get("threads", 2))
        print("RESULT " + json.dumps(WORKERS[spec["kind"]](spec)), flush=True)
        return
    if args.device.startswith("cuda") and not torch.cuda.is_available():
        parser.error(f"--device {args.device}: CUDA is not available here")
    try:
        env = worker_environment(args.omp_wait_policy, args.malloc)
    except FileNotFoundError as err:
        parser.error(str(err))
    start = time.perf_counter()
    base = {"device": args.device, "threads": args.threads}
    results = {
        "device": args.device,
        "machine": {
            "cpu": cpu_info(),
            "torch": torch.__version__,
            "python": platform.python_version(),
            "threads": args.threads,
            "platform": platform.platform(),
            "load_start": os.getloadavg(),
            "gpu": torch.cuda.get_device_name() if args.device.startswith("cuda") else None,
        },
        "settings": {
            k: (str(v) if isinstance(v, Path) else v) for k, v in vars(args).items() if k != "worker"
        },
    }
    print("peak probe ...", flush=True)
    results["peak"] = run_worker({"kind": "peak", **base}, 300, env)
    print("real crafter ...", flush=True)
    results["crafter"] = run_worker(
        {"kind": "crafter", "steps": args.crafter_steps, **base}, 300, env
    )
    if args.profile_batch:
        print(f"profile cpu preset at batch {args.profile_batch} ...", flush=True)
        results["profile"] = run_worker(
            {
                "kind": "profile",
                "preset": "cpu",
                "model": "delta",
                "dtype": "fp32",
                "batch": args.profile_batch,
                "steps": args.profile_steps,
                "burn_in": 5,
                "channels_last": args.channels_last,
                "cnn_chunk": args.cnn_chunk,
                "fused_norm": args.fused_norm,
                **base,
            },
            600,
            env,
        )
    specs = plan(args)
    weights = [
        (2.0 if sp["preset"] == "cpu" else 1.0) * (1.0 if sp["dtype"] == "fp32" else args.bf16_share)
        for sp in specs
    ]
    results["dream"] = []
    dream_start = time.perf_counter()
    for i, spec in enumerate(specs):
        left = args.budget_s - (time.perf_counter() - start)
        # Timed-loop seconds: this config's share of what is left (warm-ups and resets come on top).
        spec["seconds"] = max(1.0, 0.5 * left * weights[i] / sum(weights[i:]))
        guess = projected_step_s(results["dream"], spec)
        label = f"{spec['preset']} {spec['model']} batch {spec['batch']} {spec['dtype']}"
        if guess is not None:
            # A cheap config reaches its steady state from a 5-transition burn-in; an expensive one starts
            # from 1 transition (a smaller reset) and times >= 2 steps plus a separately timed re-prime.
            spec["burn_in"] = 5 if 40 * guess <= 3 * spec["seconds"] else 1
        cost = None if guess is None else projected_worker_s(spec, guess)
        if (cost is not None and cost > left) or left <= 0:
            print(f"skip {label}: projected {cost or 0:.0f} s, {left:.0f} s of budget left", flush=True)
            results["dream"].append(
                {
                    "spec": spec,
                    "skipped": True,
                    "projected_step_s": guess,
                    "projected_cost_s": cost,
                    "budget_left_s": left,
                }
            )
            continue
        print(
            f"[{time.perf_counter() - start:6.0f} s] {label} (loop budget {spec['seconds']:.0f} s, burn-in "
            f"{spec['burn_in']}) ...",
            flush=True,
        )
        r = run_worker(spec, max(180.0, 12 * spec["seconds"]), env)
        results["dream"].append(r)
        if "error" in r:
            print("  failed:", r["error"].splitlines()[-1] if r["error"] else "?", flush=True)
        else:
            print(
                f"  {r['frames_per_s']:.1f} frames/s, {r['steps_timed']} steps ({r['mode']}), "
                f"{r['achieved_gflops_s']:.1f} GFLOP/s, peak {r['peak_memory_mib']:.0f} MiB, "
                f"cpu util {r['cpu_utilisation']:.2f}",
                flush=True,
            )
    results["dream_wall_s"] = time.perf_counter() - dream_start
    results["machine"]["load_end"] = os.getloadavg()
    results["total_wall_s"] = time.perf_counter() - start
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(results, indent=1))
    table = markdown(results)
    args.out.with_suffix(".md").write_text(
        "# Imagination throughput (`benchmarks/imagination.py`)\n\n" + table + "\n"
    )
    print(table)


if __name__ == "__main__":
    main()
