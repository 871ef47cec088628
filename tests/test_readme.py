"""The README's Python code blocks run as written, in order, in one namespace, from the repository root (the one
placeholder, `STORE`, becomes a real episode store)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def python_blocks(text: str) -> list[str]:
    return re.findall(r"```python\n(.*?)```", text, flags=re.S)


def test_readme_python_blocks_run(crafter_store, monkeypatch) -> None:
    blocks = python_blocks((ROOT / "README.md").read_text())
    assert len(blocks) >= 2, "the README lost its code blocks"
    monkeypatch.chdir(ROOT)
    namespace: dict = {}
    for i, block in enumerate(blocks):
        code = block.replace('"STORE"', repr(str(crafter_store)))
        exec(compile(code, f"README.md python block {i + 1}", "exec"), namespace)  # noqa: S102
    obs = namespace["obs"]
    assert obs.shape == (16, 64, 64, 3) and obs.dtype == np.uint8
    assert namespace["envs"].num_envs == 16
