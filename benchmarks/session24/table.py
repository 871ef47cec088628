"""The session-24 SB3 table of benchmarks/README.md from the result files (a row per PPO variant, a column per
seed: real Crafter score % [95% episode-bootstrap interval] over 96 episodes at eval seed 1234, and the mean).

    .venv/bin/python benchmarks/session24/table.py
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

RESULTS = Path(__file__).resolve().parents[1] / "results"
ROWS = {
    "PPO in the shipped dream, frames only (`session23/sb3.sh SEED 1`)": "sb3_frozen_dream_session23_seed{}.json",
    "the same, entropy bonus 0.01 (`session24/sb3_entropy.sh SEED 0.01`)": "sb3_frozen_dream_session24_ent0.01_seed{}.json",
    "the same, observing the unlocked achievements (`session24/sb3.sh SEED`)": "sb3_frozen_dream_session24_unlocked_seed{}.json",
    "PPO on the real game, 30 000 real steps (`session24/ppo_real.py --seed SEED`)": "ppo_real_session24_seed{}.json",
}
SEEDS = range(8)


def main() -> None:
    print("| PPO, 30 000 steps, same settings | " + " | ".join(f"seed {s}" for s in SEEDS) + " | mean |")
    print("|---" * (len(SEEDS) + 2) + "|")
    for label, pattern in ROWS.items():
        cells, scores = [], []
        for seed in SEEDS:
            path = RESULTS / pattern.format(seed)
            if not path.is_file():
                cells.append("–")
                continue
            r = json.loads(path.read_text())
            lo, hi = r["crafter_score_ci95"]
            cells.append(f"{r['crafter_score']:.2f} [{lo:.2f}, {hi:.2f}]")
            scores.append(r["crafter_score"])
        print(f"| {label} | " + " | ".join(cells) + f" | {np.mean(scores):.2f} |")


if __name__ == "__main__":
    main()
