"""TensorBoard event files of runs: the numbers of progress.csv, live, with env steps on the x axis.

:class:`TensorBoardEvents` is a runner reporter (``cuco-bench run`` adds it unless ``--no-tensorboard``
is given or the ``tensorboard`` package is missing): it keeps one event file, :data:`EVENT_FILE`, in
each run directory, one event per progress row. Every numeric column of the row is a scalar (tags
grouped as ``score/``, ``ppo/``, ``time/`` and ``progress/``); a column holding a list of numbers
(``scores``: every robot's score of a generation, ``population_fitness``) is a histogram. Columns that
hold bodies or other nested values are left out. The x axis of every tag is the row's ``env_steps``;
the event's wall time is the run's own clock (its start plus the row's ``wall_time``), so a run paused
and resumed shows no gap.

A resumed run starts from its checkpoint's rows: the reporter rewrites the event file from those rows
(atomically) and appends from there, so the file never holds a step twice, nor a step that the
checkpoint had not reached. :func:`export_run` writes the same file from a progress.csv alone
(``cuco-bench export-tb``), for runs made without the reporter.

Only ``run.rd.path``, ``run.rows``, ``run.wall_time()`` and the rows are used; the records are written
with the tensorboard package's own record writer and protobufs.
"""

from __future__ import annotations

import importlib.util
import io
import json
import math
import os
import time
from pathlib import Path

import numpy as np

from .errors import UserError
from .store import RunDir

EVENT_FILE = "events.out.tfevents.cuco-bench"  # TensorBoard reads every file whose name holds "tfevents"
HISTOGRAM_BUCKETS = 30

# tag groups of the known columns (TensorBoard groups tags by what comes before the first "/")
GROUPS = {
    "score": ("train_score", "eval_score", "best_score", "design_success", "empty_cell_designs"),
    "ppo": ("entropy", "approx_kl"),
    "time": ("wall_time", "steps_per_s", "rollout_s", "update_s"),
}
GROUP_OF = {col: group for group, cols in GROUPS.items() for col in cols}
OTHER_GROUP = "progress"
X_AXIS = "env_steps"  # the step of every event; not logged as a tag of its own


def available() -> bool:
    """Whether the tensorboard package is installed (the reporter needs its protobufs)."""
    return importlib.util.find_spec("tensorboard") is not None


def tag(column: str) -> str:
    """The TensorBoard tag of a progress column: ``train_score`` -> ``score/train_score``."""
    return f"{GROUP_OF.get(column, OTHER_GROUP)}/{column}"


def _number(v):
    """A scalar value as a float, or None: numbers, and the strings of a progress.csv that hold one."""
    if isinstance(v, bool):
        return float(v)
    if isinstance(v, (int, float)) or (hasattr(v, "dtype") and getattr(v, "ndim", 1) == 0):
        v = float(v)
    elif isinstance(v, str):
        s = v.strip()
        if s in ("True", "False"):
            return float(s == "True")
        try:
            v = float(s)
        except ValueError:
            return None
    else:
        return None
    return v if math.isfinite(v) else None


def _numbers(v):
    """A flat list of numbers (a list, or its JSON text as progress.csv holds it) as floats, or None."""
    if isinstance(v, str):
        s = v.strip()
        if not s.startswith("["):
            return None
        try:
            v = json.loads(s)
        except ValueError:
            return None
    if hasattr(v, "tolist") and getattr(v, "ndim", 0) == 1:
        v = v.tolist()
    if not isinstance(v, (list, tuple)) or not v:
        return None
    out = [_number(x) for x in v]
    return None if any(x is None for x in out) else out


def row_values(row: dict) -> tuple[int, dict, dict]:
    """(x, {tag: scalar}, {tag: list of numbers}) of one progress row; x is its env steps."""
    x = int(float(row[X_AXIS]))
    scalars, lists = {}, {}
    for col, v in row.items():
        if col == X_AXIS:
            continue
        n = _number(v)
        if n is not None:
            scalars[tag(col)] = n
            continue
        xs = _numbers(v)
        if xs is not None:
            lists[tag(col)] = xs
    return x, scalars, lists


# ---- records ------------------------------------------------------------------------------------------
def _histogram(values):
    from tensorboard.compat.proto.summary_pb2 import HistogramProto  # (optional at run time: see available())

    a = np.asarray(values, dtype=float)
    counts, edges = np.histogram(a, bins=min(HISTOGRAM_BUCKETS, max(1, len(a))))
    return HistogramProto(
        min=float(a.min()),
        max=float(a.max()),
        num=float(len(a)),
        sum=float(a.sum()),
        sum_squares=float((a * a).sum()),
        bucket_limit=[float(e) for e in edges[1:]],
        bucket=[float(c) for c in counts],
    )


def _record(data: bytes) -> bytes:
    """One TFRecord: the framing the tensorboard package's RecordWriter writes."""
    from tensorboard.summary.writer.record_writer import RecordWriter  # (optional at run time: see available())

    buf = io.BytesIO()
    RecordWriter(buf).write(data)
    return buf.getvalue()


def header_record(wall: float) -> bytes:
    from tensorboard.compat.proto.event_pb2 import Event  # (optional at run time: see available())

    return _record(Event(wall_time=wall, file_version="brain.Event:2").SerializeToString())


def row_record(row: dict, anchor: float) -> bytes:
    """The event of one progress row (its scalars and histograms at x = env steps)."""
    # (optional at run time: see available())
    from tensorboard.compat.proto.event_pb2 import Event
    from tensorboard.compat.proto.summary_pb2 import Summary  # (the same)

    x, scalars, lists = row_values(row)
    wall = _number(row.get("wall_time"))
    values = [Summary.Value(tag=t, simple_value=v) for t, v in scalars.items()]
    values += [Summary.Value(tag=t, histo=_histogram(v)) for t, v in lists.items()]
    event = Event(wall_time=anchor + (wall or 0.0), step=x, summary=Summary(value=values))
    return _record(event.SerializeToString())


def write_events(path, rows, anchor: float) -> Path:
    """Write the event file ``path`` of ``rows`` atomically (a temporary file renamed onto it; its name
    has no "tfevents", so TensorBoard never reads it half-written)."""
    path = Path(path)
    data = header_record(anchor) + b"".join(row_record(r, anchor) for r in rows)
    tmp = path.with_name(f".tb-rewrite.{os.getpid()}.tmp")
    try:
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


# ---- the reporter ---------------------------------------------------------------------------------------
class TensorBoardEvents:
    """A runner reporter (see :class:`cuco_bench.runner.Reporter`'s hooks): the run's event file."""

    def __init__(self):
        self.file = None
        self.anchor = 0.0

    def start(self, run, info: dict) -> None:
        self.anchor = time.time() - run.wall_time()
        path = Path(run.rd.path) / EVENT_FILE
        write_events(path, run.rows, self.anchor)  # a new run: the header only; a resumed one: its rows
        self.file = open(path, "ab")

    def before_step(self, run) -> None:
        pass

    def unit(self, run, info: dict) -> None:
        pass

    def step(self, run, row: dict) -> None:
        if self.file is None:
            return
        self.file.write(row_record(row, self.anchor))
        self.file.flush()

    def warning(self, run, message: str) -> None:
        pass

    def finish(self, run, summary: dict) -> None:
        self.close()

    def stop(self, run) -> None:
        self.close()

    def close(self) -> None:
        if self.file is not None:
            self.file.close()
            self.file = None


# ---- export and reading back -----------------------------------------------------------------------------
def run_dirs(path) -> list[Path]:
    """The run directories at or under ``path``: every folder that holds a progress.csv."""
    path = Path(path)
    if (path / "progress.csv").is_file():
        return [path]
    return sorted(p.parent for p in path.rglob("progress.csv"))


def export_run(run_dir, out=None) -> Path:
    """Write the event file of ``run_dir``'s progress.csv to ``out`` (a folder; default the run
    directory itself); returns its path. The wall times start where progress.csv's first row says,
    counted back from the file's last change."""
    rd = RunDir(Path(run_dir))
    rows = rd.read_progress()
    if not rows:
        raise UserError(f"{str(run_dir)!r} has no progress rows (no progress.csv, or an empty one)")
    last = _number(rows[-1].get("wall_time")) or 0.0
    anchor = rd.progress_path.stat().st_mtime - last
    out = Path(out) if out is not None else rd.path
    out.mkdir(parents=True, exist_ok=True)
    return write_events(out / EVENT_FILE, rows, anchor)


def export(path, out=None) -> list[Path]:
    """Export every run at or under ``path``; with ``out``, each run's file goes to the same relative
    folder under ``out`` (``path`` itself is never written then)."""
    path = Path(path)
    dirs = run_dirs(path)
    if not dirs:
        raise UserError(f"no run directory (a folder with a progress.csv) at or under {str(path)!r}")
    return [export_run(d, None if out is None else Path(out) / d.relative_to(path)) for d in dirs]


def read_events(path) -> dict:
    """{"scalars": {tag: [(step, value)]}, "histograms": {tag: [(step, HistogramValue)]}} of an event
    file (or a run directory holding :data:`EVENT_FILE`), read with the tensorboard package's reader."""
    # (optional at run time: see available())
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    path = Path(path)
    if path.is_dir():
        path = path / EVENT_FILE
    acc = EventAccumulator(str(path), size_guidance={"scalars": 0, "histograms": 0})
    acc.Reload()
    tags = acc.Tags()
    return {
        "scalars": {t: [(e.step, e.value) for e in acc.Scalars(t)] for t in tags["scalars"]},
        "histograms": {t: [(e.step, e.histogram_value) for e in acc.Histograms(t)] for t in tags["histograms"]},
    }
