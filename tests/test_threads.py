"""The default thread count leaves out the cores that equal-priority work is using, and not `nice` work."""

from __future__ import annotations

import os
import subprocess
import sys
import time

import pytest
import torch

from deltasim.threads import apply_threads, available_cores, busy_cores, default_threads

SPIN = "import time\nend = time.time() + 20\nwhile time.time() < end: pass\n"


def _busy_beside(*prefix: str) -> float:
    spinner = subprocess.Popen([*prefix, sys.executable, "-c", SPIN])
    try:
        time.sleep(0.3)  # let it start spinning
        return busy_cores(samples=20, interval_s=0.01)
    finally:
        spinner.kill()
        spinner.wait()


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
@pytest.mark.skipif(os.getpriority(os.PRIO_PROCESS, 0) >= 19, reason="no lower priority left for the spinner")
def test_an_equal_priority_spinner_counts_and_a_niced_one_does_not() -> None:
    equal = _busy_beside()
    niced = _busy_beside("nice", "-n", "19")
    assert equal >= 0.7  # the spinner is runnable nearly always
    assert equal - niced >= 0.6  # the same spinner at nice 19 is left out


def test_default_and_explicit_threads() -> None:
    before = torch.get_num_threads()
    try:
        assert 1 <= default_threads() <= available_cores()
        assert apply_threads(1) == 1 and torch.get_num_threads() == 1
        chosen = apply_threads(None, announce=False)
        assert 1 <= chosen <= available_cores() and torch.get_num_threads() == chosen
        with pytest.raises(ValueError, match="--threads must be >= 1"):
            apply_threads(0)
    finally:
        torch.set_num_threads(before)
