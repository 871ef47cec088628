"""Markdown tables and target verdicts of `imagination.py`'s results (benchmarks/README.md)."""

from __future__ import annotations

from collections import defaultdict

LABELS = {"delta": "Δ-IRIS", "iris64": "IRIS-64", "iris64-iris": "IRIS-64 (IRIS transformer)"}
"""Table names of the benchmark's models."""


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
            f"| {r['preset']} | {LABELS[r['model']]} | {r['batch']} | {r['dtype']} "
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
        "| preset | dtype | batch | Δ-IRIS frames/s | compared with | its frames/s | ratio | ≥ 10× |",
        "|---|---|---|---|---|---|---|---|",
    ]
    index = {(r["preset"], r["model"], r["batch"], r["dtype"]): r for r in rows}
    ratios: dict[str, list[float]] = defaultdict(list)
    for (preset, model, batch, dtype), r in index.items():
        for other in ("iris64", "iris64-iris"):
            iris = index.get((preset, other, batch, dtype))
            if model != "delta" or iris is None:
                continue
            ratio = r["frames_per_s"] / iris["frames_per_s"]
            ratios[other].append(ratio)
            lines.append(
                f"| {preset} | {dtype} | {batch} | {r['frames_per_s']:.1f} | {LABELS[other]} "
                f"| {iris['frames_per_s']:.1f} | {ratio:.2f}× | {'yes' if ratio >= 10 else 'no'} |"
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
    for other, values in ratios.items():
        met = sum(x >= 10 for x in values)
        lines.append(
            f"- Δ-IRIS ≥ 10× faster per frame than {LABELS[other]} at equal batch: met in {met} of "
            f"{len(values)} configurations (ratios {min(values):.2f}× to {max(values):.2f}×) — "
            f"{'MET' if met == len(values) else 'NOT MET'}."
        )
    cpu256 = index.get(("cpu", "delta", 256, "fp32"))
    if cpu256 and rates:
        best, mix = peak_for(peak, "fp32", cpu256["flops_per_step"])
        got = cpu256["achieved_gflops_s"]
        local = cpu256.get("local_peak_gflops_s")
        _, local_mix = peak_for({"gflops_s": local}, "fp32", cpu256["flops_per_step"]) if local else (0, 0)
        verdict_mix = max(mix, local_mix)  # the higher of the two probes: the conservative verdict
        again = (
            f"; {100 * got / local_mix:.0f}% of the mix peak re-probed in the same process right after the "
            f"timed loop ({local_mix:.1f})" if local_mix else ""
        )
        lines.append(
            f"- `cpu` preset at batch 256 (fp32) ≥ half the measured peak: {got:.1f} GFLOP/s = "
            f"{100 * got / mix:.0f}% of the conv/matmul mix peak ({mix:.1f}) and {100 * got / best:.0f}% "
            f"of the best kernel ({best:.1f}){again} — {'MET' if got >= 0.5 * verdict_mix else 'NOT MET'}"
            + (" (judged on the higher probe)." if local_mix else ".")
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
        "favours IRIS-64. IRIS-64 (IRIS transformer) swaps in IRIS's published 10-layer, 4-head, 256-wide "
        "transformer (the paper's IRIS-64; `paper` preset only).",
        "- Random-init weights; the termination head is biased to never end an episode (random init ends half "
        "the rows every step, which would time resets). FLOPs: conv + matmul + attention of one regular step "
        "plus the amortised re-prime, counted by FlopCounterMode; GroupNorm, activations and sampling uncounted.",
        "- Mix peak = the rate a step with this conv/matmul split would reach at the probe's conv and matmul rates; "
        "given for fp32 only (bf16 has no fast kernel here, so its probe is no ceiling).",
        "- CPU util = process CPU seconds / wall seconds (2.0 = both cores); below 1 the machine was shared. "
        "frames/CPU-s is the load-independent view.",
    ]
    return "\n".join(lines)
