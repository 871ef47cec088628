"""The session-28 dream table of benchmarks/README.md: `rollout_fidelity.py` on the same 512 held-out segments of
`runs/s23/agentmix`, the shipped file against it with session 27's decoders and session 28's world-model fine-tunes
(`results/rollout_fidelity_agent_data_s2{3,7,8}_*.json`; the table itself is session 27's `print_table`).

    .venv/bin/python benchmarks/session28/dream_table.py
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "session27"))
from dream_table import print_table  # noqa: E402

ROWS = {"s23_shipped": "shipped (session 22)", "s28_wm_control": "shipped + 600 world-model updates (wm_control)",
        "s27_mask7": "shipped + masked-gate decoder (mask7)",
        "s27_wm_mask7": "mask7 + 600 world-model updates on its frames (wm_mask7)",
        "s27_target7m": "shipped + target-factor decoder (target7m)",
        "s28_wm_target7m": "target7m + 600 world-model updates on its frames (wm_target7m)"}


if __name__ == "__main__":
    print_table(ROWS)
