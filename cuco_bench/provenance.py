"""Where a run's steps were computed: the CPU and the numerical libraries, one line per start or resume
in the run's ``machines.jsonl``.

The same seed and settings give the same numbers on the same machine with the same libraries. Another
CPU (torch picks its kernels by the CPU's vector instructions, numba compiles for the host CPU) or
another numpy, numba or torch can round differently, and one rounding difference changes every later
PPO update. Measured: GA's first Pusher robot at paper scale (its seed-0 run's seed), trained on this
project's AMD EPYC machine (2026-12-18), reached 8.635, by the code of 2026-12-15 and of today alike,
where the run had recorded 8.526 on 2026-12-15, on a machine it did not name. A campaign run resumed
in another session goes on exactly from its checkpoint, but not bit for bit as it would have gone on the
first machine; this file says which steps ran where, and the runner warns when it changes.
"""

from __future__ import annotations

import json
import os
import platform
import time
from importlib import metadata
from pathlib import Path

import torch
from llvmlite import binding

from .atomic import atomic_write_bytes

FILE = "machines.jsonl"
LIBRARIES = ("numpy", "numba", "llvmlite", "torch")
# what a change of warns about (the core count does not change a run's numbers: one thread per run)
COMPARED = ("cpu", "torch_cpu_kernels", "llvm_host_cpu", "python", *LIBRARIES)


def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def environment() -> dict:
    """What decides a run's rounding here: CPU model, torch's CPU kernels (``AVX2``, ``AVX512``, ...),
    the CPU numba compiles for, the core count, and the versions of Python and the numerical libraries."""
    env = {
        "cpu": _cpu_model(),
        "torch_cpu_kernels": torch.backends.cpu.get_cpu_capability(),
        "llvm_host_cpu": binding.get_host_cpu_name(),
        "cores": os.cpu_count(),
        "python": platform.python_version(),
    }
    for lib in LIBRARIES:
        try:
            env[lib] = metadata.version(lib)
        except metadata.PackageNotFoundError:
            env[lib] = None
    return env


def read(run_path) -> list[dict]:
    """The lines of a run's ``machines.jsonl`` (none for a run from before it, or an unreadable one)."""
    path = Path(run_path) / FILE
    try:
        return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    except (OSError, ValueError):
        return []


def record(run_path, step: int, event: str) -> str | None:
    """Append this machine's :func:`environment` to the run's ``machines.jsonl`` (rewritten
    atomically) for ``event`` ("start" or "resume") at ``step``; returns a warning when the run's
    previous line names another environment, else None."""
    env = environment()
    lines = read(run_path)
    before = {k: lines[-1].get(k) for k in COMPARED} if lines else None
    line = {"time": time.strftime("%Y-%m-%dT%H:%M:%S"), "event": event, "step": int(step), **env}
    text = "".join(json.dumps(x) + "\n" for x in [*lines, line])
    atomic_write_bytes(Path(run_path) / FILE, text.encode())
    changed = ", ".join(f"{k} {before[k]!r} -> {env[k]!r}" for k in COMPARED if before and before[k] != env[k])
    if not changed:
        return None
    return (
        f"resumed on another machine or libraries than its last part ({changed}): it goes on exactly "
        f"from its checkpoint, but its numbers from step {step} on are not those it would have had there"
    )
