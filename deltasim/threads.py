"""How many torch threads a command uses when `--threads` is not given: the cores nobody else is using.

Measured on 2 cores (`benchmarks/results/threads_under_load.md`): alone, 2 threads are fastest; beside a busy
process of *equal* priority, 2 OpenMP threads collapse (tokenizer updates 0.57/s, dream 80 frames/s) while 1
thread keeps 0.89/s and 155 frames/s; beside a `nice 19` process 2 threads stay fast. So the default counts the
other processes' runnable threads whose priority is at least ours (Linux `/proc`, sampled a few times), and uses
the remaining cores, at least one. The load average cannot tell a `nice 19` job from an equal one, hence /proc.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

PROC = Path("/proc")


def available_cores() -> int:
    """Cores this process may run on (its CPU affinity where the OS tells)."""
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return max(1, os.cpu_count() or 1)


def _competing_threads(own_pid: int, own_nice: int) -> int:
    """Runnable threads (state R) of other processes whose nice value is <= ours, right now."""
    count = 0
    for task in PROC.glob("[0-9]*/task/[0-9]*/stat"):
        try:
            text = task.read_text()
        except OSError:  # the thread ended while we looked
            continue
        pid = int(task.parts[-4])
        fields = text[text.rindex(")") + 2:].split()  # after "pid (comm) ": state is field 3, nice field 19
        if pid != own_pid and fields[0] == "R" and int(fields[16]) <= own_nice:
            count += 1
    return count


def busy_cores(samples: int = 5, interval_s: float = 0.02) -> float:
    """Mean number of other processes' runnable threads at this process's priority or higher (0 where `/proc`
    is unavailable)."""
    if not PROC.is_dir():
        return 0.0
    own_pid, own_nice = os.getpid(), os.getpriority(os.PRIO_PROCESS, 0)
    counts = []
    for i in range(samples):
        if i:
            time.sleep(interval_s)
        counts.append(_competing_threads(own_pid, own_nice))
    return sum(counts) / len(counts)


def default_threads() -> int:
    """The cores not busy with equal- or higher-priority work, at least 1."""
    return max(1, available_cores() - round(busy_cores()))


def apply_threads(threads: int | None, announce: bool = True) -> int:
    """Set torch's intra-op threads to `threads`, or to `default_threads()` when None; returns the number.

    With `announce`, a chosen default below the core count is printed (with the way to override it)."""
    import torch  # noqa: PLC0415  (keep importing this module cheap)

    if threads is not None:
        if threads < 1:
            raise ValueError(f"--threads must be >= 1, got {threads}")
        torch.set_num_threads(threads)
        return threads
    chosen, cores = default_threads(), available_cores()
    if announce and chosen < cores:
        print(f"threads: {chosen} of {cores} cores ({cores - chosen} busy with other work; --threads N to choose)")
    torch.set_num_threads(chosen)
    return chosen
