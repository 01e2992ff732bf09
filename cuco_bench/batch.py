"""Many jobs at once: ``n_parallel`` at a time in processes or as Ray tasks, with progress bars (or
plain lines when the output is not a terminal), and a lost Ray node's job run again from its checkpoint."""

from __future__ import annotations

import json
import os
import time
import uuid
from dataclasses import replace
from pathlib import Path

from tqdm import tqdm

from .atomic import atomic_write_json
from .errors import UserError
from .executors import RAY_RETRIES, lost_reason, make_executor
from .jobs import Job, job_config
from .outcome import Outcome, Status
from .reporters import Progress
from .runner import run_job
from .store import RunDir

# with --no-progress, a job prints a line of progress after a unit of its work (a robot trained, an
# iteration) at most this often (seconds): what shows a long wait is moving, without a flood of lines
PROGRESS_LINE_INTERVAL_S = 30.0


def run_jobs(jobs: list[Job], n_parallel: int = 1, executor: str = "local", progress: bool = True) -> list[Outcome]:
    """Run jobs, ``n_parallel`` at a time (``executor`` "local": in this process or a process pool;
    "ray": Ray tasks), with progress bars; returns each job's outcome in order.

    With Ray each job writes its run directory on the node that runs it, so ``--results`` must be
    storage that every node sees at the same path (a shared file system): each job checks that it
    sees a marker the head wrote there, and fails with a clear message if not."""
    todo = [j for j in jobs if not RunDir(j.path).is_finished()]  # (plan_jobs checked their settings)
    outcomes = {j.key: Outcome(j.key, Status.SKIPPED, str(j.path)) for j in jobs if j not in todo}
    if not todo:
        return [outcomes[j.key] for j in jobs]
    budgets = {j.key: job_config(j)["budget"] for j in todo}
    overall = tqdm(
        total=sum(budgets.values()),
        unit="step",
        unit_scale=True,
        desc="all jobs",
        disable=not progress,
        position=0,
        bar_format=BAR_FORMAT,
    )
    bars, spent, lines, etas, overall_eta = {}, {k: 0 for k in budgets}, {}, {}, Eta()

    def handle(kind, key, *data):
        if kind == "warning":
            tqdm.write(f"warning: {key}: {data[0]}")
            return
        value, total, detail = (*data, {})[:3]
        if not progress:  # a line now and then instead of bars (logs, pipes)
            now = time.monotonic()
            if key not in lines or now - lines[key] >= PROGRESS_LINE_INTERVAL_S:
                lines[key] = now
                print(_progress_line(key, value, total, detail), flush=True)
            return
        if key not in bars:
            bars[key] = tqdm(
                total=total,
                unit="step",
                unit_scale=True,
                desc=key,
                leave=False,
                disable=not progress,
                position=len(bars) + 1,
                bar_format=BAR_FORMAT,
            )
            etas[key] = Eta()
        now = time.monotonic()
        bars[key].n = min(value, bars[key].total)
        overall.update(min(value, budgets[key]) - spent[key])
        spent[key] = min(value, budgets[key])
        if not detail.get("start"):  # a unit of work done: the estimates' measure
            etas[key].update(bars[key].n, now)
            overall_eta.update(overall.n, now)
        bars[key].set_postfix_str(etas[key].text(bars[key].total), refresh=False)
        overall.set_postfix_str(overall_eta.text(overall.total), refresh=False)
        bars[key].refresh()
        overall.refresh()

    ex = make_executor(executor, n_parallel)
    try:
        sink = ex.sink(handle)
        shared = mark_shared_results(todo) if executor == "ray" else None
        results = ex.map(
            _run_job_task,
            [{"job": j, "sink": sink, "shared": shared} for j in todo],
            on_error=lambda i, exc: Outcome(
                todo[i].key, Status.FAILED, str(todo[i].path), message=f"{exc.__class__.__name__}: {exc}"
            ),
            retry=lambda i, kw, exc, attempt: _resumed(kw, exc, attempt, handle),
        )
        ex.close()
    except BaseException:  # Ctrl-C or SIGTERM in the parent: no worker outlives it
        ex.stop()
        raise
    finally:
        for b in bars.values():
            b.close()
        overall.close()
    for j, r in zip(todo, results):
        outcomes[j.key] = r
    return [outcomes[j.key] for j in jobs]


# the progress bars: tqdm's, without its own estimate of the time left (from the bar's start, so weighed
# down by the start-up: workers, compilation); Eta's instead, in the postfix
BAR_FORMAT = "{desc}: {percentage:3.0f}%|{bar}| {n_fmt}/{total_fmt} [{elapsed}{postfix}]"


class Eta:
    """The time left, from measured work only: the rate between the first unit of work done (whose
    time holds the start-up) and the latest one; no estimate until two units are done."""

    def __init__(self):
        self.first = self.last = None

    def update(self, done: float, now: float) -> None:
        if self.first is None:
            self.first = (done, now)
        else:
            self.last = (done, now)

    def text(self, total: float) -> str:
        """``"ETA 12:34"``, or "" while the work measured is not enough to say."""
        if self.last is None:
            return ""
        (n0, t0), (n1, t1) = self.first, self.last
        if n1 <= n0 or t1 <= t0:
            return ""

        return "ETA " + tqdm.format_interval(max(total - n1, 0) * (t1 - t0) / (n1 - n0))


def _progress_line(key, spent, budget, detail: dict) -> str:
    """The line ``--no-progress`` prints for a job (at most every :data:`PROGRESS_LINE_INTERVAL_S`). It
    does not start as the job's outcome line does (``key: status``), which ``cuco-bench queue`` reads."""
    what = "started" if detail.get("start") else f"step {detail.get('step', '?')}"
    return (
        f"{key} {what}: {spent:,}/{budget:,} env steps ({100 * spent / max(budget, 1):.1f}%), "
        f"{detail.get('units', 0)} units of work done"
    )


def _resumed(kw: dict, exc, attempt: int, handle) -> dict:
    """A job whose machine was lost under it (its Ray node died), to run again: from its last
    checkpoint (``resume``, never ``restart`` again), said in one warning line."""

    job = kw["job"]
    handle(
        "warning",
        job.key,
        f"{lost_reason(exc)}; running it again from its last checkpoint on another "
        f"node (retry {attempt} of {RAY_RETRIES})",
    )
    return {**kw, "job": replace(job, resume=True, restart=False)}


def _run_job_task(job, sink, shared=None) -> Outcome:
    if shared is not None:
        try:
            check_shared_results(job, shared)
        except UserError as exc:
            return Outcome(job.key, Status.ERROR, str(job.path), message=str(exc))
    return run_job(job, reporters=[Progress(sink)])


SHARED_MARKER = ".cuco-bench-head"


def mark_shared_results(jobs) -> str:
    """Write a marker with a fresh token into each results directory of ``jobs`` (on the head); returns
    the token, which :func:`check_shared_results` looks for where the job runs."""

    token = uuid.uuid4().hex
    for results in {Path(j.results) for j in jobs}:
        atomic_write_json(results / SHARED_MARKER, {"token": token, "host": os.uname().nodename})
    return token


def check_shared_results(job: Job, token: str) -> None:
    """``UserError`` unless this node sees the head's marker in the job's results directory: a Ray
    node that does not share the file system would write the run where the user never sees it."""

    marker = Path(job.results) / SHARED_MARKER
    try:
        ok = json.loads(marker.read_text()).get("token") == token
    except (OSError, ValueError, AttributeError):
        ok = False
    if not ok:
        raise UserError(
            f"the results directory {job.results!r} is not shared with the Ray node "
            f"{os.uname().nodename!r} that runs {job.key}: with --executor ray, --results must be "
            "a shared file system mounted at the same path on every node (e.g. NFS)"
        )


def default_workers(jobs: int) -> int:
    return max(1, (os.cpu_count() or 1) // max(jobs, 1))
