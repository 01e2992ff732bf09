"""The campaign's run queue (its operations, apart from the library a user imports): an ordered list of runs in a text file, worked through ``--slots`` at a time.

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

The package: :mod:`.entries` (the file), :mod:`.runs` (what it reads of its runs, and the rules),
:mod:`.estimates` (the core-hours left), :mod:`.cpu` (CPU accounting), :mod:`.status` (``queue status``),
:mod:`.scheduler` (``queue run``).
"""

from .cpu import CpuClock, cpu_text, tree_cpu_s
from .entries import (
    CHECKPOINT_INTERVAL,
    DEFAULT_SCALE,
    LINE_FORMAT,
    Entry,
    parse_line,
    parse_queue,
    parse_queue_text,
    repeated_lines,
)
from .estimates import (
    RATE_ROWS,
    larger_stage_ahead,
    remaining_core_hours,
    run_budget,
    run_core_hours,
    sibling_core_hours,
)
from .runs import goes_first, is_done, lock_holder, progress_rows, rows_done, runnable
from .scheduler import CPU_EVERY, STOP_CODES, STOP_GRACE, THREAD_VARS, Scheduler
from .status import algo_label, read_state, scheduler_alive, state_path, status_rows, status_table, totals

__all__ = [
    "LINE_FORMAT",
    "DEFAULT_SCALE",
    "CHECKPOINT_INTERVAL",
    "Entry",
    "parse_queue",
    "parse_queue_text",
    "repeated_lines",
    "parse_line",
    "progress_rows",
    "rows_done",
    "is_done",
    "lock_holder",
    "goes_first",
    "runnable",
    "RATE_ROWS",
    "remaining_core_hours",
    "run_core_hours",
    "sibling_core_hours",
    "run_budget",
    "larger_stage_ahead",
    "tree_cpu_s",
    "CpuClock",
    "cpu_text",
    "state_path",
    "read_state",
    "scheduler_alive",
    "status_rows",
    "totals",
    "algo_label",
    "status_table",
    "CPU_EVERY",
    "STOP_GRACE",
    "STOP_CODES",
    "THREAD_VARS",
    "Scheduler",
]
