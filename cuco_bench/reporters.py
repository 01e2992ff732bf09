"""The reporters of a run: observers called at each of its events (start, step, unit of work, warning,
finish, stop). Progress rows, the log file, checkpoints and the progress messages are reporters."""

from __future__ import annotations

import copy
import time
from pathlib import Path


def _progress_text(row: dict, budget: int) -> str:
    parts = [
        f"step {row['step']}",
        f"env_steps {row['env_steps']}/{budget} ({100 * row['env_steps'] / budget:.1f}%)",
        f"wall {row['wall_time'] / 3600:.2f}h",
    ]
    for k in ("stage", "generation", "eval_score", "best_score", "design_success"):
        v = row.get(k)
        if v is not None and v == v:  # skip NaN
            parts.append(f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {v}")
    return " ".join(parts)


class Reporter:
    """An observer of one run (as neat-python's reporters): the runner calls each hook of each of its
    reporters, in order. Progress rows, the log file, checkpoints and the progress bars are reporters;
    a user's own (e.g. a tracker) is one more. Each hook gets ``run`` (the :class:`JobRun`) and the
    run's news as plain values, which are all a reporter needs."""

    def start(self, run, info: dict) -> None:
        """The run begins or resumes. ``info``: ``job`` (its key, task/algo/seed-N), ``scale``, ``budget``
        and ``spent`` (env steps), ``units`` (of work done), ``resumed_at`` (the step it resumes after,
        or None for a fresh start) and ``kept`` (the finished map jobs, e.g. trained robots, of the next
        step that a checkpoint inside that step gave back: 0 if none)."""

    def before_step(self, run) -> None:
        """A step is about to run."""

    def unit(self, run, info: dict) -> None:
        """A unit of work is done: one map job (a robot trained) inside a step, or a step of the
        algorithm's own envs (a CuCo iteration). ``info``: ``step`` (the step it belongs to), ``units``,
        ``spent`` and ``budget``. A population's generation is many units: this is what moves while it
        runs."""

    def step(self, run, row: dict) -> None:
        """A step has run; ``row`` is its progress row (``step``, ``env_steps``, ``units``, the
        algorithm's record)."""

    def warning(self, run, message: str) -> None:
        """Something the user should know (e.g. a damaged checkpoint skipped)."""

    def finish(self, run, summary: dict) -> None:
        """The run finished; ``summary`` is what summary.json holds."""

    def stop(self, run) -> None:
        """The run is being stopped (Ctrl-C, SIGTERM) before its end, inside a step or between two."""


class ProgressRows(Reporter):
    """progress.csv: every row so far, rewritten atomically after each step."""

    def start(self, run, info):
        run.rd.write_progress(run.rows)

    def step(self, run, row):
        run.rd.write_progress(run.rows)


class LogFile(Reporter):
    """One time-stamped line per event in ``path`` (``--log``), for runs in the background."""

    def __init__(self, path):
        self.path = Path(path)
        self.key, self.budget = "", 0

    def line(self, text: str) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with open(self.path, "a") as f:
            f.write(f"{time.strftime('%Y-%m-%dT%H:%M:%S')} {self.key} {text}\n")

    def start(self, run, info):
        self.key, self.budget = info["job"], info["budget"]
        if info["resumed_at"] is not None:
            kept = info["kept"]  # a checkpoint inside a step: the trainings it had finished
            step = f"; {kept} training{'s' if kept != 1 else ''} of step {info['resumed_at'] + 1} kept" if kept else ""
            self.line(f"resumed at step {info['resumed_at']} ({info['spent']} env steps{step})")
        else:
            self.line(f"started (scale {info['scale']}, budget {info['budget']} env steps)")

    def step(self, run, row):
        self.line(_progress_text(row, self.budget))

    def finish(self, run, summary):
        self.line(f"finished: final score {summary['final_score']:.4f}")

    def warning(self, run, message):
        self.key = self.key or run.job.key
        self.line(f"warning: {message}")


class Checkpoints(Reporter):
    """A checkpoint when ``interval`` seconds have passed since the last one, and at the end; for
    algorithms with ``partial_steps``, also between the trainings of a step (the state the step started
    from, with the trainings it has finished: a resumed run replays the step and gets them back).

    A run stopped by Ctrl-C or SIGTERM (``make campaign-stop``, a cluster's preemption notice) saves
    what it has done since the last checkpoint before it goes: the end of its last step, or the
    trainings its step has finished. A SIGKILL loses that, up to ``interval`` seconds of work."""

    def __init__(self, interval: float):
        self.interval = float(interval)
        self.last = time.perf_counter()
        self.unsaved = None  # (step, payload or a callable giving it): done since the last checkpoint

    def start(self, run, info):
        self.last = time.perf_counter()

    def _due(self) -> bool:
        return time.perf_counter() - self.last >= self.interval

    def _save(self, run, step, payload):
        run.rd.save_checkpoint(step, payload, run_id=run.run_id)
        self.last = time.perf_counter()
        self.unsaved = None

    def before_step(self, run):
        at_start = run.step_start()
        if at_start is None:
            return

        def mid_step():
            return run.mid_step(at_start)

        def between_trainings():
            if self._due():
                self._save(run, at_start["step"], mid_step())
            else:
                self.unsaved = (at_start["step"], mid_step)

        run.between_chunks(between_trainings)

    def step(self, run, row):
        if self._due() or run.done:
            self._save(run, run.step, run.checkpoint())
        else:  # a copy: the algorithm's next step changes its state in place
            self.unsaved = (run.step, copy.deepcopy(run.checkpoint()))

    def stop(self, run):
        if self.unsaved is not None:
            step, payload = self.unsaved
            self._save(run, step, payload() if callable(payload) else payload)


class Progress(Reporter):
    """Progress and warnings as messages to ``sink``: ``("progress", key, spent, budget, detail)``, after
    the start, every unit of work and every step (``detail``: ``units``, ``step``), and ``("warning",
    key, message)`` (the progress bars of :func:`run_jobs`, through its executor)."""

    def __init__(self, sink):
        self.sink = sink
        self.key = ""

    def start(self, run, info):
        self.key, self.budget = info["job"], info["budget"]
        self.sink(
            "progress",
            self.key,
            info["spent"],
            self.budget,
            {"units": info["units"], "step": info["resumed_at"] or 0, "start": True},
        )

    def unit(self, run, info):
        self.sink("progress", self.key, info["spent"], info["budget"], {"units": info["units"], "step": info["step"]})

    def step(self, run, row):
        self.sink("progress", self.key, row["env_steps"], self.budget, {"units": row["units"], "step": row["step"]})

    def warning(self, run, message):
        self.sink("warning", self.key or run.job.key, message)


class PrintWarnings(Reporter):
    def warning(self, run, message):
        print(f"warning: {run.job.key}: {message}")
