"""Torch's CPU threads matched to the cores that other processes leave free.

By default, torch runs one OpenMP thread per core. Two such processes on a small machine wait
at each other's barriers: on 2 cores, two 2-thread updates each take about 4x their time alone
(bench/bench_threads.py). A 1-thread process does not have this problem, but alone it is
slower.

ThreadGovernor measures how much CPU the rest of the machine used over each window of a few
seconds: Linux's /proc/stat, minus this process and its descendants (the env workers). It then
sets torch's intra-op threads to the cores left, at least 1 and at most the threads torch
started with, so OMP_NUM_THREADS still caps it. On this project's CPUs the number of threads
does not change the numbers (tests/test_threads.py), so a run stays reproducible whatever else
the machine runs. Where /proc is missing, the governor does nothing.
"""

from __future__ import annotations

import os
import time

import torch

_TICK = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100
STARTED_WITH = torch.get_num_threads()
"""torch's threads when dgail was imported (its default, or OMP_NUM_THREADS): the governor's
ceiling."""


def machine_busy_s() -> float | None:
    """CPU seconds all cores have spent busy since boot (None without /proc/stat)."""
    try:
        with open("/proc/stat") as f:
            values = [int(v) for v in f.readline().split()[1:9]]
    except (OSError, ValueError):
        return None
    idle = values[3] + values[4]  # idle + iowait
    return (sum(values) - idle) / _TICK


def tree_cpu_s(root: int | None = None) -> float:
    """CPU seconds (user + system) used so far by process `root` (this one) and its live
    descendants."""
    root = os.getpid() if root is None else root
    parent, used = {}, {}
    for entry in os.scandir("/proc"):
        if not entry.name.isdigit():
            continue
        try:
            with open(f"/proc/{entry.name}/stat") as f:
                stat = f.read()
        except OSError:  # ended meanwhile
            continue
        fields = stat[stat.rindex(")") + 2:].split()  # after the command name
        pid = int(entry.name)
        parent[pid], used[pid] = int(fields[1]), int(fields[11]) + int(fields[12])
    total, todo = 0, [root]
    children: dict[int, list[int]] = {}
    for pid, ppid in parent.items():
        children.setdefault(ppid, []).append(pid)
    while todo:
        pid = todo.pop()
        total += used.get(pid, 0)
        todo.extend(children.get(pid, ()))
    return total / _TICK


class ThreadGovernor:
    """Call `poll()` often (each cycle, each pretraining step); at the end of each window it
    sets torch's threads to the cores the other processes left free over that window. `start`
    applies `fixed` (if not 0), `stop` restores the threads torch had before `start`."""

    def __init__(self, fixed: int = 0, window_s: float = 2.0):
        self.fixed, self.window_s = fixed, window_s
        self.max_threads = STARTED_WITH
        self.cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") \
            else os.cpu_count() or 1
        self.enabled = fixed == 0 and machine_busy_s() is not None
        self._start: tuple[float, float, float] | None = None
        self.others = 0.0
        """Cores the other processes kept busy over the last window."""
        self._before = torch.get_num_threads()

    def start(self) -> None:
        self._before, self._start = torch.get_num_threads(), None
        if self.fixed:
            torch.set_num_threads(self.fixed)

    def stop(self) -> None:
        torch.set_num_threads(self._before)

    def poll(self) -> None:
        if not self.enabled:
            return
        now = time.monotonic()
        if self._start is not None and now - self._start[0] < self.window_s:
            return
        busy, own = machine_busy_s(), tree_cpu_s()
        if busy is None:
            return
        if self._start is not None:
            t0, busy0, own0 = self._start
            self.others = max(0.0, (busy - busy0) - (own - own0)) / (now - t0)
            threads = self.threads_for(self.others)
            if threads != torch.get_num_threads():
                torch.set_num_threads(threads)
        self._start = (now, busy, own)

    def threads_for(self, others: float) -> int:
        """The threads to run beside `others` busy cores: the cores left (a process counts
        from 0.6 of a core on), at least 1, at most the threads torch started with."""
        left = self.cores - int(others + 0.4)
        return max(1, min(self.max_threads, left))
