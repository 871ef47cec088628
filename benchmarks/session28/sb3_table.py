"""The session-28 SB3 table of benchmarks/README.md from the result files: a row per dream (session 25's PPO
recipe: horizon 15, entropy 0.01, 128 x 8 imagined steps per update, batch 256, 90 000 steps; real Crafter score %
[95% episode-bootstrap interval, also for the files that carry session 32's Beta-posterior one beside it] over 96
episodes at eval seed 1234), a column per seed, the mean and the number
of seeds; the same PPO on the real game for 90 000 real steps; then the mean real success rate per achievement.

    .venv/bin/python benchmarks/session28/sb3_table.py
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

RESULTS = Path(__file__).resolve().parents[1] / "results"
RECIPE = "h15_ent0.01_n128_b256_seed{}_90000.json"
ROWS = {  # label -> result-file patterns, the first that exists per seed
    "shipped dream (sessions 25, 26)": ("sb3_frozen_dream_session25_" + RECIPE, "sb3_frozen_dream_session26_" + RECIPE),
    "target7m dream (shipped world model, target-factor decoder)": (
        "sb3_frozen_dream_session27_target7m_" + RECIPE, "sb3_frozen_dream_session28_target7m_" + RECIPE),
    "wm_target7m dream (+ 600 world-model updates on its frames; shipped in sessions 28-33)": (  # = the session-28 shipped file (session 29)
        "sb3_frozen_dream_session28_wm_target7m_" + RECIPE, "sb3_frozen_dream_session29_shipped28_" + RECIPE),
    "session 30's Dyna epoch-12 dream (its unlock head pays a made tool 0.14; session 31)": (
        "sb3_frozen_dream_session31_dyna30e12_" + RECIPE,),
    "session 33's `crafts` dream (session 28's world model + 600 updates on the craft-rich store; shipped since "
    "session 34)": ("sb3_frozen_dream_session33_crafts_" + RECIPE,),
    "session 34's `crafts1200` dream (`crafts` + 600 more updates on the same store; not shipped)": (
        "sb3_frozen_dream_session34_crafts1200_" + RECIPE,),
    "real game, same PPO settings, 90k real steps (session 26)": ("ppo_real_session26_ent0.01_n128_b256_seed{}_90000.json",),
}
SEEDS = range(8)
ACHIEVEMENTS = ("collect_wood", "place_table", "make_wood_pickaxe", "make_wood_sword", "collect_drink", "eat_cow",
                "collect_sapling", "place_plant", "wake_up", "defeat_zombie")


def runs(patterns: tuple[str, ...]) -> dict[int, dict]:
    """seed -> result of the first pattern whose file exists."""
    found = {}
    for seed in SEEDS:
        paths = [RESULTS / p.format(seed) for p in patterns if (RESULTS / p.format(seed)).is_file()]
        if paths:
            found[seed] = json.loads(paths[0].read_text())
    return found


def main() -> None:
    table = {label: runs(patterns) for label, patterns in ROWS.items()}
    print("| PPO | " + " | ".join(f"seed {s}" for s in SEEDS) + " | mean (seeds) |")
    print("|---" * (len(SEEDS) + 2) + "|")
    for label, found in table.items():
        if not found:
            continue
        cells = []
        for seed in SEEDS:
            r = found.get(seed)
            ci = None if r is None else r.get("crafter_score_ci95_bootstrap", r.get("crafter_score_ci95"))  # one method
            cells.append("–" if r is None else "{:.2f} [{:.2f}, {:.2f}]".format(r["crafter_score"], *ci))
        mean = np.mean([r["crafter_score"] for r in found.values()])
        print(f"| {label} | " + " | ".join(cells) + f" | {mean:.2f} ({len(found)}) |")
    print("\n| real success %, mean over seeds | " + " | ".join(a.replace("_", " ") for a in ACHIEVEMENTS) + " |")
    print("|---" * (len(ACHIEVEMENTS) + 1) + "|")
    for label, found in table.items():
        if found:
            rates = [np.mean([r["success_rates_percent"].get(a, 0.0) for r in found.values()]) for a in ACHIEVEMENTS]
            print(f"| {label} ({len(found)}) | " + " | ".join(f"{x:.0f}" for x in rates) + " |")


if __name__ == "__main__":
    main()
