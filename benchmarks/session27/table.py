"""The session-27 decoder table of benchmarks/README.md: per tokenizer, one decoding step from real frames where
the view scrolled and elsewhere (`gate_probe.py`, `results/gate_probe_session27_*.json`) and the trees kept in the
open-loop decodings (`session26/wood_frames.py`, `results/wood_frames_session2{6,7}_*.json`).

    .venv/bin/python benchmarks/session27/table.py
"""

from __future__ import annotations

import json
from pathlib import Path

RESULTS = Path(__file__).resolve().parents[1] / "results"
ROWS = {
    "shipped": ("session26_shipped", "shipped (no gates)"),
    "control": ("session26_control", "+ 600 decoder updates, no gates (session 26's control)"),
    "mask7": ("session27_mask7", "+ 600 decoder updates, masked scroll gates"),
    "gainstill7": ("session27_gainstill7", "+ 600 updates, masked gates, token gain 10, still gate"),
    "target7": ("session27_target7", "+ 600 updates, as gainstill7 + target term (an added MLP, gain 10; commit 492c3e2)"),
    "target7m": ("session27_target7m", "+ 600 updates, as gainstill7 + target factor (1 + f(tile walked to))"),
}
"""gate_probe name -> (wood_frames result stem, row label)."""
AGES = ("1", "2", "3", "5", "8", "15")


def interval(values: list[float], scale: float = 1e3) -> str:
    """[mean, low, high] -> 'mean [low, high]' in units of 1/scale."""
    mean, low, high = (v * scale for v in values)
    return f"{mean:.2f} [{low:.2f}, {high:.2f}]"


def main() -> None:
    print("| tokenizer | one step, view scrolled: MSE x1e3 (copy) | gate of the scroll / after a blocked move | one step, other: MSE x1e3 "
          "(copy) | trees kept at age " + " / ".join(AGES) + " | one step: trees kept, still / scrolled | real "
          "wood steps: trees next to the player kept |")
    print("|---|---|---|---|---|---|---|")
    for name, (wood, label) in ROWS.items():
        probe_path, wood_path = RESULTS / f"gate_probe_session27_{name}.json", RESULTS / f"wood_frames_{wood}.json"
        if not (probe_path.is_file() and wood_path.is_file()):
            continue
        p, w = json.loads(probe_path.read_text()), json.loads(wood_path.read_text())
        s, o = p["scrolled"], p["other"]
        gate = f"{s['right_gate'][0]:.2f}" if p["gates"] else "–"
        if p["gates"]:
            blocked = p.get("blocked_moves", {}).get("gate")
            gate += f" / {blocked[0]:.2f}" if blocked else " / –"
        ages = w["tree_tiles_by_age"]
        kept = " / ".join(f"{ages[a]['kept_in_decoded'] / ages[a]['real']:.2f}" for a in AGES)
        still, moved = w["one_step_trees"]["view_still"], w["one_step_trees"]["view_scrolled"]
        facing = w["facing_trees_at_events"]
        print(f"| {label} | {interval(s['decoded_mse'])} ({s['copy_mse'][0] * 1e3:.2f}) | {gate} | "
              f"{interval(o['decoded_mse'])} ({o['copy_mse'][0] * 1e3:.2f}) | {kept} | {still['kept_in_decoded']} "
              f"of {still['real']} / {moved['kept_in_decoded']} of {moved['real']} | {facing['kept_in_decoded']} "
              f"of {facing['real_tree_neighbours']} |")


if __name__ == "__main__":
    main()
