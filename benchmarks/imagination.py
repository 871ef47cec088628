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

IRIS-64 is the same transformer as the preset with `tokenizer.kind="iris"`, 64 tokens per frame (tokenizer
and world model) and no I-tokens, so a block is [a, z^1..z^64] = 65 tokens. Its `max_blocks` defaults to 8
(520 tokens): the 5 burn-in blocks plus room to step, sliding window 4 blocks. A 21-block window like
Delta-IRIS's would be 1365 tokens per row and slower per token, so the measured ratio favours IRIS-64.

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
import contextlib
import json
import os
import platform
import resource
import subprocess
import sys
import time
from collections import defaultdict
from pathlib import Path

import numpy as np
import torch

RESULTS = Path(__file__).parent / "results"
NUM_ACTIONS = 17


# ---------------------------------------------------------------------------------------------- helpers
def sync(device: torch.device) -> None:
    """Wait for queued device work (no-op on CPU)."""
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def autocast(device: torch.device, dtype: str):
    """bf16 autocast context, or a null context for fp32."""
    if dtype == "bf16":
        return torch.autocast(device.type, dtype=torch.bfloat16)
    return contextlib.nullcontext()


def peak_memory_mib(device: torch.device) -> float:
    """Peak memory of this process so far: device memory on CUDA, max RSS on CPU."""
    if device.type == "cuda":
        return torch.cuda.max_memory_allocated(device) / 2**20
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # KiB on Linux


def sdpa_cpu_flops(q, k, v, *args, out_shape=None, **kwargs) -> int:
    """FLOPs of CPU flash attention (FlopCounterMode has no entry for it): QK^T and PV."""
    b, h, t, d = q
    return 2 * b * h * t * k[2] * d + 2 * b * h * t * k[2] * v[3]


def flop_counter():
    """A FlopCounterMode that also counts CPU scaled-dot-product attention."""
    from torch.utils.flop_counter import FlopCounterMode

    mapping = {torch.ops.aten._scaled_dot_product_flash_attention_for_cpu: sdpa_cpu_flops}
    return FlopCounterMode(display=False, custom_mapping=mapping)


def split_flops(counter) -> dict[str, int]:
    """{"conv": ..., "matmul": ..., "attention": ...} from a FlopCounterMode's global counts."""
    out = {"conv": 0, "matmul": 0, "attention": 0}
    for op, n in counter.get_flop_counts().get("Global", {}).items():
        name = str(op)
        key = "conv" if "conv" in name else "attention" if "attention" in name else "matmul"
        out[key] += int(n)
    return out


def reprime_period(max_tokens: int, tpb: int, window: int, use_i: bool) -> int:
    """Steps between two sliding-window re-primes once the window is in its steady state."""
    after = window * tpb + int(use_i) + tpb  # cache length after the step that re-primed
    steps = 1
    while after + tpb <= max_tokens:
        after += tpb
        steps += 1
    return steps


def cpu_info() -> dict:
    """Model name, relevant ISA flags and what torch makes of them."""
    model, flags = platform.processor(), set()
    with contextlib.suppress(OSError), open("/proc/cpuinfo") as f:
        for line in f:
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
            elif line.startswith("flags"):
                flags = set(line.split(":", 1)[1].split())
    wanted = ["avx2", "fma", "avx512f", "avx512_bf16", "amx_bf16", "amx_tile"]
    return {
        "model": model,
        "logical_cpus": os.cpu_count(),
        "flags": {f: f in flags for f in wanted},
        "torch_cpu_capability": torch.backends.cpu.get_cpu_capability(),
        "mkldnn_bf16_supported": bool(torch.ops.mkldnn._is_mkldnn_bf16_supported()),
    }


# ---------------------------------------------------------------------------------------------- workers
def build_env(spec: dict, device: torch.device):
    """Random-init components for `spec` and a tensor-mode DreamVectorEnv over random real-looking starts."""
    from deltasim.config import make_config
    from deltasim.dream.dream_env import DreamVectorEnv
    from deltasim.dream.starts import StartBank, StartContexts
    from deltasim.models.build import build_components
    from deltasim.models.cnn_inference import convert_channels_last

    cfg = make_config(spec["preset"])
    if spec["model"] == "iris64":
        cfg.tokenizer.kind = "iris"
        cfg.tokenizer.tokens_per_frame = cfg.world_model.tokens_per_frame = 64
        cfg.world_model.use_i_tokens = False
        cfg.world_model.transformer.max_blocks = spec["iris_max_blocks"]
    torch.manual_seed(0)
    comps = build_components(cfg).to(device)
    if spec["channels_last"]:  # like gym.make: an env that owns its models converts them once
        convert_channels_last(comps.tokenizer, comps.world_model)
    with torch.no_grad():
        comps.world_model.head_ends[-1].bias.copy_(torch.tensor([20.0, -20.0]))  # never terminate
    g = torch.Generator().manual_seed(0)
    s, n = 32, spec["burn_in"]
    contexts = StartContexts(
        torch.randint(0, 256, (s, n + 1, 64, 64, 3), dtype=torch.uint8, generator=g),
        torch.randint(0, NUM_ACTIONS, (s, n), generator=g),
        torch.ones(s, n + 1, dtype=torch.bool),
    )
    env = DreamVectorEnv(
        comps.tokenizer,
        comps.world_model,
        StartBank(contexts),
        num_envs=spec["batch"],
        device=device,
        horizon=10**9,
        tensor_mode=True,
        channels_last=spec["channels_last"],
        cnn_chunk=spec["cnn_chunk"],
    )
    if spec["dtype"] == "bf16":
        keep_history_dtype(env.dream.history)
    return cfg, comps, env


def keep_history_dtype(history) -> None:
    """Under autocast the I-token CNN returns bf16 while `BlockHistory` stores fp32 I-tokens, and its
    index_put refuses mixed dtypes: cast on the way in (a benchmark-side workaround, reported upstream)."""
    append = history.append

    def append_cast(iembs, actions, tokens):
        if iembs is not None and history.iembs is not None:
            iembs = iembs.to(history.iembs.dtype)
        return append(iembs, actions, tokens)

    history.append = append_cast


def time_reprime(comps, env, batch: int, device: torch.device, dtype: str) -> tuple[float, dict]:
    """Seconds and FLOPs of one sliding-window re-prime of every row (public WorldModel API)."""
    wm, dream = comps.world_model, env.dream
    w, k = dream.window_keep, wm.num_tokens
    g = torch.Generator(device=device).manual_seed(1)
    actions = torch.randint(0, NUM_ACTIONS, (batch, w), device=device, generator=g)
    tokens = torch.randint(0, wm.config.vocab_size, (batch, w, k), device=device, generator=g)
    e = wm.config.transformer.embed_dim
    iembs = torch.randn(batch, w + 1, e, device=device, generator=g) if wm.config.use_i_tokens else None
    target = wm.new_row_cache(batch, device)
    rows = np.arange(batch)

    def reprime():
        scratch = wm.new_cache(batch, device)
        wm.prime(scratch, None, actions, tokens, frame_embeddings=iembs)
        target.load_rows(rows, scratch)

    with torch.no_grad(), autocast(device, dtype):
        with flop_counter() as counter:
            reprime()  # also the warm-up
        times = []
        for _ in range(3):
            sync(device)
            start = time.perf_counter()
            reprime()
            sync(device)
            times.append(time.perf_counter() - start)
            if sum(times) > 2.0:
                break
    return float(np.median(times)), split_flops(counter)


def dream_worker(spec: dict) -> dict:
    """Time one configuration; see the module docstring."""
    device = torch.device(spec["device"])
    if device.type == "cuda":
        torch.cuda.reset_peak_memory_stats(device)
    t0 = time.perf_counter()
    cfg, comps, env = build_env(spec, device)
    batch, dtype, dream = spec["batch"], spec["dtype"], env.dream
    g = torch.Generator(device=device).manual_seed(2)
    act = lambda: torch.randint(0, NUM_ACTIONS, (batch,), device=device, generator=g)  # noqa: E731
    env.reset(seed=0)
    sync(device)
    reset_s = time.perf_counter() - t0
    with flop_counter() as counter, autocast(device, dtype):
        start = time.perf_counter()
        env.step(act())
        sync(device)
    warmup_s = [time.perf_counter() - start]
    step_flops = split_flops(counter)
    wm = comps.world_model
    tpb, max_tokens, use_i = wm.tokens_per_block, wm.max_tokens, wm.config.use_i_tokens
    period = reprime_period(max_tokens, tpb, dream.window_keep, use_i)
    first = 1 + (max_tokens - int(dream.cache.host_lengths[0])) // tpb  # steps from here to the 1st re-prime
    target = first + 2 * period  # three re-primes
    budget = spec["seconds"]
    if warmup_s[0] < 0.25 * budget:  # a plain second warm-up step: the first pays one-off and counting costs
        with autocast(device, dtype):
            start = time.perf_counter()
            env.step(act())
            sync(device)
        warmup_s.append(time.perf_counter() - start)
        target -= 1
    per_step = warmup_s[-1]
    planned = int(min(spec.get("max_steps") or target, max(2, budget // max(per_step, 1e-6))))
    wall, cpu, reprimed = [], [], []
    load_mid = os.getloadavg()
    with autocast(device, dtype):
        for _ in range(planned):
            before = dream.reprimes
            a = act()
            sync(device)
            w0, c0 = time.perf_counter(), time.process_time()
            env.step(a)
            sync(device)
            wall.append(time.perf_counter() - w0)
            cpu.append(time.process_time() - c0)
            reprimed.append(dream.reprimes > before)
            if planned < target and sum(wall) > budget and len(wall) >= 2:
                break
    peak = peak_memory_mib(device)
    reprime_s, reprime_flops = time_reprime(comps, env, batch, device, dtype)
    wall_a, flag = np.array(wall), np.array(reprimed)
    mode = "steady" if flag.sum() >= 2 else "short"  # steady: several re-primes seen in the timed window
    regular = float(wall_a[~flag].mean()) if (~flag).any() else float(wall_a.mean())
    observed = float(wall_a[flag].mean() - regular) if flag.any() and (~flag).any() else None
    reprime_cost = observed if observed is not None else reprime_s
    steady = regular + max(reprime_cost, 0.0) / period
    flops = {k: step_flops[k] + reprime_flops[k] / period for k in step_flops}
    total_flops = sum(flops.values())
    return {
        **{k: spec[k] for k in ("preset", "model", "batch", "dtype", "device", "threads", "burn_in")},
        "channels_last": bool(spec.get("channels_last")),
        "cnn_chunk": dream.cnn_chunk,
        "max_blocks": cfg.world_model.transformer.max_blocks,
        "tokens_per_block": tpb,
        "window_keep": dream.window_keep,
        "reprime_period": period,
        "params_m": sum(p.numel() for m in (comps.tokenizer, wm) for p in m.parameters()) / 1e6,
        "mode": mode,
        "reset_s": reset_s,
        "warmup_s": warmup_s,
        "steps_timed": len(wall),
        "step_wall_s": wall,
        "step_cpu_s": cpu,
        "step_reprimed": [bool(x) for x in reprimed],
        "regular_step_s": regular,
        "reprime_excess_observed_s": observed,
        "reprime_probe_s": reprime_s,
        "steady_step_s": steady,
        "frames_per_s": batch / steady,
        "mean_step_s": float(wall_a.mean()),
        "cpu_utilisation": float(np.sum(cpu) / np.sum(wall)),
        "flops_per_step": flops,
        "gflops_per_step": total_flops / 1e9,
        "achieved_gflops_s": total_flops / steady / 1e9,
        "peak_memory_mib": peak,
        "load_mid": load_mid,
    }


def peak_worker(spec: dict) -> dict:
    """GFLOP/s of a matmul and a 3x3 conv, fp32 and bf16 (NCHW and channels_last), at growing sizes.

    Each kernel starts small and doubles towards the target size (2048^3 matmul, N=64 conv) while one call
    takes under 0.25 s, so that kernels with no fast path here (bf16 without AVX-512 BF16) stay affordable;
    the size reached is recorded with the rate.
    """
    device = torch.device(spec["device"])

    def rate(make, sizes, flops_of) -> dict:
        for size in sizes:
            fn = make(size)
            fn()
            sync(device)
            start = time.perf_counter()
            fn()
            sync(device)
            first = time.perf_counter() - start
            if first > 0.25 or size == sizes[-1]:
                break
        times = [first]
        while sum(times) < 1.0 and len(times) < 10:
            start = time.perf_counter()
            fn()
            sync(device)
            times.append(time.perf_counter() - start)
        return {"gflops_s": flops_of(size) / min(times) / 1e9, "size": size}

    def matmul(dtype):
        def make(n):
            a, b = (torch.randn(n, n, device=device, dtype=dtype) for _ in range(2))
            return lambda: a @ b

        return make

    def conv(dtype, ch, channels_last):
        def make(n):
            x = torch.randn(n, ch, 64, 64, device=device, dtype=dtype)
            layer = torch.nn.Conv2d(ch, ch, 3, padding=1).to(device, dtype)
            if channels_last:
                x, layer = (
                    x.to(memory_format=torch.channels_last),
                    layer.to(memory_format=torch.channels_last),
                )
            return lambda: layer(x)

        return make

    out = {}
    with torch.no_grad():
        for dtype, tag in ((torch.float32, "fp32"), (torch.bfloat16, "bf16")):
            out[f"matmul_{tag}"] = rate(matmul(dtype), [256, 512, 1024, 2048], lambda n: 2 * n**3)
            for name, ch, sizes in (("conv64", 64, [1, 4, 16, 64]), ("conv16", 16, [4, 16, 64, 256])):
                for cl in (False, True):
                    key = f"{name}_{tag}" + ("_channels_last" if cl else "")
                    out[key] = rate(
                        conv(dtype, ch, cl), sizes, lambda n, ch=ch: 2 * n * ch * ch * 9 * 64 * 64
                    )
    return {
        "kernels": out,
        "gflops_s": {k: v["gflops_s"] for k, v in out.items()},
        "matmul": "n x n @ n x n (target n=2048)",
        "conv64": "N x 64 x 64 x 64, 64->64 ch 3x3 (target N=64)",
        "conv16": "N x 16 x 64 x 64, 16->16 ch 3x3 (target N=256; the cpu preset's full-resolution stages)",
    }


def crafter_worker(spec: dict) -> dict:
    """Frames/s of one real Crafter env (random actions, resets included)."""
    from deltasim.envs import make_real_env

    env = make_real_env("crafter", seed=0)
    rng = np.random.default_rng(0)
    env.reset()
    env.step(int(rng.integers(NUM_ACTIONS)))
    steps, resets = spec.get("steps", 1000), 0
    start = time.perf_counter()
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(int(rng.integers(NUM_ACTIONS)))
        if terminated or truncated:
            env.reset()
            resets += 1
    seconds = time.perf_counter() - start
    return {"frames": steps, "resets": resets, "seconds": seconds, "frames_per_s": steps / seconds}


def profile_worker(spec: dict) -> dict:
    """Where one imagined step's time goes: exclusive seconds per part, over steps that include a re-prime."""
    import deltasim.dream.imagination as imagination

    device = torch.device(spec["device"])
    _, comps, env = build_env(spec, device)
    wm, tok, dream = comps.world_model, comps.tokenizer, env.dream
    g = torch.Generator(device=device).manual_seed(2)
    act = lambda: torch.randint(0, NUM_ACTIONS, (spec["batch"],), device=device, generator=g)  # noqa: E731
    env.reset(seed=0)
    env.step(act())
    totals: dict[str, float] = defaultdict(float)
    stack: list[list] = []

    def wrap(obj, name: str, label: str, inside: tuple[str, ...] = ()):
        """Time `obj.name` exclusively as `label`, unless called within one of the sections `inside`."""
        fn = getattr(obj, name)

        def timed(*args, **kwargs):
            if any(entry[0] in inside for entry in stack):
                return fn(*args, **kwargs)
            sync(device)
            stack.append([label, time.perf_counter(), 0.0])
            try:
                return fn(*args, **kwargs)
            finally:
                sync(device)
                _, begin, child = stack.pop()
                spent = time.perf_counter() - begin
                totals[label] += spent - child
                if stack:
                    stack[-1][2] += spent

        setattr(obj, name, timed)

    wrap(env, "step", "env overhead (python, masks, outputs)")
    wrap(env, "_check_actions", "action checks (1 host sync)")
    wrap(dream, "_slide_full_rows", "re-prime (sliding window)")
    wrap(wm, "step_action", "transformer: action + heads")
    wrap(wm, "step_token", "transformer: Delta-tokens + head")
    if wm.config.use_i_tokens:
        wrap(wm, "embed_frame", "I-token CNN")
    if hasattr(tok, "frame_cnn"):
        wrap(tok.frame_cnn, "forward", "decoder: previous-frame CNN")
    wrap(tok.decoder, "forward", "decoder: CNN")
    wrap(tok, "decode_ids", "decoder: embed, unpatchify, clamp")
    wrap(imagination, "sample_logits", "sampling (softmax + multinomial)")
    wrap(wm.two_hot, "decode", "reward two-hot decode")
    wrap(dream.history, "append", "block history")
    wrap(env, "_observations", "observations (uint8)")
    steps = spec["steps"]
    start = time.perf_counter()
    for _ in range(steps):
        env.step(act())
    wall = time.perf_counter() - start
    ops = {}
    with torch.profiler.profile(activities=[torch.profiler.ProfilerActivity.CPU]) as prof:
        for _ in range(2):
            env.step(act())
    for evt in prof.key_averages():
        ops[evt.key] = {"self_cpu_s": evt.self_cpu_time_total / 1e6 / 2, "calls": evt.count / 2}
    top = dict(sorted(ops.items(), key=lambda kv: -kv[1]["self_cpu_s"])[:12])
    syncs = sum(ops.get(k, {"calls": 0})["calls"] for k in ("aten::_local_scalar_dense", "aten::item"))
    return {
        **{k: spec[k] for k in ("preset", "model", "batch", "dtype", "device", "threads")},
        "steps": steps,
        "reprimes": dream.reprimes,
        "step_s": wall / steps,
        "parts_s_per_step": {k: v / steps for k, v in sorted(totals.items(), key=lambda kv: -kv[1])},
        "top_ops_self_s_per_step": top,
        "scalar_reads_per_step": syncs,
    }


WORKERS = {"dream": dream_worker, "peak": peak_worker, "crafter": crafter_worker, "profile": profile_worker}


def run_worker(spec: dict, timeout: float, omp_wait_policy: str) -> dict:
    """Run one worker in a fresh interpreter; returns its result (or an error) with load averages."""
    load_before = os.getloadavg()
    cmd = [sys.executable, __file__, "--worker", json.dumps(spec)]
    env = dict(os.environ, OMP_WAIT_POLICY=omp_wait_policy) if omp_wait_policy else None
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


# ---------------------------------------------------------------------------------------------- report
def peak_for(peak: dict, dtype: str, flops: dict) -> tuple[float, float]:
    """(best single-kernel peak, mix peak) for `dtype`: the mix weights conv and matmul FLOPs by their rates."""
    rates = peak.get("gflops_s", {})
    conv = max(rates.get(f"conv64_{dtype}", 0.0), rates.get(f"conv64_{dtype}_channels_last", 0.0))
    mm = rates.get(f"matmul_{dtype}", 0.0)
    if not conv or not mm:
        return 0.0, 0.0
    ideal_s = flops["conv"] / conv + (flops["matmul"] + flops["attention"]) / mm
    return max(conv, mm), sum(flops.values()) / ideal_s


def markdown(results: dict) -> str:
    """Tables and target verdicts for benchmarks/README.md."""
    m, peak = results["machine"], results.get("peak", {})
    rows = [r for r in results["dream"] if "error" not in r and "skipped" not in r]
    lines = [
        f"Machine: {m['cpu']['model']} ({m['cpu']['torch_cpu_capability']}), {m['threads']} torch threads, "
        f"OMP_WAIT_POLICY={results['settings']['omp_wait_policy'] or 'default'}, torch {m['torch']}, device "
        f"{results['device']}; bf16 hardware support (oneDNN): {m['cpu']['mkldnn_bf16_supported']}. "
        f"Load average at start {m['load_start'][0]:.2f}, at end {m['load_end'][0]:.2f} (shared machine). "
        "Random-init models; steady state includes the sliding-window re-primes.",
        "",
        "| preset | model | batch | dtype | frames/s | ms/frame | steady step s | steps timed | re-primes seen "
        "| GFLOP/step | GFLOP/s | % of mix peak | peak MiB | CPU util | frames/CPU-s | load before→after |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        _, mix = peak_for(peak, r["dtype"], r["flops_per_step"])
        pct = f"{100 * r['achieved_gflops_s'] / mix:.0f}%" if mix and r["dtype"] == "fp32" else "n/a"
        lines.append(
            f"| {r['preset']} | {'Δ-IRIS' if r['model'] == 'delta' else 'IRIS-64'} | {r['batch']} | {r['dtype']} "
            f"| {r['frames_per_s']:.1f} | {1000 / r['frames_per_s']:.1f} | {r['steady_step_s']:.3f} "
            f"| {r['steps_timed']} ({r['mode']}) | {sum(r['step_reprimed'])} | {r['gflops_per_step']:.2f} "
            f"| {r['achieved_gflops_s']:.1f} | {pct} | {r['peak_memory_mib']:.0f} | {r['cpu_utilisation']:.2f} "
            f"| {r['frames_per_s'] / r['cpu_utilisation']:.1f} | {r['load_before'][0]:.1f}→{r['load_after'][0]:.1f} |"
        )
    for r in results["dream"]:
        sp = r["spec"]
        if "skipped" in r:
            why = (
                "budget spent"
                if r["projected_step_s"] is None
                else (f"projected {r['projected_step_s']:.0f} s/step (~{r['projected_cost_s']:.0f} s)")
            )
            lines.append(
                f"| {sp['preset']} | {sp['model']} | {sp['batch']} | {sp['dtype']} | not run: {why} with "
                f"{r['budget_left_s']:.0f} s of budget left |"
            )
        elif "error" in r:
            lines.append(
                f"| {sp['preset']} | {sp['model']} | {sp['batch']} | {sp['dtype']} "
                f"| failed: {r['error'].splitlines()[-1][:80]} |"
            )
    lines += [
        "",
        "| preset | dtype | batch | Δ-IRIS frames/s | IRIS-64 frames/s | ratio | ≥ 10× |",
        "|---|---|---|---|---|---|---|",
    ]
    index = {(r["preset"], r["model"], r["batch"], r["dtype"]): r for r in rows}
    ratios = []
    for (preset, model, batch, dtype), r in index.items():
        iris = index.get((preset, "iris64", batch, dtype))
        if model != "delta" or iris is None:
            continue
        ratio = r["frames_per_s"] / iris["frames_per_s"]
        ratios.append(ratio)
        lines.append(
            f"| {preset} | {dtype} | {batch} | {r['frames_per_s']:.1f} | {iris['frames_per_s']:.1f} "
            f"| {ratio:.2f}× | {'yes' if ratio >= 10 else 'no'} |"
        )
    rates = peak.get("gflops_s", {})
    lines += ["", "| peak probe (same run) | GFLOP/s |", "|---|---|"]
    lines += [f"| {k} | {v:.1f} |" for k, v in rates.items()]
    crafter = results.get("crafter", {})
    if "frames_per_s" in crafter:
        lines += [
            "",
            f"Real Crafter (one env, random actions, resets included): {crafter['frames_per_s']:.0f} frames/s.",
        ]
    lines += ["", "Targets:"]
    if ratios:
        met = sum(x >= 10 for x in ratios)
        lines.append(
            f"- Δ-IRIS ≥ 10× faster per frame than IRIS-64 at equal batch: met in {met} of {len(ratios)} "
            f"configurations (ratios {min(ratios):.2f}× to {max(ratios):.2f}×) — "
            f"{'MET' if met == len(ratios) else 'NOT MET'}."
        )
    cpu256 = index.get(("cpu", "delta", 256, "fp32"))
    if cpu256 and rates:
        best, mix = peak_for(peak, "fp32", cpu256["flops_per_step"])
        got = cpu256["achieved_gflops_s"]
        lines.append(
            f"- `cpu` preset at batch 256 (fp32) ≥ half the measured peak: {got:.1f} GFLOP/s = "
            f"{100 * got / mix:.0f}% of the conv/matmul mix peak ({mix:.1f}) and {100 * got / best:.0f}% "
            f"of the best kernel ({best:.1f}) — {'MET' if got >= 0.5 * mix else 'NOT MET'}."
        )
    prof = results.get("profile")
    if prof and "parts_s_per_step" in prof:
        lines += [
            "",
            f"Profile: `{prof['preset']}` preset, batch {prof['batch']}, {prof['dtype']}, {prof['steps']} "
            f"steps with {prof['reprimes'] // prof['batch']} re-prime(s), {prof['step_s']:.3f} s/step "
            "(timers add a little).",
            "",
            "| part | s/step | share |",
            "|---|---|---|",
        ]
        parts = prof["parts_s_per_step"]
        total = sum(parts.values())
        lines += [f"| {k} | {v:.4f} | {100 * v / total:.1f}% |" for k, v in parts.items()]
        groups: dict[str, float] = defaultdict(float)
        for k, v in parts.items():
            groups[k.split(":")[0].split(" (")[0]] += v
        lines += [
            "",
            "Grouped: "
            + ", ".join(
                f"{k} {100 * v / total:.0f}%" for k, v in sorted(groups.items(), key=lambda kv: -kv[1])
            )
            + ".",
        ]
    iris_blocks = results["settings"]["iris_max_blocks"]
    lines += [
        "",
        "How to read this:",
        "- frames/s = batch / steady step time; steady = mean regular step + re-prime cost / re-prime period "
        "(Δ-IRIS `cpu`/`paper`: every 10 steps; IRIS-64: every 4). The re-prime cost is observed in the loop "
        "when the timed window holds re-primes (`steady` rows), else timed on its own (`short` rows, at least "
        "2 timed steps after a warm-up).",
        f"- IRIS-64 = same transformer, unconditioned 64-token tokenizer, no I-tokens, {iris_blocks}-block "
        f"context ({iris_blocks * 65} tokens); a 21-block context would be slower per token, so the ratio "
        "favours IRIS-64.",
        "- Random-init weights; the termination head is biased to never end an episode (random init ends half "
        "the rows every step, which would time resets). FLOPs: conv + matmul + attention of one regular step "
        "plus the amortised re-prime, counted by FlopCounterMode; GroupNorm, activations and sampling uncounted.",
        "- Mix peak = the rate a step with this conv/matmul split would reach at the probe's conv and matmul rates; "
        "given for fp32 only (bf16 has no fast kernel here, so its probe is no ceiling).",
        "- CPU util = process CPU seconds / wall seconds (2.0 = both cores); below 1 the machine was shared. "
        "frames/CPU-s is the load-independent view.",
    ]
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------- main
def plan(args) -> list[dict]:
    """Configurations in the order they run, most important first, so a tight budget drops the least useful.

    fp32 `cpu` (every batch), fp32 `paper` below batch 256, bf16 at batch 1, fp32 `paper` at 256, other bf16.
    Within a tier, presets, batches and then Delta-IRIS before IRIS-64 (each pair runs back to back).
    """
    specs = []
    for dtype in args.dtypes:
        for preset in args.presets:
            for batch in args.batches:
                for model in ("delta", "iris64"):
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
                            "max_steps": args.max_steps,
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
    parser.add_argument("--channels-last", action=argparse.BooleanOptionalAction, default=True,
                        help="channels_last conv weights (the dream's CPU default; --no-channels-last: off)")
    parser.add_argument("--cnn-chunk", type=int, default=None,
                        help="rows per CNN call (default: the dream's, 32 on CPU; 0: one call)")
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
    parser.add_argument("--worker", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        spec = json.loads(args.worker)
        torch.set_num_threads(spec.get("threads", 2))
        print("RESULT " + json.dumps(WORKERS[spec["kind"]](spec)), flush=True)
        return
    if args.device.startswith("cuda") and not torch.cuda.is_available():
        parser.error(f"--device {args.device}: CUDA is not available here")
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
    results["peak"] = run_worker({"kind": "peak", **base}, 300, args.omp_wait_policy)
    print("real crafter ...", flush=True)
    results["crafter"] = run_worker(
        {"kind": "crafter", "steps": args.crafter_steps, **base}, 300, args.omp_wait_policy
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
                **base,
            },
            600,
            args.omp_wait_policy,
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
        r = run_worker(spec, max(180.0, 12 * spec["seconds"]), args.omp_wait_policy)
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
