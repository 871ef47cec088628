"""Update throughput of the three trainers: samples/s, GFLOP/s and share of the same run's fp32 peak.

    .venv/bin/python benchmarks/training_speed.py --store runs/store [--presets cpu] [--threads 2] [--repeats 3]
        [--batch B T] [--trainers tokenizer world_model actor_critic] [--nchw] [--ac-batch 16 64]
        [--out benchmarks/results/training_speed.json]

For each preset: the tokenizer, world-model (with the token cache, as the world-model stage trains it, and
without) and actor-critic updates on real segments of `--store`, timed as the median of `--repeats` updates
after one warm-up (wall seconds, and the process's CPU seconds: the unit of the reference timings). FLOPs per
update are counted by `torch.utils.flop_counter.FlopCounterMode` (matmuls and convolutions, forward and backward); the peak is the faster of a 2048^3 fp32 matmul and a 64-channel
channels_last 3x3 convolution measured in the same process (`imagination_probes.fp32_mix_kernels`). Run it
alone on the machine (the load average is recorded). `--batch B T` sets the tokenizer's and world model's
batch to B segments of T frames (the reference code was timed at `paper` sizes with 8 x 21: the `paper` preset's
own tokenizer batch does not fit in 24 GiB of RAM). The trainers run in their CPU training layout (channels_last
convolutions with the fused GroupNorm + SiLU kernel, `cnn_inference.training_layout`); `--nchw` also times each
update with it off (rows `*_nchw`, PyTorch's NCHW ops: the trainers before session 15), alternating with the
layout's rows update by update on the same batch, so that both see the same machine. `--ac-batch B ...` also
times the actor-critic update with B imagined rows instead of the preset's (rows `actor_critic_batch{B}`): the
dream's CNNs and KV-cached matmuls run B rows at a time, so the share of peak rises with B.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import statistics
import time
from pathlib import Path

import torch
from imagination_probes import fp32_mix_kernels
from torch.utils.flop_counter import FlopCounterMode

from deltasim.config import make_config
from deltasim.data.sampler import SegmentSampler
from deltasim.data.store import EpisodeStore
from deltasim.dream.starts import StoreStarts
from deltasim.models.actor_critic import ActorCritic
from deltasim.models.build import build_components
from deltasim.training.actor_critic_trainer import ActorCriticTrainer
from deltasim.training.component_trainer import TokenizerTrainer, WorldModelTrainer
from deltasim.training.token_cache import TokenCache

RESULTS = Path(__file__).parent / "results"


def timed(steps: dict[str, object], repeats: int) -> dict[str, tuple[float, float, float]]:
    """Per named `step()`: (median wall seconds and median process CPU seconds over `repeats` calls after a
    warm-up, FLOPs of one call). With several steps the calls alternate, one of each per repeat."""
    flops = {}
    for name, step in steps.items():
        step()
        with FlopCounterMode(display=False) as counter:
            step()
        flops[name] = float(counter.get_total_flops())
    times = {name: [] for name in steps}
    cpu = {name: [] for name in steps}
    for _ in range(repeats):
        for name, step in steps.items():
            start, start_cpu = time.perf_counter(), time.process_time()
            step()
            times[name].append(time.perf_counter() - start)
            cpu[name].append(time.process_time() - start_cpu)
    return {name: (statistics.median(times[name]), statistics.median(cpu[name]), flops[name]) for name in steps}


TRAINERS = ("tokenizer", "world_model", "actor_critic")


def measure(preset: str, store: EpisodeStore, repeats: int, batch: tuple[int, int] | None = None,
            trainers: tuple[str, ...] = TRAINERS, nchw: bool = False, ac_batches: tuple[int, ...] = ()) -> dict:
    """Rows of one preset: per trainer, seconds per update, samples/s and GFLOP/s."""
    torch.manual_seed(0)
    config = make_config(preset)
    if batch is not None:
        for optim in (config.tokenizer_optim, config.world_model_optim):
            optim.batch_size, optim.seq_len = batch
    components = build_components(config)
    device = torch.device("cpu")
    sampler = SegmentSampler(store, "train", alpha=config.sampler.alpha, seed=0)
    tok, wm = config.tokenizer_optim, config.world_model_optim
    tok_trainer = TokenizerTrainer(components.tokenizer, tok, device, False)
    wm_trainer = WorldModelTrainer(components.world_model, components.tokenizer, wm, device, False)
    rows = {}

    def row(name: str, trainer, step, samples: int, unit: str) -> None:
        def with_layout(on: bool):
            def run() -> None:
                trainer.cpu_layout = on
                step()
            return run

        steps = {name: with_layout(True)} | ({f"{name}_nchw": with_layout(False)} if nchw else {})
        for key, (seconds, cpu_seconds, flops) in timed(steps, repeats).items():
            rows[key] = {"s_per_update": round(seconds, 4), "cpu_s_per_update": round(cpu_seconds, 4),
                         f"{unit}_per_s": round(samples / seconds, 1),
                         "gflop_per_update": round(flops / 1e9, 2), "gflops_s": round(flops / seconds / 1e9, 1)}
            print(preset, key, json.dumps(rows[key]), flush=True)
        trainer.cpu_layout = True

    if "tokenizer" in trainers:
        tok_batch = sampler.sample("tokenizer", tok.batch_size, tok.seq_len)
        row("tokenizer", tok_trainer, lambda: tok_trainer.train_step(tok_batch), tok.batch_size * (tok.seq_len - 1),
            "transitions")
    if "world_model" in trainers:
        wm_batch = sampler.sample("world_model", wm.batch_size, wm.seq_len)
        row("world_model_reencoding", wm_trainer, lambda: wm_trainer.train_step(wm_batch),
            wm.batch_size * wm.seq_len, "frames")
        wm_trainer.token_cache = TokenCache(components.tokenizer, store, device)
        wm_trainer.token_cache.batch_tokens(wm_batch)  # encode these episodes before timing, as in a long run
        row("world_model_token_cache", wm_trainer, lambda: wm_trainer.train_step(wm_batch),
            wm.batch_size * wm.seq_len, "frames")
    if "actor_critic" not in trainers:
        return rows
    for i, rows_per_update in enumerate((config.actor_critic.batch_size, *ac_batches)):
        ac = dataclasses.replace(config.actor_critic, batch_size=rows_per_update)
        ac_trainer = ActorCriticTrainer(ActorCritic(ac), components.tokenizer, components.world_model,
                                        StoreStarts(sampler, ac.burn_in), ac, "cpu", seed=0)
        contexts = ac_trainer.sample_contexts()  # one batch of starts for every timed update, as for the others
        name = "actor_critic" if i == 0 else f"actor_critic_batch{rows_per_update}"  # i = 0: the preset's batch
        row(name, ac_trainer, lambda t=ac_trainer, c=contexts: t.train_step(c), ac.batch_size * ac.horizon,
            "imagined_steps")
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--store", type=Path, required=True)
    parser.add_argument("--presets", nargs="+", default=["cpu"], choices=["cpu", "paper"])
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--batch", type=int, nargs=2, metavar=("B", "T"), default=None)
    parser.add_argument("--trainers", nargs="+", default=list(TRAINERS), choices=TRAINERS)
    parser.add_argument("--nchw", action="store_true", help="also time every update without the CPU layout")
    parser.add_argument("--ac-batch", type=int, nargs="*", default=[],
                        help="also time the actor-critic update with these numbers of imagined rows")
    parser.add_argument("--out", type=Path, default=RESULTS / "training_speed.json")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    store = EpisodeStore.open(args.store)
    before = fp32_mix_kernels(torch.device("cpu"))
    batch = None if args.batch is None else tuple(args.batch)
    presets = {preset: measure(preset, store, args.repeats, batch, tuple(args.trainers), args.nchw,
                               tuple(args.ac_batch))
               for preset in args.presets}
    after = fp32_mix_kernels(torch.device("cpu"))
    peak = max(*before.values(), *after.values())
    for rows in presets.values():
        for r in rows.values():
            r["share_of_peak"] = round(r["gflops_s"] / peak, 3)
    result = {"threads": args.threads, "batch": batch, "peak_gflops_s": round(peak, 1), "probes": {"before": before, "after": after},
              "presets": presets, "load_average": [round(x, 2) for x in os.getloadavg()],
              "cpu": platform.processor() or platform.machine()}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1))
    print(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
