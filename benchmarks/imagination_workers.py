"""Worker processes of `imagination.py`: each times one configuration in a fresh process and prints a result.

Run through `python benchmarks/imagination.py --worker SPEC_JSON`; see that file's docstring for the method.
"""

from __future__ import annotations

import contextlib
import os
import platform
import resource
import time

import numpy as np
import torch

NUM_ACTIONS = 17
IRIS_TRANSFORMER = {"num_layers": 10, "num_heads": 4, "embed_dim": 256}
"""IRIS's own transformer (facts sheet section 10), for the `iris64-iris` model."""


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
    if spec["model"] == "iris64-iris":  # the paper's comparison: IRIS as published, at 64 tokens per frame
        for name, value in IRIS_TRANSFORMER.items():
            setattr(cfg.world_model.transformer, name, value)
    if spec["model"].startswith("iris64"):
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
        fused_norm=spec.get("fused_norm"),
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
    local_peak = None
    if spec.get("local_peak") and dtype == "fp32":
        from imagination_probes import fp32_mix_kernels  # (that module imports this one)

        local_peak = fp32_mix_kernels(device)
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
        "fused_norm": env.fused_norm,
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
        "local_peak_gflops_s": local_peak,
        "load_mid": load_mid,
    }
