"""Probe workers of `imagination.py`: the machine's peak FLOP/s, the real Crafter env's speed, and a profile of
where one imagined step's time goes."""

from __future__ import annotations

import time
from collections import defaultdict

import numpy as np
import torch
from imagination_workers import NUM_ACTIONS, build_env, sync


def kernel_rate(device: torch.device, make, sizes: list[int], flops_of) -> dict:
    """Best GFLOP/s of `make(size)()` over repeated calls (at most 1 s or 10 calls).

    The size starts small and doubles towards `sizes[-1]` while one call takes under 0.25 s, so that
    kernels with no fast path here (bf16 without AVX-512 BF16) stay affordable; the size reached is recorded.
    """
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


MATMUL_SIZES = [256, 512, 1024, 2048]
"""Matmul sizes n tried in turn (n x n @ n x n), up to the target 2048."""
CONV_SIZES = {64: [1, 4, 16, 64], 16: [4, 16, 64, 256]}
"""Batch sizes N tried in turn for the 64- and 16-channel convs, up to the targets 64 and 256."""


def matmul_flops(n: int) -> int:
    return 2 * n**3


def matmul_maker(device: torch.device, dtype: torch.dtype):
    """size n -> a call of an n x n @ n x n matmul."""

    def make(n):
        a, b = (torch.randn(n, n, device=device, dtype=dtype) for _ in range(2))
        return lambda: a @ b

    return make


def conv_maker(device: torch.device, dtype: torch.dtype, ch: int, channels_last: bool):
    """size N -> a call of a ch->ch 3x3 conv on N x ch x 64 x 64."""

    def make(n):
        x = torch.randn(n, ch, 64, 64, device=device, dtype=dtype)
        layer = torch.nn.Conv2d(ch, ch, 3, padding=1).to(device, dtype)
        if channels_last:
            x, layer = x.to(memory_format=torch.channels_last), layer.to(memory_format=torch.channels_last)
        return lambda: layer(x)

    return make


def conv_flops(ch: int):
    return lambda n: 2 * n * ch * ch * 9 * 64 * 64


def fp32_mix_kernels(device: torch.device) -> dict[str, float]:
    """GFLOP/s of the two kernels behind the fp32 mix peak (2048^3 matmul, 64-channel channels_last conv at
    N=64), ~2 s: a dream worker times them right after its own loop, so that the target's ratio compares
    rates measured seconds apart in one process (the run's probe and a dream can be minutes apart)."""
    with torch.no_grad():
        return {
            "matmul_fp32": kernel_rate(device, matmul_maker(device, torch.float32), MATMUL_SIZES,
                                       matmul_flops)["gflops_s"],
            "conv64_fp32_channels_last": kernel_rate(device, conv_maker(device, torch.float32, 64, True),
                                                     CONV_SIZES[64], conv_flops(64))["gflops_s"],
        }


def peak_worker(spec: dict) -> dict:
    """GFLOP/s of a matmul and a 3x3 conv, fp32 and bf16 (NCHW and channels_last), at growing sizes
    (`kernel_rate`): 2048^3 matmul, N=64 64-channel conv, N=256 16-channel conv at most."""
    device = torch.device(spec["device"])
    out = {}
    with torch.no_grad():
        for dtype, tag in ((torch.float32, "fp32"), (torch.bfloat16, "bf16")):
            out[f"matmul_{tag}"] = kernel_rate(device, matmul_maker(device, dtype), MATMUL_SIZES, matmul_flops)
            for ch, sizes in CONV_SIZES.items():
                name = f"conv{ch}"
                for cl in (False, True):
                    key = f"{name}_{tag}" + ("_channels_last" if cl else "")
                    out[key] = kernel_rate(device, conv_maker(device, dtype, ch, cl), sizes, conv_flops(ch))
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
    wrap(imagination, "sample_categorical", "sampling (inverse CDF)")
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
