"""The training ceiling of one 3x3 convolution by width, and the GroupNorm + SiLU that sits between them.

    .venv/bin/python benchmarks/conv_ceiling.py [--threads 1 2] [--channels 8 16 32 64] [--frames 64]
        [--out benchmarks/results/conv_ceiling.json]

Issue 12 item 3 asks every `cpu`-preset update for >= 50% of the measured fp32 peak. Those updates spend 55-75% of
their time in 3x3 convolutions 8 (I-token CNN, actor-critic encoder) or 16 (tokenizer) channels wide on 64x64
maps. This times one such convolution alone, `--frames` maps of 64x64, C -> C channels: the forward without
gradient (what the dream runs) and the forward + backward of a training step (grad of input and weight), NCHW
and channels_last, median of 7 after a warm-up, FLOPs counted by `FlopCounterMode`, against the same peak probe
as `training_speed.py` (faster of a 2048^3 matmul and a 64-channel channels_last conv, before and after). A
width whose training step alone stays under 50% of the peak bounds every update built from it. Beside it, the
GroupNorm + SiLU pair of the same maps (the presets' groups: one channel per group at width 8, as the I-token
CNN and the actor-critic encoder; four channels per group otherwise, as the tokenizer), forward + backward in ms:
PyTorch's ops on NCHW and on channels_last maps, and the fused kernel with its backward
(`deltasim.models.fused_norm`). Run it alone (the load average is recorded).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from pathlib import Path

import torch
from imagination_probes import fp32_mix_kernels
from torch.utils.flop_counter import FlopCounterMode

RESULTS = Path(__file__).parent / "results"


def median_seconds(step, repeats: int) -> float:
    """Median wall seconds of `step()` over `repeats` calls (the caller warms it up)."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        step()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def conv_rate(channels: int, frames: int, channels_last: bool, train: bool, repeats: int = 7) -> float:
    """GFLOP/s of a C -> C 3x3 convolution on (frames, C, 64, 64): forward only, or forward + backward."""
    torch.manual_seed(0)
    conv = torch.nn.Conv2d(channels, channels, 3, padding=1)
    x = torch.randn(frames, channels, 64, 64)
    if channels_last:
        conv = conv.to(memory_format=torch.channels_last)
        x = x.contiguous(memory_format=torch.channels_last)
    x.requires_grad_(train)

    def step() -> None:
        if train:
            conv(x).sum().backward()
        else:
            with torch.no_grad():
                conv(x)

    step()
    with FlopCounterMode(display=False) as counter:
        step()
    return counter.get_total_flops() / median_seconds(step, repeats) / 1e9


def norm_groups(channels: int) -> int:
    """The `cpu` preset's GroupNorm groups at this width: 8 of 8 channels (I-token CNN, actor-critic encoder),
    else one group per four channels (the tokenizer's 16 -> 4)."""
    return channels if channels <= 8 else channels // 4


def norm_ms(channels: int, frames: int, layout: str, repeats: int = 7) -> float:
    """Milliseconds of silu(group_norm(x)) forward + backward on (frames, C, 64, 64), `norm_groups(C)` groups:
    layout `nchw` / `channels_last` (PyTorch's ops) or `fused` (channels_last, the kernel and its backward)."""
    from deltasim.models.fused_norm import fused_group_norm_silu, group_norm_silu, load_kernel

    torch.manual_seed(0)
    norm = torch.nn.GroupNorm(norm_groups(channels), channels)
    x = torch.randn(frames, channels, 64, 64)
    if layout != "nchw":
        x = x.contiguous(memory_format=torch.channels_last)
    x.requires_grad_(True)
    if layout == "fused" and load_kernel() is None:
        return float("nan")

    def step() -> None:
        with fused_group_norm_silu(layout == "fused"):
            group_norm_silu(norm, x).sum().backward()

    step()
    return 1e3 * median_seconds(step, repeats)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--channels", type=int, nargs="+", default=[8, 16, 32, 64])
    parser.add_argument("--frames", type=int, default=64)
    parser.add_argument("--out", type=Path, default=RESULTS / "conv_ceiling.json")
    args = parser.parse_args()
    load_before = [round(x, 2) for x in os.getloadavg()]
    rows, norms = [], []
    for threads in args.threads:
        torch.set_num_threads(threads)
        before = fp32_mix_kernels(torch.device("cpu"))
        measured = []
        for channels in args.channels:
            for channels_last in (False, True):
                for train in (False, True):
                    rate = conv_rate(channels, args.frames, channels_last, train)
                    measured.append({"threads": threads, "channels": channels, "channels_last": channels_last,
                                     "step": "forward+backward" if train else "forward", "gflops_s": round(rate, 1)})
                    print(json.dumps(measured[-1]), flush=True)
        for channels in args.channels:
            for layout in ("nchw", "channels_last", "fused"):
                norms.append({"threads": threads, "channels": channels, "groups": norm_groups(channels),
                              "layout": layout,
                              "group_norm_silu_fwd_bwd_ms": round(norm_ms(channels, args.frames, layout), 2)})
                print(json.dumps(norms[-1]), flush=True)
        after = fp32_mix_kernels(torch.device("cpu"))
        peak = max(*before.values(), *after.values())
        for row in measured:
            row["peak_gflops_s"] = round(peak, 1)
            row["share_of_peak"] = round(row["gflops_s"] / peak, 3)
        rows += measured
    result = {"frames": args.frames, "map": [64, 64], "kernel": 3, "rows": rows, "group_norm_silu": norms,
              "load_average_before": load_before,
              "load_average_after": [round(x, 2) for x in os.getloadavg()]}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1))
    print("| threads | channels | layout | step | GFLOP/s | share of peak |\n|---|---|---|---|---|---|")
    for r in rows:
        layout = "channels_last" if r["channels_last"] else "NCHW"
        print(f"| {r['threads']} | {r['channels']} | {layout} | {r['step']} | {r['gflops_s']} | "
              f"{100 * r['share_of_peak']:.0f}% |")
    print("\n| threads | channels (groups) | GroupNorm + SiLU fwd + bwd, ms: NCHW | channels_last | fused |\n"
          "|---|---|---|---|---|")
    for i in range(0, len(norms), 3):
        ms = [n["group_norm_silu_fwd_bwd_ms"] for n in norms[i:i + 3]]
        print(f"| {norms[i]['threads']} | {norms[i]['channels']} ({norms[i]['groups']}) | {ms[0]} | {ms[1]} | "
              f"{ms[2]} |")


if __name__ == "__main__":
    main()
