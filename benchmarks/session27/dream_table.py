"""The session-27 dream table of benchmarks/README.md: `rollout_fidelity.py` on the same 512 held-out segments of
`runs/s23/agentmix`, the shipped file against it with session 27's decoders (`results/rollout_fidelity_agent_data_
s2{3,7}_*.json`).

    .venv/bin/python benchmarks/session27/dream_table.py
"""

from __future__ import annotations

import json
from pathlib import Path

RESULTS = Path(__file__).resolve().parents[1] / "results"
ROWS = {"s23_shipped": "shipped (session 22)", "s27_mask7": "shipped + masked-gate decoder (mask7)",
        "s27_wm_mask7": "mask7 + 600 world-model updates on its frames (wm_mask7)",
        "s27_target7m": "shipped + target-factor decoder (target7m)"}


def print_table(rows: dict[str, str]) -> None:
    """A markdown row per result-file stem in `rows` (stem -> label) whose file exists."""
    print("| dream (same 512 segments) | frame MSE h = 1 / 5 / 15 (copying: 0.0046 / 0.0139 / 0.0262) | tokenizer L2, "
          "true tokens | positive rewards found (of 218), precision | negative (of 220), precision | deaths within "
          "one step (of 38) | unlocks found (of 161) |")
    print("|---|---|---|---|---|---|---|")
    for stem, label in rows.items():
        path = RESULTS / f"rollout_fidelity_agent_data_{stem}.json"
        if not path.is_file():
            continue
        r = json.loads(path.read_text())
        mse, rw, ends = r["rollout"]["frame_mse"]["dream"], r["rollout"]["rewards"], r["rollout"]["terminations"]
        frames = " / ".join(f"{mse[h][0]:.4f}" for h in ("1", "5", "15"))
        print(f"| {label} | {frames} | {r['tokenizer']['l2']:.5f} | {rw['positive_hits']:.0f} "
              f"({rw['positive_recall']:.2f}), {rw['positive_precision']:.2f} | {rw['negative_hits']:.0f} "
              f"({rw['negative_recall']:.2f}), {rw['negative_precision']:.2f} | {ends['hits']:.0f} | "
              f"{rw['achievement_recall']:.2f} |")


def main() -> None:
    print_table(ROWS)


if __name__ == "__main__":
    main()
