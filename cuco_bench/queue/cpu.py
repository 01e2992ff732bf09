"""CPU accounting: the time the scheduler and its processes (children included) have used."""

from __future__ import annotations

import os
import time


def proc_times() -> dict[int, tuple[int, float]]:
    """pid -> (parent pid, CPU seconds: its own user + system time and its reaped children's), from
    Linux's /proc; empty where there is none."""
    tick = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100
    out = {}
    try:
        pids = [int(d) for d in os.listdir("/proc") if d.isdigit()]
    except OSError:
        return out
    for pid in pids:
        try:
            with open(f"/proc/{pid}/stat") as f:
                stat = f.read()
        except OSError:  # gone since the listing
            continue
        fields = stat[stat.rindex(")") + 2 :].split()  # after the command name, which may hold spaces
        out[pid] = (int(fields[1]), sum(int(x) for x in fields[11:15]) / tick)
    return out


def tree_cpu_s(pids, times=None) -> float:
    """The CPU seconds of the processes ``pids`` and all their descendants alive now (each with its
    reaped children's), from /proc: 0 where there is none."""
    times = proc_times() if times is None else times
    kids: dict[int, list[int]] = {}
    for pid, (ppid, _) in times.items():
        kids.setdefault(ppid, []).append(pid)
    total, stack, seen = 0.0, list(pids), set()
    while stack:
        pid = stack.pop()
        if pid in seen or pid not in times:
            continue
        seen.add(pid)
        total += times[pid][1]
        stack += kids.get(pid, [])
    return total


class CpuClock:
    """The CPU time of a scheduler and every process it started, since it started: its own, its
    reaped children's (``getrusage``) and its live children's trees (/proc), beside the wall time, so a
    campaign's log says how many core-hours it got of what the machine's cores could have given."""

    def __init__(self):
        import resource  # (Unix only: queue status, which imports this module, works without it)

        self._resource = resource
        self.t0 = time.monotonic()
        self.base = self._reaped()

    def _reaped(self) -> float:
        own = self._resource.getrusage(self._resource.RUSAGE_SELF)
        return own.ru_utime + own.ru_stime + self.children_reaped_s()

    def children_reaped_s(self) -> float:
        k = self._resource.getrusage(self._resource.RUSAGE_CHILDREN)
        return k.ru_utime + k.ru_stime

    def reading(self, live_pids=()) -> dict:
        """``core_h`` (CPU hours since the start), ``wall_h`` and ``share``: core_h / (wall_h x cores)."""
        cpu = self._reaped() - self.base + tree_cpu_s(live_pids)
        wall = time.monotonic() - self.t0
        cores = os.cpu_count() or 1
        return {
            "core_h": cpu / 3600,
            "wall_h": wall / 3600,
            "cores": cores,
            "share": cpu / (wall * cores) if wall > 0 else 0.0,
        }


def cpu_text(reading: dict) -> str:
    return (
        f"{reading['core_h']:.2f} core-hours in {reading['wall_h']:.2f} h "
        f"({100 * reading['share']:.0f} % of {reading['cores']} cores)"
    )
