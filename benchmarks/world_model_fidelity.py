"""World-model fidelity at equal budgets: the paper's ablation tables (Appendix "Impact of design choices")
re-measured on one fixed Crafter store.

    nice -n 10 .venv/bin/python benchmarks/world_model_fidelity.py [--tokenizer-steps 300]
        [--world-model-steps 300] [--store runs/fidelity_store] [--work runs/fidelity]

1. Store: random-policy Crafter experience from the package's collector, `--train-frames` into `train`
   (seed `--seed`) and `--test-frames` into `test` (seed `--seed + 1`, other worlds); reused if present.
2. Tokenizers: Delta-4, IRIS-16 and IRIS-64, each `--tokenizer-steps` updates of the same batch (preset `cpu`,
   same seed, so the same segments in the same order); held-out L2, worst-pixel error and codebook use.
3. World models: two runs warm-started from the trained Delta-4 tokenizer (`init_from`, tokenizer frozen),
   `--world-model-steps` updates each, with and without I-tokens; held-out next-token CE, reward CE, accuracies.

Every run is a `WorldModelStage` in `--work/<name>.safetensors` (+ `.run/`); a finished run whose checkpoint
matches the budget is reused. Writes the JSON results and a markdown table with the paper's numbers beside ours.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

import torch

from deltasim.checkpoint import load_checkpoint
from deltasim.config import make_config
from deltasim.data.collector import Collector
from deltasim.data.policies import RandomPolicy
from deltasim.data.sampler import SegmentSampler
from deltasim.data.store import EpisodeStore
from deltasim.envs import make_real_vector_env
from deltasim.models.build import build_components
from deltasim.training.evaluation import heldout_batches, real_transitions
from deltasim.training.world_model_stage import WorldModelStage, WorldModelStageConfig

RESULTS = Path(__file__).parent / "results"
PAPER = {  # Delta-IRIS paper, Appendix tables "shared-ablation" (10M frames of a Delta-IRIS agent)
    "delta4": {"l2": 0.000185, "max_pixel_error": 0.018},
    "iris64": {"l2": 0.001715},
    "iris16": {"l2": 0.007496},
    "wm_i_tokens": {"latent_ce": 1.57, "reward_ce": 0.108},
    "wm_no_i_tokens": {"latent_ce": 1.73, "reward_ce": 0.135},
}
TOKENIZERS = {  # run name -> (label, stage overrides)
    "delta4": ("Δ-IRIS (4 tokens)", {"tokenizer_kind": "delta"}),
    "iris64": ("IRIS (64 tokens)", {"tokenizer_kind": "iris", "iris_tokens": 64}),
    "iris16": ("IRIS (16 tokens)", {"tokenizer_kind": "iris", "iris_tokens": 16}),
}
WORLD_MODELS = {
    "wm_i_tokens": ("Δ-IRIS", {"use_i_tokens": True}),
    "wm_no_i_tokens": ("Δ-IRIS w/o I-tokens", {"use_i_tokens": False}),
}


def prepare_store(root: Path, train_frames: int, test_frames: int, seed: int) -> dict:
    """Open the store at `root`, collecting each empty split with a random policy; returns its size."""
    store = EpisodeStore.create(root, env_id="crafter", exist_ok=True)
    collected = {}
    for split, frames, split_seed in (("train", train_frames, seed), ("test", test_frames, seed + 1)):
        if store.num_frames(split) > 0:
            continue
        env = make_real_vector_env("crafter", 4, seed=split_seed)
        report = Collector(env, store, split=split).collect(
            RandomPolicy(17, seed=split_seed), num_steps=frames, progress=False
        )
        env.close()
        collected[split] = {
            "seed": split_seed,
            "seconds": round(report.seconds, 1),
            "episodes": report.episodes,
        }
    store.refresh()
    size = {
        split: {"frames": store.num_frames(split), "episodes": store.num_episodes(split)}
        for split in ("train", "test")
    }
    verb = "collected" if collected else "reusing"
    print(
        f"{verb} store {root}: "
        + ", ".join(f"{s} {v['frames']} frames / {v['episodes']} episodes" for s, v in size.items())
    )
    return {"path": str(root), "policy": "uniform random", "size": size, "collected_now": collected}


def run_stage(name: str, args: argparse.Namespace, previous: dict, **overrides) -> dict:
    """Train (or reuse) one run; returns its config, final held-out metrics, history and timings.

    `previous` holds the records of an earlier results file, so a reused run keeps its measured wall time."""
    out = args.work / f"{name}.safetensors"
    stage = WorldModelStageConfig(
        data=args.store,
        out=out,
        preset="cpu",
        device="cpu",
        eval_every=args.eval_every,
        eval_batches=args.eval_batches,
        seed=args.seed,
        progress=args.progress,
        **overrides,
    )
    planned = (stage.tokenizer_steps, stage.world_model_steps)
    history_path = stage.resolved_run_dir() / "eval.json"
    if out.exists() and history_path.exists():
        prov = load_checkpoint(out).provenance
        if (prov["tokenizer_steps"], prov["world_model_steps"]) == planned:
            print(f"{name}: reusing {out}")
            before = previous.get(name, {})
            wall = before.get("wall_s") if before.get("checkpoint") == str(out) else None
            return summarise(name, stage, json.loads(history_path.read_text()), prov["wall_s"], wall)
    print(f"{name}: training {planned[0]} tokenizer / {planned[1]} world-model updates", flush=True)
    start = time.perf_counter()
    runner = WorldModelStage(stage)
    runner.run()
    total = time.perf_counter() - start
    result = summarise(name, stage, runner.history, runner.wall_s, total)
    print(f"{name}: done in {total:.0f} s: " + json.dumps(result["final"]), flush=True)
    return result


def summarise(name: str, stage: WorldModelStageConfig, history: list[dict], train_s: float, total_s) -> dict:
    """The JSON record of one run."""
    updates = (stage.tokenizer_steps or 0) + (stage.world_model_steps or 0)
    modules = build_components(load_checkpoint(stage.out).config).modules()
    return {
        "name": name,
        "checkpoint": str(stage.out),
        "stage": {k: str(v) if isinstance(v, Path) else v for k, v in vars(stage).items()},
        "parameters": {k: sum(p.numel() for p in m.parameters()) for k, m in modules.items()},
        "final": history[-1],
        "history": history,
        "train_s": round(train_s, 1),
        "s_per_update": round(train_s / max(updates, 1), 3),
        "wall_s": None if total_s is None else round(total_s, 1),
    }


@torch.no_grad()
def tokenizer_diagnostics(store_root: Path, checkpoints: dict[str, Path], eval_batches: int) -> dict:
    """On the stage's held-out batches: L2 of copying the previous frame, and distinct codes per token slot."""
    config = make_config("cpu")
    sampler = SegmentSampler(EpisodeStore.open(store_root), "test", alpha=0.0, seed=12345)  # as `evaluate()`
    batches = heldout_batches(
        sampler, eval_batches, config.world_model_optim.batch_size, config.world_model_optim.seq_len, "cpu"
    )
    transitions = [real_transitions(b) for b in batches]
    prev, action, nxt = (torch.cat(parts) for parts in zip(*transitions, strict=True))  # (N, ...)
    out = {"copy_previous_frame_l2": float(((prev - nxt) ** 2).mean()), "transitions": len(prev)}
    for name, path in checkpoints.items():
        ckpt = load_checkpoint(path)
        tokenizer = build_components(ckpt.config).tokenizer
        ckpt.load_into("tokenizer", tokenizer)
        tokenizer.eval()
        ids = torch.cat([tokenizer.encode(p, a, n).ids for p, a, n in transitions])  # (N, K)
        distinct = [len(torch.unique(ids[:, k])) for k in range(ids.shape[1])]
        out[name] = {
            "distinct_codes_per_slot": distinct,
            "mean_distinct_codes_per_slot": sum(distinct) / len(distinct),
        }
    return out


def _fmt(value, spec: str = ".4g") -> str:
    return "–" if value is None else format(value, spec)


def _ordering(values: dict[str, float], order: list[str]) -> str:
    ours = sorted(order, key=lambda k: values[k])
    return " < ".join(ours) + (
        " (paper's order holds)" if ours == order else " (paper's order does NOT hold)"
    )


def markdown(results: dict) -> str:
    """Tables with the paper's numbers beside ours, the orderings, budget, data and wall time."""
    runs, b, store, diag = results["runs"], results["budget"], results["store"], results["diagnostics"]
    size = store["size"]
    collection = store.get("collected_now") or store.get("collected_before") or {}
    collect_s = sum(v["seconds"] for v in collection.values())
    lines = [
        f"Data: one fixed Crafter store of **uniform-random-policy** episodes: train {size['train']['frames']} frames"
        f" / {size['train']['episodes']} episodes, held-out test {size['test']['frames']} frames /"
        f" {size['test']['episodes']} episodes (other world seeds). The paper used 10M frames of a Δ-IRIS agent.",
        "",
        f"Budget: {b['tokenizer_steps']} tokenizer updates of batch {b['tokenizer_batch'][0]} × "
        f"{b['tokenizer_batch'][1]} frames per tokenizer, {b['world_model_steps']} world-model updates of batch "
        f"{b['world_model_batch'][0]} × {b['world_model_batch'][1]} per world model, preset `{b['preset']}`, seed "
        f"{b['seed']}, same segments in the same order for every run. Held-out metrics on {b['eval_batches']} fixed "
        f"test batches of {b['eval_batch'][0]} × {b['eval_batch'][1]} ({diag['transitions']} transitions). Wall time: "
        f"{results['runs_wall_s'] / 60:.1f} min for the five runs (training + evaluation) + {collect_s:.0f} s "
        f"collection, {results['machine']['threads']} torch thread, `nice 10`, on 2 shared AVX2 cores.",
        "",
        "| tokenizer | params | held-out L2 (ours) | L2, tokens shuffled across the batch | L2 (paper) "
        "| max-pixel err (ours) | max-pixel (paper) | codebook usage | code entropy (bits) | distinct codes per slot "
        "| s/update |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, (label, _) in TOKENIZERS.items():
        r, p, f = runs[name], PAPER[name], runs[name]["final"]
        lines.append(
            f"| {label} | {r['parameters']['tokenizer'] / 1e6:.2f} M | {f['tokenizer/l2']:.6f} | "
            f"{_fmt(f.get('tokenizer/l2_shuffled_tokens'), '.6f')} | {p['l2']:.6f} | "
            f"{f['tokenizer/max_pixel_error']:.4f} | {_fmt(p.get('max_pixel_error'))} | "
            f"{f['tokenizer/codebook_usage']:.4f} | {f['tokenizer/codebook_entropy_bits']:.2f} | "
            f"{diag[name]['mean_distinct_codes_per_slot']:.1f} | {r['s_per_update']} |"
        )
    copy_l2 = diag["copy_previous_frame_l2"]
    mean_l2 = runs["delta4"]["final"].get("tokenizer/l2_mean_frame")
    lines.append(f"| copy the previous frame (no model) | – | {copy_l2:.6f} | – | – | – | – | – | – | – | – |")
    lines.append(f"| the training data's mean frame (no model) | – | {_fmt(mean_l2, '.6f')} | – | – | – | – | – | – "
                 "| – | – |")
    lines.append("")
    lines.append("Token information: how much worse the reconstruction gets when each transition is decoded with "
                 "another transition's tokens (shuffled across the batch); ≈ 0 means the tokens carry nothing. "
                 "Results written before session 5 lack the shuffled-token and mean-frame figures (–).")
    l2 = {k: runs[k]["final"]["tokenizer/l2"] for k in TOKENIZERS}
    best = min(l2.values())
    gaps = ", ".join(f"{k} {v / best:.3f}×" for k, v in l2.items())
    lines += [
        "",
        f"L2 ordering (ours, final): {_ordering(l2, list(TOKENIZERS))}; paper: delta4 < iris64 < iris16 "
        f"(ratios to the best: ours {gaps}; paper 1×, 9.3×, 40.5×).",
    ]
    for i, step in enumerate(h["step"] for h in runs["delta4"]["history"][:-1]):
        at = {k: runs[k]["history"][i]["tokenizer/l2"] for k in TOKENIZERS}
        lines.append(f"After {step} updates: {_ordering(at, list(TOKENIZERS))}.")
    if diag["delta4"]["mean_distinct_codes_per_slot"] <= 1.5:
        lines.append(
            "Δ-4 codebook collapse: each token slot uses ~one code on the test set, so its tokens carry (almost) "
            "no information and the decoder predicts the next frame from the previous frame and action alone."
        )
    worse = [k for k, v in l2.items() if v > copy_l2]
    if worse:
        lines.append(f"Worse than copying the previous frame: {', '.join(worse)}.")
    steps = [h["step"] for h in runs["delta4"]["history"]]
    lines += [
        "",
        "| held-out L2 after update | " + " | ".join(str(s) for s in steps) + " |",
        "|---|" + "---|" * len(steps),
    ]
    for name, (label, _) in TOKENIZERS.items():
        lines.append(
            f"| {label} | " + " | ".join(f"{h['tokenizer/l2']:.5f}" for h in runs[name]["history"]) + " |"
        )
    lines += [
        "",
        "| world model (same frozen Δ-4 tokenizer) | next-token CE (ours) | paper | reward CE (ours) | paper "
        "| latent accuracy | end accuracy | end CE | s/update |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name, (label, _) in WORLD_MODELS.items():
        r, p, f = runs[name], PAPER[name], runs[name]["final"]
        lines.append(
            f"| {label} | {f['world_model/latent_ce']:.4f} | {p['latent_ce']:.2f} | {f['world_model/reward_ce']:.4f} "
            f"| {p['reward_ce']:.3f} | {f['world_model/latent_accuracy']:.4f} | {f['world_model/end_accuracy']:.4f} | "
            f"{f['world_model/end_ce']:.4f} | {r['s_per_update']} |"
        )
    on, off = runs["wm_i_tokens"]["final"], runs["wm_no_i_tokens"]["final"]
    lines.append("")
    for key, label in (("latent_ce", "next-token CE"), ("reward_ce", "reward CE")):
        a, z = on[f"world_model/{key}"], off[f"world_model/{key}"]
        verdict = (
            "lower with I-tokens, as in the paper"
            if a < z
            else "NOT lower with I-tokens (paper's order fails)"
        )
        paper_gap = 1 - PAPER["wm_i_tokens"][key] / PAPER["wm_no_i_tokens"][key]
        lines.append(
            f"{label}: with I-tokens {a:.4f} vs without {z:.4f} ({1 - a / z:.1%} lower; paper {paper_gap:.1%}): "
            f"{verdict}."
        )
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--store", type=Path, default=Path("runs/fidelity_store"))
    parser.add_argument("--work", type=Path, default=Path("runs/fidelity"), help="checkpoints and run dirs")
    parser.add_argument("--train-frames", type=int, default=10_000)
    parser.add_argument("--test-frames", type=int, default=2_000)
    parser.add_argument("--tokenizer-steps", type=int, default=300, help="updates per tokenizer")
    parser.add_argument("--world-model-steps", type=int, default=300, help="updates per world model")
    parser.add_argument("--eval-every", type=int, default=100)
    parser.add_argument("--eval-batches", type=int, default=8)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--threads",
        type=int,
        default=1,
        help="torch threads (1: on a loaded 2-core machine 2 threads are 2-5x slower)",
    )
    parser.add_argument("--progress", action="store_true", help="tqdm bars")
    parser.add_argument("--out", type=Path, default=RESULTS / "world_model_fidelity.json")
    parser.add_argument("--markdown", type=Path, default=RESULTS / "world_model_fidelity.md")
    parser.add_argument("--markdown-only", action="store_true", help="rewrite the table from --out")
    args = parser.parse_args()
    if args.markdown_only:
        args.markdown.write_text(markdown(json.loads(args.out.read_text())))
        return
    torch.set_num_threads(args.threads)
    start = time.perf_counter()
    args.work.mkdir(parents=True, exist_ok=True)
    store = prepare_store(args.store, args.train_frames, args.test_frames, args.seed)
    earlier = json.loads(args.out.read_text()) if args.out.exists() else {}
    previous = earlier.get("runs", {})
    if not store["collected_now"] and earlier.get("store", {}).get("path") == store["path"]:
        store["collected_before"] = earlier["store"].get("collected_now") or earlier["store"].get(
            "collected_before"
        )
    runs = {}
    for name, (_, overrides) in TOKENIZERS.items():
        runs[name] = run_stage(
            name, args, previous, tokenizer_steps=args.tokenizer_steps, world_model_steps=0, **overrides
        )
    delta_ckpt = Path(runs["delta4"]["checkpoint"])
    for name, (_, overrides) in WORLD_MODELS.items():
        runs[name] = run_stage(
            name,
            args,
            previous,
            tokenizer_steps=0,
            world_model_steps=args.world_model_steps,
            init_from=delta_ckpt,
            **overrides,
        )
    diagnostics = tokenizer_diagnostics(
        args.store, {name: Path(runs[name]["checkpoint"]) for name in TOKENIZERS}, args.eval_batches
    )
    config = make_config("cpu")
    results = {
        "machine": {
            "cpus": os.cpu_count(),
            "threads": torch.get_num_threads(),
            "platform": platform.platform(),
            "torch": torch.__version__,
            "nice": os.getpriority(os.PRIO_PROCESS, 0),
        },
        "store": store,
        "budget": {
            "tokenizer_steps": args.tokenizer_steps,
            "world_model_steps": args.world_model_steps,
            "tokenizer_batch": [config.tokenizer_optim.batch_size, config.tokenizer_optim.seq_len],
            "world_model_batch": [config.world_model_optim.batch_size, config.world_model_optim.seq_len],
            "eval_batches": args.eval_batches,
            "eval_batch": [config.world_model_optim.batch_size, config.world_model_optim.seq_len],
            "seed": args.seed,
            "preset": "cpu",
        },
        "paper": PAPER,
        "runs": runs,
        "diagnostics": diagnostics,
        "runs_wall_s": sum(r["wall_s"] or 0.0 for r in runs.values()),
        "wall_s": round(time.perf_counter() - start, 1),
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(results, indent=1))
    args.markdown.write_text(markdown(results))
    print(markdown(results))


if __name__ == "__main__":
    main()
