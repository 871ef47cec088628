"""The session-29 Dyna table of benchmarks/README.md: real Crafter score % [95% episode-bootstrap interval] over 96
episodes per world set (eval seeds 1234 and 999, `agent_eval.py`) of the epoch files of session 29's Dyna run from
session 28's file (`session29/dyna_new_file.sh`) and of its control, session 23's same loop from session 22's file
(`session23/dyna_continue.sh`, same store and seed), beside session 22's file itself (session 22's agent, which
session 28's file carries unchanged), with the mean real success % of the wood chain and a few others. Session 30's
rows: the same loop from session 28's file with the crafting collector on (`session30/dyna_crafts.sh`).

    .venv/bin/python benchmarks/session29/dyna_table.py
"""

from __future__ import annotations

import json
from pathlib import Path

RESULTS = Path(__file__).resolve().parents[1] / "results"
ROWS = {"session 22's agent (shipped since; session 23's scoring)": "agent_eval_session23_shipped_seed{}.json"}
ROWS |= {f"control (session 23, from session 22's file), epoch {e}": f"agent_eval_session23_dyna_e{e}_seed{{}}.json"
         for e in (6, 9, 12)}
ROWS |= {f"from session 28's file (session 29), epoch {e}": f"agent_eval_session29_dyna_e{e}_seed{{}}.json"
         for e in (3, 6, 9, 12)}
ROWS |= {f"the same with the crafting collector (session 30), epoch {e}": f"agent_eval_session30_dyna_e{e}_seed{{}}.json"
         for e in (3, 6, 9, 12)}
SEEDS = (1234, 999)
SHOWN = ("collect_wood", "place_table", "make_wood_pickaxe", "make_wood_sword", "collect_drink", "eat_cow",
         "defeat_zombie", "wake_up")


def main() -> None:
    print("| agent | seed 1234 | seed 999 | mean | " + " | ".join(a.replace("_", " ") for a in SHOWN) + " |")
    print("|---" * (4 + len(SHOWN)) + "|")
    for label, pattern in ROWS.items():
        runs = [json.loads((RESULTS / pattern.format(s)).read_text())["runs"][0] for s in SEEDS
                if (RESULTS / pattern.format(s)).is_file()]
        if len(runs) < len(SEEDS):
            continue
        cells = ["{:.2f} [{:.2f}, {:.2f}]".format(r["crafter_score"], *r["crafter_score_ci95"]) for r in runs]
        mean = sum(r["crafter_score"] for r in runs) / len(runs)
        rates = [sum(r["success_rates_percent"][a] for r in runs) / len(runs) for a in SHOWN]
        print(f"| {label} | " + " | ".join(cells) + f" | {mean:.2f} | " + " | ".join(f"{x:.0f}" for x in rates) + " |")


if __name__ == "__main__":
    main()
