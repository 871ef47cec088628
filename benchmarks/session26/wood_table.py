"""The session-26 tree table of benchmarks/README.md from `results/wood_frames_session26_*.json`
(`wood_frames.py`): per tokenizer, the real frames' tree tiles kept in the decoded frames by age, one step from a
real frame split by whether the view scrolled, and the trees next to the player at the real wood steps.

    .venv/bin/python benchmarks/session26/wood_table.py
"""

from __future__ import annotations

import json
from pathlib import Path

RESULTS = Path(__file__).resolve().parents[1] / "results"
ROWS = {"shipped": "shipped", "control": "+ 600 decoder updates, no gates (control)",
        "skipinput7": "+ 600 updates, scrolled frames as a skip input (commit 57f8f7e)",
        "gatec7": "+ 600 updates, scroll gates"}
AGES = ("1", "2", "3", "5", "8", "15")


def main() -> None:
    print("| tokenizer | trees kept at age " + " / ".join(AGES) + " | one step from a real frame: view still / "
          "view scrolled | real wood steps: trees next to the player kept |")
    print("|---|---|---|---|")
    for name, label in ROWS.items():
        path = RESULTS / f"wood_frames_session26_{name}.json"
        if not path.is_file():
            continue
        r = json.loads(path.read_text())
        ages = r["tree_tiles_by_age"]
        kept = " / ".join(f"{ages[a]['kept_in_decoded'] / ages[a]['real']:.2f}" for a in AGES)
        still, moved = r["one_step_trees"]["view_still"], r["one_step_trees"]["view_scrolled"]
        facing = r["facing_trees_at_events"]
        print(f"| {label} | {kept} | {still['kept_in_decoded']} of {still['real']} / {moved['kept_in_decoded']} of "
              f"{moved['real']} | {facing['kept_in_decoded']} of {facing['real_tree_neighbours']} |")


if __name__ == "__main__":
    main()
