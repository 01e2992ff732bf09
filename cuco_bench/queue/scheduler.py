"""``cuco-bench queue run``: the scheduler that keeps ``--slots`` entries of a queue running."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections import deque
from pathlib import Path

from ..atomic import atomic_write_json
from ..errors import UserError
from ..outcome import OUTCOME_FILE, Outcome
from .cpu import CpuClock, cpu_text
from .entries import Entry, parse_queue, repeated_lines
from .runs import is_done, runnable
from .status import state_path

CPU_EVERY = 60.0  # seconds between the scheduler's writes of its processes' CPU time to its state


STOP_GRACE = 2.0  # seconds before a stop is passed on to the children (see Scheduler)


STOP_CODES = {130, 128 + signal.SIGTERM, -signal.SIGTERM, -signal.SIGINT}  # a child that was stopped


THREAD_VARS = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS", "OPENBLAS_NUM_THREADS")


class _Child:
    """A running entry: its process, and a thread passing its output on (and keeping the last lines)."""

    def __init__(self, entry: Entry, proc: subprocess.Popen, out):
        self.entry, self.proc, self.began = entry, proc, time.monotonic()
        self.began_wall = time.time()  # (an outcome.json older than this is an earlier run's)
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

    def message(self, results) -> str:
        """How the child's run ended, as its ``outcome.json`` records it; a child that ended before its run
        recorded one (the command refused its arguments, or it was stopped) is told by its error line."""
        run = self.entry.path(results)
        try:
            fresh = (run / OUTCOME_FILE).stat().st_mtime >= self.began_wall
        except OSError:
            fresh = False
        outcome = Outcome.read(run) if fresh else None
        if outcome is not None:
            return outcome.line()[len(self.entry.key) + 1 :].strip()
        self.thread.join(5)
        lines = [t for t in self.tail if t.strip()]
        for t in reversed(lines):
            if t.startswith("cuco-bench: error:"):
                return t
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
            e, rc, msg = c.entry, c.proc.returncode, c.message(self.results)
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
