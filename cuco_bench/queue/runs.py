"""What the queue reads of its runs (progress rows, finished or not, who holds a run) and the rules that
pick what runs next."""

from __future__ import annotations

import csv
from pathlib import Path

from ..errors import UserError
from ..locks import lock_is_stale
from ..store import RunDir
from .entries import Entry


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
