"""The campaign's run queue: an ordered list of runs in a text file, worked through ``--slots`` at a time.

A queue file holds one run per line (``#`` starts a comment, blank lines are ignored)::

    TASK ALGO SEED [stop-after=N] [scale=S] [results=SUBDIR] [order=file] [KEY=VALUE ...]

e.g. ``walker cuco+corrected 1 stop-after=300`` or ``pusher ga 0``. ``scale`` defaults to ``paper``;
``stop-after=N`` pauses the run (checkpointed, unfinished) once it has done N steps; ``results=SUBDIR``
puts its run in a folder under the queue's (a run kept apart from the main one of the same name); ``order=file``
keeps a started run in its place in the file instead of going first (to park it behind the entries above); any other
``KEY=VALUE`` is an algorithm setting (``cuco-bench run --set KEY=VALUE``). The results live in the
queue file's folder: an entry's run is ``<folder>/<scale>/<task>/<algo>/seed-<seed>/``, so two entries
may name the same run (a first part with ``stop-after``, then the rest).

``cuco-bench queue run QUEUE`` (:class:`Scheduler`) keeps ``--slots`` entries running at once, each as
its own ``cuco-bench run ... --resume --jobs 1 --workers 1`` process; ``cuco-bench queue status QUEUE``
(:func:`status_table`) shows where each entry stands and what is left, in core-hours, and what the
running scheduler's processes have used so far (:class:`CpuClock`): the campaign's log gets that figure
when a run ends and when the scheduler stops.

The rules (:func:`runnable`): an entry is *done* when its run is finished, or, with ``stop-after=N``,
when its run has N progress rows; among the entries not done, those whose run has started (progress
rows) go first, unless their line says ``order=file``, then the others in file order; of two entries
naming one run, the later waits for the earlier; a run another process holds (its ``.lock``) waits
too. The scheduler re-reads the file whenever a slot is free, so an edited queue takes effect without
a restart.
"""

from __future__ import annotations

import csv
import json
import os
import re
import signal
import subprocess
import sys
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from statistics import median

from .errors import UserError
from .store import QUEUE_FORMAT, RunDir, atomic_write_json, check_format, lock_is_stale, run_dir

LINE_FORMAT = "TASK ALGO SEED [stop-after=N] [scale=S] [results=SUBDIR] [order=file] [KEY=VALUE ...]"
DEFAULT_SCALE = "paper"
RATE_ROWS = 20  # the progress rows a remaining-time estimate is measured over
CHECKPOINT_INTERVAL = 600  # seconds between a queued run's checkpoints
CPU_EVERY = 60.0  # seconds between the scheduler's writes of its processes' CPU time to its state
STOP_GRACE = 2.0  # seconds before a stop is passed on to the children (see Scheduler)
STOP_CODES = {130, 128 + signal.SIGTERM, -signal.SIGTERM, -signal.SIGINT}  # a child that was stopped
THREAD_VARS = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS", "OPENBLAS_NUM_THREADS")


@dataclass(frozen=True)
class Entry:
    """One line of a queue: a run (task, algorithm, seed, scale), how far to take it, its settings."""

    line: int  # its line number in the file (1-based)
    task: str  # the task's short name (walker)
    algo: str  # the registered algorithm name, or an unregistered ``base+variant`` as written
    seed: int
    scale: str = DEFAULT_SCALE
    stop_after: int = 0  # 0: to the end of the budget
    sets: tuple = ()  # ((key, value), ...): --set KEY=VALUE, in the line's order
    text: str = field(default="", compare=False)  # the line as written, without its comment
    subdir: str = ""  # results=SUBDIR: its results folder under the queue's (a run kept apart)
    file_order: bool = False  # order=file: started or not, the run waits for the entries above it

    @property
    def key(self) -> str:
        """What the runner calls the run: ``walker/cuco/seed-0``."""
        return f"{self.task}/{self.algo}/seed-{self.seed}"

    @property
    def ident(self) -> str:
        """The entry, independent of its line number (how the scheduler remembers a failed one)."""
        extra = "".join(f" {k}={v}" for k, v in self.sets)
        return (
            f"{self.subdir + '/' if self.subdir else ''}{self.scale}/{self.key}"
            + (f" stop-after={self.stop_after}" if self.stop_after else "")
            + extra
        )

    def root(self, results) -> Path:
        """The results folder of its run: the queue's, or ``results=SUBDIR`` under it."""
        return Path(results) / self.subdir if self.subdir else Path(results)

    def path(self, results) -> Path:
        return run_dir(self.root(results), self.scale, self.task, self.algo, self.seed)

    def command(self, results, log: str = "") -> list[str]:
        """The ``cuco-bench run`` command line that runs this entry."""
        cmd = [
            sys.executable,
            "-m",
            "cuco_bench",
            "run",
            "--algo",
            self.algo,
            "--task",
            self.task,
            "--seeds",
            str(self.seed),
            "--scale",
            self.scale,
            "--results",
            str(self.root(results)),
            "--resume",
            "--jobs",
            "1",
            "--workers",
            "1",
            "--no-progress",
            "--checkpoint-interval",
            str(CHECKPOINT_INTERVAL),
            "--drop-checkpoints",
        ]  # (a finished run is committed without them)
        if log:
            cmd += ["--log", str(log)]
        for k, v in self.sets:
            cmd += ["--set", f"{k}={v}"]
        if self.stop_after:
            cmd += ["--stop-after", str(self.stop_after)]
        return cmd


# ---- reading a queue ---------------------------------------------------------------------------------
def parse_queue(path) -> list[Entry]:
    """The entries of the queue file ``path``, every line checked: a one-line ``UserError`` naming the
    file, the line and what would be valid for the first bad one."""
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise UserError(f"queue {str(path)!r} does not exist") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise UserError(f"queue {str(path)!r} could not be read ({getattr(exc, 'strerror', None) or exc})") from None
    return parse_queue_text(text, str(path))


def parse_queue_text(text: str, name: str = "queue") -> list[Entry]:
    """The entries of a queue's text (see :func:`parse_queue`). Its first line may state its format as a
    comment, ``# cuco-bench-queue/1``; a queue without one is of format 1."""
    first = text.lstrip().split("\n", 1)[0]
    tag = re.fullmatch(r"#\s*(cuco-bench-queue/\S+)\s*", first)
    if tag:
        check_format(tag.group(1), QUEUE_FORMAT, f"queue {name!r}")
    entries = []
    for n, raw in enumerate(text.splitlines(), 1):
        line = raw.split("#", 1)[0].strip()
        if line:
            try:
                entries.append(parse_line(line, n))
            except UserError as exc:  # (a plain ValueError is a bug: its traceback)
                raise UserError(f"queue {name!r}, line {n} ({line!r}): {exc}") from None
    return entries


def repeated_lines(entries: list[Entry]) -> list[str]:
    """A note for each entry that repeats an earlier one (the same run, stop-after and settings): one run,
    which goes once, at the first line's place. A run listed again with another stop-after is not a
    repeat: the later line takes it further."""
    first, notes = {}, []
    for e in entries:
        if e.ident in first:
            notes.append(f"line {e.line} repeats line {first[e.ident]} ({e.text or e.ident}): one run, run once")
        else:
            first[e.ident] = e.line
    return notes


def parse_line(line: str, n: int = 0) -> Entry:
    """One queue line (without its comment) as an :class:`Entry`; ``UserError`` saying what is wrong."""
    from .registry import task_name
    from .scales import check_scale

    fields = line.split()
    if len(fields) < 3 or any("=" in f for f in fields[:3]):
        raise UserError(f"a line is {LINE_FORMAT}")
    task_text, algo_name, seed_text = fields[:3]
    task = task_name(task_text)
    if not re.fullmatch(r"\d+", seed_text):
        raise UserError(f"bad seed {seed_text!r}: a whole number >= 0 (a line is {LINE_FORMAT})")
    scale, stop_after, sets, subdir, file_order = DEFAULT_SCALE, 0, {}, "", False
    for item in fields[3:]:
        key, eq, value = item.partition("=")
        if not eq or not key or not value:
            raise UserError(
                f"{item!r} is not KEY=VALUE: after TASK ALGO SEED come stop-after=N, scale=S "
                "or algorithm settings KEY=VALUE"
            )
        if key == "stop-after":
            if not re.fullmatch(r"\d+", value) or int(value) < 1:
                raise UserError(f"bad stop-after={value}: a number of steps >= 1")
            stop_after = int(value)
        elif key == "scale":
            scale = check_scale(value)
        elif key == "results":
            parts = Path(value).parts
            if Path(value).is_absolute() or ".." in parts or not re.fullmatch(r"[A-Za-z0-9_./-]+", value):
                raise UserError(f"bad results={value}: a folder under the queue's, e.g. results=study")
            subdir = str(Path(value))
        elif key == "order":
            if value not in ("file", "started-first"):
                raise UserError(
                    f"bad order={value}: order=file (a started run keeps its place in the file) "
                    "or order=started-first (the default)"
                )
            file_order = value == "file"
        elif key in ("task", "algo", "seed", "seeds", "stop_after"):
            raise UserError(f"{key}= is not a setting: a line is {LINE_FORMAT}")
        elif key in sets:
            raise UserError(f"{key} is set twice")
        else:
            sets[key] = value
    algo, cls = _algorithm(algo_name)
    cls.Config.preset(scale).with_overrides(sets)  # an unknown or bad setting: UserError naming the valid ones
    return Entry(n, task, algo, int(seed_text), scale, stop_after, tuple(sets.items()), line, subdir, file_order)


def _algorithm(name: str):
    """``(name, class)``: the registered name and its class. A ``base+variant`` is resolved by the
    registry as any name; where the registry knows no variants at all (an algorithm class without a
    ``variants`` attribute), the name is passed through as written (with the base's registered name)
    with the base's class: the entry's run then fails in its own process, with the runner's message,
    and the rest of the queue goes on."""
    from . import registry

    try:
        cls = registry.resolve_algorithm(name)
        return registry.algorithm_name(name), cls
    except ValueError:
        base, plus, variant = name.partition("+")
        if not plus:
            raise
        cls = registry.resolve_algorithm(base)  # an unknown base: the registry's message with the valid names
        if hasattr(cls, "variants") or not re.fullmatch(r"[A-Za-z0-9_-]+", variant):
            raise  # the registry's own message: the variants it knows
        return f"{registry.algorithm_name(base)}+{variant.lower()}", cls


# ---- where a run stands ------------------------------------------------------------------------------
def progress_rows(path) -> list[dict]:
    """The run's progress rows (none for a run not started)."""
    return RunDir(path).read_progress()


def rows_done(path) -> int:
    """How many progress rows (steps) the run has: a count, without reading the rows' values."""
    p = RunDir(path).progress_path
    try:
        with open(p, newline="") as f:
            return max(0, sum(1 for _ in csv.reader(f)) - 1)
    except FileNotFoundError:
        return 0
    except (OSError, csv.Error, UnicodeDecodeError) as exc:
        raise UserError(f"progress log {str(p)!r} could not be read ({exc.__class__.__name__}): damaged?") from None


def is_done(entry: Entry, results) -> bool:
    """Finished (summary.json), or with ``stop-after=N``, N progress rows or more."""
    path = entry.path(results)
    if RunDir(path).is_finished():
        return True
    return bool(entry.stop_after) and rows_done(path) >= entry.stop_after


def lock_holder(path) -> str | None:
    """``"<host> <pid>"`` of the live process whose ``.lock`` holds the run, else None."""
    try:
        holder = (Path(path) / ".lock").read_text(errors="replace").strip()
    except OSError:
        return None
    return None if lock_is_stale(holder) else holder


def goes_first(entry: Entry, started: bool) -> bool:
    """Whether the entry starts before the not-started ones: its run has started and its line does not
    say ``order=file``."""
    return started and not entry.file_order


def runnable(entries: list[Entry], results, busy=(), skip=(), done=None) -> list[Entry]:
    """The entries that may start now, in the order to start them: not done, not in ``skip`` (idents),
    the first entry not done of its run (a later one naming the same run waits for it), its run neither
    in ``busy`` (run directories) nor locked by a live process; those whose run has started first (but
    not those whose line says ``order=file``), then the rest in file order. ``done``: a precomputed
    ``{entry: bool}`` (default: :func:`is_done`)."""
    busy = {Path(p) for p in busy}
    first = {}
    for e in entries:
        if e.ident in skip or (done[e] if done is not None else is_done(e, results)):
            continue
        first.setdefault(e.path(results), e)
    out = [e for p, e in first.items() if p not in busy and lock_holder(p) is None]
    started = {e: goes_first(e, rows_done(e.path(results)) > 0) for e in out}
    return sorted(out, key=lambda e: (not started[e], entries.index(e)))


def remaining_core_hours(rows: list[dict], budget: float, stop_after: int = 0) -> float | None:
    """What is left of a run, in core-hours, measured on its own last :data:`RATE_ROWS` progress rows:
    with ``stop_after`` N, (N - steps done) x their median wall time per step; otherwise (budget - env
    steps done) x their median wall time per env step. The median, not the mean: a row that spans a
    pause (``make campaign-pause``, a stop and resume, a machine busy with a test) would otherwise count
    its hours of waiting as the run's pace. None for a run with no rows (or no time measured)."""
    if not rows:
        return None
    deltas = _row_deltas(rows)[-RATE_ROWS:]
    if stop_after:
        left = max(0, stop_after - len(rows))
        per_step = [t for t, _ in deltas if t > 0]
        return 0.0 if left == 0 else (left * median(per_step) / 3600 if per_step else None)
    left = max(0.0, float(budget) - float(rows[-1].get("env_steps") or 0.0))
    if left == 0:
        return 0.0
    per_env = [t / e for t, e in deltas if t > 0 and e > 0]
    return left * median(per_env) / 3600 if per_env else None


def _row_deltas(rows: list[dict]) -> list[tuple[float, float]]:
    """Each progress row's (wall seconds, env steps) since the row before it (the first: since 0)."""
    wall = [0.0] + [float(r.get("wall_time") or 0.0) for r in rows]
    env = [0.0] + [float(r.get("env_steps") or 0.0) for r in rows]
    return [(wall[i] - wall[i - 1], env[i] - env[i - 1]) for i in range(1, len(wall))]


def run_core_hours(rows: list[dict], steps: int = 0) -> float | None:
    """A run's core-hours over its first ``steps`` progress rows (0: all), robust to pauses: each row's
    env steps at the median wall time per env step of the rows of its CuCo stage (of all rows where
    there are no stages), as :func:`remaining_core_hours` measures a pace. None without a measured pace."""
    rows = rows[:steps] if steps else rows
    deltas = _row_deltas(rows)
    group = [str(r.get("stage") or "") for r in rows]
    paces: dict[str, list[float]] = {}
    for g, (dt, de) in zip(group, deltas):
        if dt > 0 and de > 0:
            paces.setdefault(g, []).append(dt / de)
    if not paces:
        return None
    overall = median([x for v in paces.values() for x in v])
    return sum(de * median(paces.get(g) or [overall]) for g, (_, de) in zip(group, deltas)) / 3600


def sibling_core_hours(entry: Entry, results) -> float | None:
    """For an entry whose run has not started: the median core-hours (:func:`run_core_hours`) of the
    other seeds' runs of its task, algorithm, scale, results folder and settings that have done what it
    asks (finished; with ``stop-after=N``, N rows or more), over what it asks. None where there is none."""
    from .store import changed_settings, settings_text

    own, found = Path(entry.path(results)), []
    want = settings_text(dict(entry.sets))
    for sib in sorted(own.parent.glob("seed-*")):
        if sib == own or not sib.is_dir():
            continue
        run = RunDir(sib)
        try:
            config = json.loads(run.config_path.read_text())
            rows = run.read_progress()
        except (OSError, ValueError):
            continue
        changed = changed_settings(config) if isinstance(config, dict) else None
        if changed is None or settings_text(changed) != want:
            continue
        if entry.stop_after:
            if len(rows) < entry.stop_after:
                continue
        elif not run.is_finished():
            continue
        hours = run_core_hours(rows, entry.stop_after)
        if hours is not None:
            found.append(hours)
    return median(found) if found else None


def run_budget(entry: Entry, results) -> int:
    """The run's budget of env steps: its config.json's, else the scale's."""
    from .scales import budget

    cfg = RunDir(entry.path(results)).config_path
    try:
        return int(json.loads(cfg.read_text())["budget"])
    except (OSError, ValueError, KeyError, TypeError):
        return budget(entry.task, entry.scale)


def state_path(queue) -> Path:
    """Where a running scheduler keeps what it knows beyond the files (its pid, its failed entries)."""
    queue = Path(queue)
    return queue.parent / f".{queue.name}.state.json"


def read_state(queue) -> dict:
    try:
        state = json.loads(state_path(queue).read_text())
        return state if isinstance(state, dict) else {}
    except (OSError, ValueError):
        return {}


def scheduler_alive(state: dict) -> bool:
    return bool(state.get("pid")) and not lock_is_stale(f"{state.get('host', '')} {state.get('pid')}")


# ---- CPU time ----------------------------------------------------------------------------------------
def _proc_times() -> dict[int, tuple[int, float]]:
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
    times = _proc_times() if times is None else times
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
        import resource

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


# ---- status ------------------------------------------------------------------------------------------
def status_rows(entries: list[Entry], results, state: dict | None = None) -> list[dict]:
    """One dict per entry, in queue order: its state (done / running / started / waiting / failed),
    progress and remaining core-hours (None: not estimated; 0 for a done entry): a started run's from
    its own rows, a run not started from its other seeds' (``from_sibling``)."""
    state = state or {}
    failed = state.get("failed") or {}
    done = {e: is_done(e, results) for e in entries}
    running, seen = set(), set()
    for e in entries:  # a live lock: the run's first entry not done is the one running
        p = e.path(results)
        if not done[e] and p not in seen:
            seen.add(p)
            if lock_holder(p) is not None:
                running.add(e)
    out = []
    for e in entries:
        rows = progress_rows(e.path(results))
        last = rows[-1] if rows else {}
        budget = run_budget(e, results)
        env = int(float(last.get("env_steps") or 0))
        if done[e]:
            st = "done"
        elif e in running:
            st = "running"
        elif e.ident in failed:
            st = "failed"
        else:
            st = "started" if rows else "waiting"
        left = 0.0 if done[e] else remaining_core_hours(rows, budget, e.stop_after)
        sibling = left is None and not rows and not done[e]
        if sibling:
            left = sibling_core_hours(e, results)
            sibling = left is not None
        stage = ""
        if last.get("stage"):
            stage = f"stage {last['stage']}" + (f" ({last['size']}x{last['size']})" if last.get("size") else "")
        out.append(
            {
                "entry": e,
                "line": e.line,
                "task": e.task,
                "algo": e.algo,
                "seed": e.seed,
                "scale": e.scale,
                "stop_after": e.stop_after,
                "state": st,
                "steps": len(rows),
                "env_steps": env,
                "budget": budget,
                "stage": stage,
                "wall_h": float(last.get("wall_time") or 0) / 3600 if rows else 0.0,
                "left_h": left,
                "from_sibling": sibling,
                "lower_bound": st not in ("done", "failed") and larger_stage_ahead(e.task, rows, budget, e.stop_after),
                "failure": failed.get(e.ident) if st == "failed" else None,
            }
        )
    return out


def larger_stage_ahead(task: str, rows: list[dict], budget: float, stop_after: int = 0) -> bool:
    """Whether a curriculum run (its progress rows' ``size`` column: CuCo's stage grid) still has, before
    its end or its ``stop_after`` step, a stage larger than any its last :data:`RATE_ROWS` rows were
    measured in: larger stages run slower per step (more voxels to simulate and observe; CuCo's Pusher
    5x5 iterations took about 1.8 times its 3x3 ones), so an estimate at the measured pace is low. The
    stages are taken as equal shares of the budget along the task's curriculum, as CuCo's are."""
    try:
        sizes = [int(float(r["size"])) for r in rows[-RATE_ROWS:] if r.get("size") not in (None, "")]
    except (TypeError, ValueError):
        return False
    if not sizes:
        return False
    from .registry import resolve_task

    try:
        curriculum = [s[0] for s in resolve_task(task).curriculum]
    except Exception:  # (a task that cannot be loaded here: its run's own error says why)
        return False
    end = float(budget)
    if stop_after:  # where the stop falls, at the run's env steps per step so far
        end = min(end, stop_after * float(rows[-1].get("env_steps") or 0) / len(rows))
    share = float(budget) / len(curriculum)
    last_stage = min(len(curriculum) - 1, max(0, int((end - 1) // share))) if share > 0 else len(curriculum) - 1
    return max(curriculum[: last_stage + 1]) > min(sizes)


def totals(rows: list[dict], results, slots: int = 2) -> dict:
    """The remaining core-hours of the rows' runs (entries naming one run counted once: the larger of
    their estimates, the later ones including the earlier), the runs not estimated, and the wall hours
    at ``slots`` runs at once (each run on the first slot free, in the order the scheduler starts them)."""
    per_run, unknown = {}, set()
    for r in rows:
        if r["state"] in ("done", "failed"):
            continue
        p = r["entry"].path(results)
        if r["left_h"] is None:
            unknown.add(p)
        else:
            per_run[p] = max(per_run.get(p, 0.0), r["left_h"])
    unknown -= set(per_run)
    order = sorted(per_run, key=lambda p: next(i for i, r in enumerate(rows) if r["entry"].path(results) == p))
    order.sort(
        key=lambda p: (
            not any(
                goes_first(r["entry"], r["steps"] > 0)  # as runnable orders them
                for r in rows
                if r["entry"].path(results) == p
            )
        )
    )
    free = [0.0] * max(1, int(slots))
    for p in order:
        i = free.index(min(free))
        free[i] += per_run[p]
    return {
        "core_h": sum(per_run.values()),
        "runs": len(per_run),
        "unknown": len(unknown),
        "wall_h": max(free) if per_run else 0.0,
        "slots": max(1, int(slots)),
    }


def algo_label(e: Entry) -> str:
    """The status table's algo column: the algorithm, and what sets the entry's run apart from the plain
    one: another scale, a results subfolder, settings (``cuco (small)``, ``cuco [study-tokens]
    token_order=grid``)."""
    return (
        e.algo
        + ("" if e.scale == DEFAULT_SCALE else f" ({e.scale})")
        + (f" [{e.subdir}]" if e.subdir else "")
        + "".join(f" {k}={v}" for k, v in e.sets)
    )


def status_table(queue, slots: int = 2) -> str:
    """``cuco-bench queue status``: a row per entry and the totals."""
    queue = Path(queue)
    entries = parse_queue(queue)
    results = queue.parent
    state = read_state(queue)
    rows = status_rows(entries, results, state)
    head = [
        "line",
        "task",
        "algo",
        "seed",
        "stop-after",
        "state",
        "steps",
        "env steps",
        "stage",
        "wall h",
        "left core-h",
    ]
    table = []
    for r in rows:
        pct = (
            f"{r['env_steps']:,}/{r['budget']:,} ({100 * r['env_steps'] / r['budget']:.1f}%)"
            if r["budget"] and r["steps"]
            else "-"
        )
        table.append(
            [
                str(r["line"]),
                r["task"],
                algo_label(r["entry"]),
                str(r["seed"]),
                str(r["stop_after"] or "-"),
                r["state"],
                str(r["steps"]),
                pct,
                r["stage"] or "-",
                f"{r['wall_h']:.2f}" if r["steps"] else "-",
                "?"
                if r["left_h"] is None
                else ("~" if r["from_sibling"] else "") + f"{r['left_h']:.1f}" + ("+" if r["lower_bound"] else ""),
            ]
        )
    width = [max(len(h), *(len(t[i]) for t in table)) if table else len(h) for i, h in enumerate(head)]
    lines = ["  ".join(h.ljust(w) for h, w in zip(head, width)).rstrip()]
    lines += ["  ".join(c.ljust(w) for c, w in zip(t, width)).rstrip() for t in table]
    t = totals(rows, results, slots)
    sib = len({r["entry"].path(results) for r in rows if r["from_sibling"] and r["state"] not in ("done", "failed")})
    not_est = "".join(
        [
            f"; {sib} of them not started, estimated from another seed (~)" if sib else "",
            f"; +{t['unknown']} not started, not estimated (?)" if t["unknown"] else "",
        ]
    )
    low = any(r["lower_bound"] and r["left_h"] is not None for r in rows)
    lines.append(
        f"remaining: {'at least ' if low else ''}{t['core_h']:.1f} core-hours over {t['runs']} run(s)"
        f"{not_est}; at {t['slots']} slot(s) about {t['wall_h']:.1f} h of wall time"
    )
    if sib:
        lines.append(
            "~: a run not started, at the median core-hours of its other seeds' runs of the same task, "
            "method, scale and settings that have done what it asks (each at its own pace, stage by stage)"
        )
    if low:
        lines.append(
            "+: measured in a stage smaller than one still ahead of the run (or of its stop-after); "
            "larger stages run slower per step, so more"
        )
    for r in rows:
        if r["failure"]:
            lines.append(f"line {r['line']} failed: {r['failure']}")
    lines += repeated_lines(entries)
    if scheduler_alive(state):
        cpu = state.get("cpu")
        used = (
            f"; it and its runs used {cpu_text(cpu)} (as of its last state write)"
            if isinstance(cpu, dict) and {"core_h", "wall_h", "share", "cores"} <= set(cpu)
            else ""
        )
        lines.append(
            f"scheduler: running (pid {state['pid']}, {state.get('slots', '?')} slots, since "
            f"{state.get('since', '?')}){used}"
        )
    else:
        lines.append("scheduler: not running")
    return "\n".join(lines)


# ---- the scheduler -----------------------------------------------------------------------------------
class _Child:
    """A running entry: its process, and a thread passing its output on (and keeping the last lines)."""

    def __init__(self, entry: Entry, proc: subprocess.Popen, out):
        self.entry, self.proc, self.began = entry, proc, time.monotonic()
        self.tail = deque(maxlen=40)
        self.thread = threading.Thread(target=self._pump, args=(out,), daemon=True)
        self.thread.start()

    def _pump(self, out):
        for line in self.proc.stdout:
            self.tail.append(line.rstrip("\n"))
            try:
                out.write(line)
                out.flush()
            except (OSError, ValueError):
                pass

    def message(self) -> str:
        """The child's own account of its end: the CLI's error line, else its job's outcome line."""
        self.thread.join(5)
        lines = [t for t in self.tail if t.strip()]
        for t in reversed(lines):
            if t.startswith("cuco-bench: error:"):
                return t
        for t in reversed(lines):
            if t.startswith(self.entry.key + ":"):
                return t[len(self.entry.key) + 1 :].strip()
        return lines[-1] if lines else "no output"


class Scheduler:
    """``cuco-bench queue run``: keeps ``slots`` entries of the queue running (see the module docstring).

    Each entry runs as ``cuco-bench run ... --resume --jobs 1 --workers 1`` in a child process, which
    inherits this one's niceness and process group, with one thread (``OMP_NUM_THREADS=1``, ...).
    A child that fails (a non-zero exit that is not a stop) is logged and skipped until the scheduler
    restarts. SIGTERM or SIGINT: nothing more starts; the stop is passed on to the children as SIGTERM
    (after :data:`STOP_GRACE` seconds: a stop sent to the whole process group, as ``make campaign-stop``
    and a terminal's Ctrl-C do, has reached them already, and theirs, saving a checkpoint, ignores a
    second SIGTERM), and the scheduler waits for them to exit."""

    def __init__(self, queue, slots: int = 2, log: str = "", poll: float = 5.0, out=None):
        if int(slots) < 1:
            raise UserError(f"--slots must be at least 1, got {slots}")
        if not float(poll) > 0:
            raise UserError(f"--poll must be a number of seconds > 0, got {poll}")
        self.queue, self.results = Path(queue), Path(queue).parent
        self.slots, self.log_path, self.poll = int(slots), str(log or ""), float(poll)
        self.out = out or sys.stdout
        self.children: list[_Child] = []
        self.failed: dict[str, str] = {}  # ident -> why: skipped for the rest of this scheduler's life
        self.stopped_outside: set[str] = set()
        self.stop_signal = None
        self.stop_at = 0.0
        self.forwarded = False
        self.since = time.strftime("%Y-%m-%dT%H:%M:%S")
        self.queue_error = None
        self.clock = CpuClock()
        self.cpu_written = time.monotonic()

    # ---- output
    def log(self, text: str) -> None:
        line = f"{time.strftime('%Y-%m-%dT%H:%M:%S')} queue: {text}\n"
        try:
            self.out.write(line)
            self.out.flush()
        except (OSError, ValueError):
            pass
        if self.log_path:
            Path(self.log_path).parent.mkdir(parents=True, exist_ok=True)
            with open(self.log_path, "a") as f:
                f.write(line)

    def write_state(self, final: bool = False) -> None:
        import socket

        state = {
            "pid": 0 if final else os.getpid(),
            "host": socket.gethostname(),
            "since": self.since,
            "slots": self.slots,
            "failed": self.failed,
            "running": {c.entry.ident: c.proc.pid for c in self.children},
            "cpu": self.cpu(),
        }
        self.cpu_written = time.monotonic()
        try:
            atomic_write_json(state_path(self.queue), state)
        except OSError as exc:
            self.log(f"could not write {state_path(self.queue)}: {exc}")

    def cpu(self) -> dict:
        """What this scheduler and its processes have used so far (:class:`CpuClock`)."""
        return self.clock.reading([c.proc.pid for c in self.children])

    # ---- signals
    def _on_signal(self, signum, frame):
        if self.stop_signal is None:
            self.stop_at = time.monotonic()
        self.stop_signal = signum
        self.forwarded = False  # a second signal is passed on too

    def _forward(self) -> None:
        if self.forwarded or time.monotonic() - self.stop_at < STOP_GRACE:
            return
        self.forwarded = True
        for c in self.children:
            if c.proc.poll() is None:
                try:
                    c.proc.send_signal(signal.SIGTERM)
                except ProcessLookupError:
                    pass

    # ---- the loop
    def read_queue(self, entries):
        """The queue as the file now says, or (an edit that broke it) the last good one, logged once."""
        try:
            fresh = parse_queue(self.queue)
        except ValueError as exc:
            if str(exc) != self.queue_error:
                self.log(f"the queue cannot be read, keeping its last good version: {exc}")
            self.queue_error = str(exc)
            return entries
        self.queue_error = None
        return fresh

    def start(self, e: Entry) -> None:
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        for k in THREAD_VARS:
            env.setdefault(k, "1")
        cmd = e.command(self.results, self.log_path)
        proc = subprocess.Popen(
            cmd,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            bufsize=1,
            env=env,
        )
        self.children.append(_Child(e, proc, self.out))
        self.log(f"start {e.key} (line {e.line}: {e.text or e.ident}), pid {proc.pid}")

    def reap(self) -> bool:
        """Handle the children that have exited; whether any did."""
        ended, used = [], {}
        for c in list(self.children):
            before = self.clock.children_reaped_s()
            if c.proc.poll() is not None:  # reaped here: its CPU time (and its own reaped children's)
                used[c] = self.clock.children_reaped_s() - before
                ended.append(c)
        for c in ended:
            self.children.remove(c)
            e, rc, msg = c.entry, c.proc.returncode, c.message()
            hours = (time.monotonic() - c.began) / 3600
            hours = f"{hours:.2f} h ({used[c] / 3600:.2f} core-h)"
            where = f"{e.key} (line {e.line})"
            if self.stop_signal is not None and (rc == 0 or rc in STOP_CODES or rc < 0):
                self.log(f"{where} stopped (exit {rc}) after {hours}: {msg}")
            elif rc == 0 and self._done(e):
                self.log(f"{where} ended after {hours}: {msg}")
            elif rc in STOP_CODES:
                self.stopped_outside.add(e.ident)
                self.log(
                    f"{where} was stopped from outside (exit {rc}) after {hours}: not restarted "
                    f"until the scheduler restarts"
                )
            else:
                why = f"exit {rc}: {msg}" if rc else f"exit 0 but its run is not done: {msg}"
                self.failed[e.ident] = why
                self.log(f"FAILED {where} ({e.text or e.ident}), {why}; skipped until the scheduler restarts")
        if ended:
            self.write_state()
        return bool(ended)

    def _done(self, e: Entry) -> bool:
        try:
            return is_done(e, self.results)
        except ValueError:
            return False

    def plan(self, entries) -> list[Entry]:
        skip = set(self.failed) | self.stopped_outside
        busy = [c.entry.path(self.results) for c in self.children]
        return runnable(entries, self.results, busy=busy, skip=skip)[: self.slots - len(self.children)]

    def left(self, entries) -> list[Entry]:
        skip = set(self.failed) | self.stopped_outside
        return [e for e in entries if e.ident not in skip and not self._done(e)]

    def run(self) -> int:
        entries = parse_queue(self.queue)  # a bad queue: the one-line error, before anything starts
        handlers = {s: signal.signal(s, self._on_signal) for s in (signal.SIGTERM, signal.SIGINT)}
        try:
            return self._loop(entries)
        finally:
            for s, h in handlers.items():
                signal.signal(s, h)

    def _loop(self, entries) -> int:
        done = sum(self._done(e) for e in entries)
        self.log(
            f"scheduler started (pid {os.getpid()}, {self.slots} slot(s)): {len(entries)} entries in "
            f"{self.queue}, {done} done"
        )
        for note in repeated_lines(entries):
            self.log(note)
        self.write_state()
        last_plan, waiting_note = None, None
        while True:
            freed = self.reap()
            if self.stop_signal is not None:
                if not self.children:
                    self.log(
                        f"stopped by signal {self.stop_signal}; nothing is running; since it started "
                        f"{self.since}, the scheduler and its runs used {cpu_text(self.cpu())}"
                    )
                    break
                self._forward()
                time.sleep(0.2)
                continue
            now = time.monotonic()
            if len(self.children) < self.slots and (freed or last_plan is None or now - last_plan >= self.poll):
                last_plan = now
                entries = self.read_queue(entries)
                try:
                    picks = self.plan(entries)
                except ValueError as exc:  # a damaged progress log, say: said, and tried again later
                    self.log(f"cannot plan: {exc}")
                    picks = []
                for e in picks:
                    self.start(e)
                if picks:
                    self.write_state()
                if not self.children:
                    left = self.left(entries)
                    if not left:
                        self.log(
                            "nothing left to run"
                            + (f" ({len(self.failed)} failed)" if self.failed else "")
                            + f"; since it started {self.since}, the scheduler and its runs used "
                            + cpu_text(self.cpu())
                        )
                        break
                    note = ", ".join(e.key for e in left)
                    if note != waiting_note:
                        self.log(f"waiting: {note} (held by another runner, or waiting for an earlier entry)")
                    waiting_note = note
            if time.monotonic() - self.cpu_written >= CPU_EVERY:
                self.write_state()  # the status's live CPU figure
            time.sleep(min(0.5, self.poll))
        self.write_state(final=True)
        if self.stop_signal is not None:
            return 130
        return 1 if self.failed else 0
