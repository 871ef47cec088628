"""The session-26 SB3 table of benchmarks/README.md from the result files: a row per PPO variant, a column per seed
(real Crafter score % [95% episode-bootstrap interval] over 96 episodes at eval seed 1234), the mean and the
number of seeds. Rows: session 25's recipe in the dream (seeds 0-3 from session 25, 4-7 from session 26), the
ablations that drop one of its changes, the preset's settings, and PPO on the real game with either settings;
then the mean real success rate per achievement of four of those rows.

    .venv/bin/python benchmarks/session26/table.py
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

RESULTS = Path(__file__).resolve().parents[1] / "results"
RECIPE = "h15_ent0.01_n128_b256_seed{}_90000.json"
ROWS = {
    "dream, recipe: horizon 15, entropy 0.01, 128 x 8 per update, batch 256; 90k": (
        "sb3_frozen_dream_session25_" + RECIPE, "sb3_frozen_dream_session26_" + RECIPE),
    "dream, longer rollouts alone (128 x 8, batch 256; horizon 50, no entropy bonus); 90k": (
        "sb3_frozen_dream_session26_h50_ent0_n128_b256_seed{}_90000.json",),
    "dream, recipe without the entropy bonus; 90k": ("sb3_frozen_dream_session26_h15_ent0_n128_b256_seed{}_90000.json",),
    "dream, recipe with the preset's 50-step horizon; 90k": (
        "sb3_frozen_dream_session26_h50_ent0.01_n128_b256_seed{}_90000.json",),
    "dream, preset (50, 0, 32 x 8, 64); 30k (session 23/24)": ("sb3_frozen_dream_session23_seed{}.json",),
    "real game, recipe's PPO settings (0.01, 128 x 8, 256); 90k real steps": (
        "ppo_real_session26_ent0.01_n128_b256_seed{}_90000.json",),
    "real game, preset's PPO settings; 30k real steps (session 24)": ("ppo_real_session24_seed{}.json",),
}
SEEDS = range(8)
BY_ACHIEVEMENT = {  # column -> result-file glob: mean real success rate per achievement over the seeds
    "real game, recipe, 90k": "ppo_real_session26_ent0.01_n128_b256_seed*_90000.json",
    "dream, recipe, 90k": "sb3_frozen_dream_session2[56]_h15_ent0.01_n128_b256_seed*_90000.json",
    "real game, preset, 30k": "ppo_real_session24_seed?.json",
    "dream, preset, 30k": "sb3_frozen_dream_session23_seed?.json",
}


def main() -> None:
    print("| PPO | " + " | ".join(f"seed {s}" for s in SEEDS) + " | mean (seeds) |")
    print("|---" * (len(SEEDS) + 2) + "|")
    for label, patterns in ROWS.items():
        cells, scores = [], []
        for seed in SEEDS:
            paths = [RESULTS / p.format(seed) for p in patterns if (RESULTS / p.format(seed)).is_file()]
            if not paths:
                cells.append("–")
                continue
            r = json.loads(paths[0].read_text())
            lo, hi = r["crafter_score_ci95"]
            cells.append(f"{r['crafter_score']:.2f} [{lo:.2f}, {hi:.2f}]")
            scores.append(r["crafter_score"])
        if not scores:
            continue  # a variant not run
        mean = f"{np.mean(scores):.2f} ({len(scores)})"
        print(f"| {label} | " + " | ".join(cells) + f" | {mean} |")
    runs = {label: [json.loads(p.read_text()) for p in sorted(RESULTS.glob(g))] for label, g in BY_ACHIEVEMENT.items()}
    print("\n| real success %, mean over seeds | " + " | ".join(f"{k} ({len(v)})" for k, v in runs.items()) + " |")
    print("|---" * (len(runs) + 1) + "|")
    for name in next(iter(runs.values()))[0]["success_rates_percent"]:
        rates = [np.mean([r["success_rates_percent"][name] for r in v]) for v in runs.values()]
        if max(rates) >= 1:
            print(f"| {name} | " + " | ".join(f"{x:.0f}" for x in rates) + " |")


if __name__ == "__main__":
    main()
