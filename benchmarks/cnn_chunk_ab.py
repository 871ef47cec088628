"""Interleaved A/B of training-time CNN row chunks (`deltasim.models.conv.CPU_CHUNK_BYTES`): off vs on.

    .venv/bin/python benchmarks/cnn_chunk_ab.py --store runs/store [--rounds 10] [--out results/cnn_chunk_ab.json]

On the shared 2-core machines one trainer's update time drifts by up to ~50% within a session (the same code's
world-model update measured 0.44 s and 0.66 s an hour apart by `training_speed.py`), so a before/after pair of
runs cannot show a 10% change. Here the two settings alternate update by update in one process, on the same
batch, for the `cpu` preset's tokenizer, world-model (token cache) and actor-critic updates; the medians and
their ratio are written. Run it alone (the load average is recorded).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from pathlib import Path

import torch

import deltasim.models.conv as conv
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


def updates(store: EpisodeStore) -> dict:
    """name -> a callable doing one update of the `cpu` preset's trainer on a fixed batch."""
    torch.manual_seed(0)
    config = make_config("cpu")
    comp = build_components(config)
    sampler = SegmentSampler(store, "train", alpha=config.sampler.alpha, seed=0)
    cpu = torch.device("cpu")
    tok, wm, ac = config.tokenizer_optim, config.world_model_optim, config.actor_critic
    tok_trainer = TokenizerTrainer(comp.tokenizer, tok, cpu, False)
    tok_batch = sampler.sample("tokenizer", tok.batch_size, tok.seq_len)
    wm_trainer = WorldModelTrainer(comp.world_model, comp.tokenizer, wm, cpu, False)
    wm_batch = sampler.sample("world_model", wm.batch_size, wm.seq_len)
    wm_trainer.token_cache = TokenCache(comp.tokenizer, store, cpu)
    wm_trainer.token_cache.batch_tokens(wm_batch)
    ac_trainer = ActorCriticTrainer(ActorCritic(ac), comp.tokenizer, comp.world_model,
                                    StoreStarts(sampler, ac.burn_in), ac, "cpu", seed=0)
    return {"tokenizer": lambda: tok_trainer.train_step(tok_batch),
            "world_model_token_cache": lambda: wm_trainer.train_step(wm_batch),
            "actor_critic": ac_trainer.train_step}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--store", type=Path, required=True)
    parser.add_argument("--rounds", type=int, default=10, help="update pairs per trainer (actor-critic: half)")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--out", type=Path, default=RESULTS / "cnn_chunk_ab.json")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    on_bytes = conv.CPU_CHUNK_BYTES
    rows = {}
    for name, step in updates(EpisodeStore.open(args.store)).items():
        rounds = max(2, args.rounds // 2) if name == "actor_critic" else args.rounds
        times: dict[str, list[float]] = {"off": [], "on": []}
        step()  # warm-up
        for _ in range(rounds):
            for setting, chunk_bytes in (("off", 0), ("on", on_bytes)):
                conv.CPU_CHUNK_BYTES = chunk_bytes
                start = time.perf_counter()
                step()
                times[setting].append(time.perf_counter() - start)
        conv.CPU_CHUNK_BYTES = on_bytes
        off, on = statistics.median(times["off"]), statistics.median(times["on"])
        rows[name] = {"rounds": rounds, "s_off": round(off, 4), "s_on": round(on, 4), "speedup": round(off / on, 3)}
        print(name, json.dumps(rows[name]), flush=True)
    result = {"chunk_bytes": on_bytes, "threads": args.threads, "updates": rows,
              "load_average": [round(x, 2) for x in os.getloadavg()]}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
