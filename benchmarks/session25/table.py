"""The session-25 SB3 dream-horizon table of benchmarks/README.md from the result files: per run (dream horizon,
seed, imagined steps) the real Crafter score % [95% episode-bootstrap interval] over 96 episodes at eval seed
1234, the learning curve (32 episodes at eval seed 4321 every 15 000 imagined steps), a few achievements' real
success rates and what the dream paid in the last 15 000 steps (imagined unlocks per 1 000 imagined steps).

    .venv/bin/python benchmarks/session25/table.py
"""

from __future__ import annotations

import json
from pathlib import Path

RESULTS = Path(__file__).resolve().parents[1] / "results"
SHOWN = ("collect_wood", "collect_drink", "place_table", "collect_sapling", "place_plant", "wake_up")
SHORT = {"collect_wood": "wood", "collect_drink": "drink", "place_table": "table", "collect_sapling": "sapling",
         "place_plant": "plant", "wake_up": "wake"}


def main() -> None:
    print("| horizon | entropy bonus | steps x envs per update, batch | seed | imagined steps | real score, 96 episodes | curve (32 episodes, every 15k) | "
          "real success %: " + " / ".join(SHORT[a] for a in SHOWN) + " | dream paid per 1k steps, last 15k: "
          + " / ".join(SHORT[a] for a in SHOWN) + " |")
    print("|---" * 9 + "|")
    runs = [json.loads(p.read_text()) for p in RESULTS.glob("sb3_frozen_dream_session25_h*_seed*_*.json")]
    runs.sort(key=lambda r: (r["dream_horizon"], r["ent_coef"], r.get("n_steps", 32), r["seed"], r["imagined_steps"]))
    for r in runs:
        lo, hi = r["crafter_score_ci95"]
        curve = ", ".join(f"{c['crafter_score']:.2f}" for c in r["curve"])
        real = " / ".join(f"{r['success_rates_percent'][a]:.0f}" for a in SHOWN)
        paid = r["curve"][-1]["imagined_unlocks_per_1k"] if r["curve"] else {}
        dream = " / ".join(f"{paid.get(a, 0.0):.1f}" for a in SHOWN)
        rollout = f"{r.get('n_steps', 32)} x {r['num_envs']}, {r.get('batch_size', 64)}"
        print(f"| {r['dream_horizon']} | {r['ent_coef']:g} | {rollout} | {r['seed']} | {r['imagined_steps']} | {r['crafter_score']:.2f} "
              f"[{lo:.2f}, {hi:.2f}] | {curve} | {real} | {dream} |")


if __name__ == "__main__":
    main()
