"""The runner: (task, algorithm, seed) jobs in parallel, each resumable, each audited against its budget.

``cuco-bench run --algo ga --task lifter --seeds 0-6 --scale small --jobs 2`` plans one job per
seed, skips finished runs, and runs the rest in worker processes (or as Ray tasks with
``--executor ray``), showing a progress bar per job and one overall. A job logs a progress row after
every algorithm step, checkpoints now and then, and at the end tests the best body and controller on
5 deterministic episodes. ``--resume`` continues killed runs from their last intact checkpoint of their
own (a checkpoint carries its run's identity); ``--restart`` starts unfinished runs over on purpose.
"""

from __future__ import annotations

import copy
import math
import os
import re
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import provenance
from .algorithm import Context, algorithm_id
from .errors import UserError
from .executors import Stopped, holding_stops, make_executor
from .registry import algorithm_name, resolve_algorithm, resolve_task, task_name
from .scales import check_scale
from .settings import same_record, split_overrides
from .store import (
    CONFIG_FORMAT,
    SUMMARY_FORMAT,
    LockedError,
    RunDir,
    atomic_write_bytes,
    atomic_write_json,
    read_json,
    run_dir,
    run_identity,
)

TEST_EPISODES = 5
# with --no-progress, a job prints a line of progress after a unit of its work (a robot trained, an
# iteration) at most this often (seconds): what shows a long wait is moving, without a flood of lines
PROGRESS_LINE_INTERVAL_S = 30.0
# a run whose budget covers less than this share of one step's units (a generation's robots) is refused
MIN_STEP_SHARE = 0.5


@dataclass
class Job:
    task: str
    algo: str
    seed: int
    scale: str = "small"
    results: str = "results"
    overrides: dict = field(default_factory=dict)
    resume: bool = False
    workers: int = 1  # processes for the population's controller trainings
    checkpoint_interval: float = 30.0  # seconds between checkpoints (0: after every step)
    executor: str = "local"
    log: str = ""  # a file to append one line of progress per step to ("": none)
    device: str = "cpu"  # where the networks learn: auto, cpu, cuda (see cuco_bench.rl.device)
    stop_after: int = 0  # pause the run (checkpointed, unfinished) once it has done this many steps
    restart: bool = False  # start an unfinished run over from step 0, deleting its progress and checkpoints
    tensorboard: bool = True  # keep a TensorBoard event file in the run directory (if tensorboard is installed)
    drop_checkpoints: bool = False  # delete the checkpoints once the run has finished (a run committed to a repository)

    @property
    def key(self) -> str:
        return f"{self.task}/{self.algo}/seed-{self.seed}"

    @property
    def path(self) -> Path:
        return run_dir(Path(self.results), self.scale, self.task, self.algo, self.seed)


MAX_SEEDS = 1000  # seeds one command plans at most (each one a run per task and algorithm)


def parse_seeds(text: str) -> list[int]:
    """``"0-6"``, ``"3"``, ``"0,2,5"`` or ``"0-2,7"`` -> a sorted list of distinct seeds; more than
    :data:`MAX_SEEDS` of them is a one-line ``UserError`` (a larger study splits its seeds over commands)."""
    ranges = []
    for part in str(text).split(","):
        part = part.strip()
        m = re.fullmatch(r"(\d+)(?:-(\d+))?", part)
        if not m:
            raise UserError(f"bad --seeds {text!r}: use a seed (3), a range (0-6) or a list (0,2,5)")
        a, b = int(m.group(1)), int(m.group(2) or m.group(1))
        if b < a:
            raise UserError(f"bad --seeds {text!r}: the range {part} runs backwards")
        ranges.append((a, b))
    total, end = 0, -1  # distinct seeds: the ranges merged
    for a, b in sorted(ranges):
        total += max(b - max(a, end + 1) + 1, 0)
        end = max(end, b)
    if total > MAX_SEEDS:
        raise UserError(
            f"--seeds {text!r} asks for {total:,} seeds; one command runs at most {MAX_SEEDS:,} "
            f"(e.g. --seeds 0-{MAX_SEEDS - 1}, then --seeds {MAX_SEEDS}-{2 * MAX_SEEDS - 1})"
        )
    return sorted({s for a, b in ranges for s in range(a, b + 1)})


def plan_jobs(
    algos,
    tasks,
    seeds,
    scale,
    results,
    overrides=None,
    resume=False,
    workers=1,
    checkpoint_interval=30.0,
    executor="local",
    log="",
    device="cpu",
    stop_after=0,
    restart=False,
    tensorboard=True,
    drop_checkpoints=False,
) -> list[Job]:
    """Jobs for every (task, algorithm, seed), validating every name and setting before anything runs.

    Seed-major order: every (task, algorithm) cell gets its first seed before any gets its second, so
    a table drawn while a long batch runs has all its cells at the same number of seeds."""
    check_scale(scale)
    algos, tasks = [a for a in algos if str(a).strip()], [t for t in tasks if str(t).strip()]
    if not algos:
        raise UserError("no algorithm given (--algo); see 'cuco-bench algorithms'")
    if not tasks:
        raise UserError("no task given (--task); see 'cuco-bench tasks'")
    if not seeds:
        raise UserError("no seed given (--seeds)")
    if int(workers) < 1:
        raise UserError(f"--workers must be at least 1, got {workers}")
    from .rl.device import resolve_device

    device = str(resolve_device(device))  # "auto" decided here, once for every job; a bad name refused
    ci = float(checkpoint_interval)
    if not (ci >= 0 and ci != float("inf")):  # also rejects NaN
        raise UserError(f"--checkpoint-interval must be a number of seconds >= 0, got {checkpoint_interval}")
    if resume and restart:
        raise UserError("give --resume (continue unfinished runs) or --restart (start them over), not both")
    if int(stop_after) < 0:
        raise UserError(f"--stop-after must be a number of steps >= 0 (0: run to the end), got {stop_after}")
    if log:  # a log that cannot be a file is refused now, not when the first job has started
        from .sim.render import check_output_file

        check_output_file(log, "--log")
    # every name once, as the registry spells it: the job's, its config.json's and its run directory's
    algo_names = list(dict.fromkeys(algorithm_name(a) for a in algos))  # GA,ga: once
    names = list(dict.fromkeys(task_name(t) for t in tasks))  # walker,Walker-v0: once
    for t in names:  # a task whose map is not installed: refused now, naming the task
        try:
            resolve_task(t).world_map()
        except ValueError as exc:
            raise UserError(f"task {t!r}: {exc}") from None
    # --set KEY=VALUE for every algorithm, --set ALGO.KEY=VALUE for one (raises on a bad one)
    per_algo = split_overrides({a: resolve_algorithm(a) for a in algo_names}, overrides or {}, scale)
    for a in algo_names:  # settings whose one unit or step the budget cannot hold: refused before anything runs
        cls = resolve_algorithm(a)
        cfg = cls.Config.preset(scale).with_overrides(per_algo[a])
        for name in names:
            check_work_fits(cls, resolve_task(name), scale, cfg, per_algo[a])
    jobs = [
        Job(
            t,
            a,
            int(seed),
            scale,
            str(results),
            per_algo[a],
            resume,
            workers,
            ci,
            executor,
            str(log or ""),
            device,
            int(stop_after),
            bool(restart),
            bool(tensorboard),
            bool(drop_checkpoints),
        )
        for seed in seeds
        for t in names
        for a in algo_names
    ]
    for job in jobs:  # a run directory holding other settings is refused before anything runs
        try:
            check_run_dir(job, job_config(job))
        except OSError as exc:  # a name too long, no permission, ...: the run directory cannot be used
            raise UserError(
                f"--results {str(results)!r} cannot hold run {job.key}: {exc.strerror or exc} ({str(job.path)!r})"
            ) from None
    return jobs


def check_work_fits(cls, task, scale: str, config, overrides: dict) -> None:
    """``UserError`` if the algorithm's declared unit of work (``Algorithm.work_unit``) is larger than the
    run's whole budget, or if the budget covers less than :data:`MIN_STEP_SHARE` of one step's units (a
    generation whose robots it cannot train): such a run would overshoot its budget many times over, or
    end without one step of the algorithm, after hours."""
    unit = cls.work_unit(task, scale, config)
    if unit is None or unit.steps <= 0:
        return
    budget = job_budget(cls, task, scale, config)
    where = f"{algorithm_id(cls)} on {task_name(task)} at scale {scale!r}"
    sets = f" (--set {_fmt_sets(overrides)})" if overrides else ""
    if unit.steps > budget:
        raise UserError(
            f"{where}: one {unit.unit} takes up to {unit.steps:,} env steps, {unit.steps / budget:,.0f}x "
            f"the run's whole budget of {budget:,}{sets}; give settings with a smaller {unit.unit}, "
            "or a larger --scale"
        )
    fit = math.ceil(budget / unit.steps)
    if fit < MIN_STEP_SHARE * unit.per_step:
        raise UserError(
            f"{where}: one {unit.step} is {unit.per_step:,} x one {unit.unit} of up to {unit.steps:,} "
            f"env steps, and the run's whole budget of {budget:,} covers {fit:,} of them, less than half "
            f"a {unit.step}{sets}; give settings with a smaller {unit.step}, or a larger --scale"
        )


def job_budget(cls, task, scale: str, config) -> int:
    """A run's budget of env steps: the algorithm's (``Algorithm.budget``: the scale's, unless the
    published method spends another)."""
    return cls.budget(task, scale, config)


def job_config(job: Job) -> dict:
    """What a job runs, as its config.json records it (raises UserError on a bad setting)."""
    cls = resolve_algorithm(job.algo)
    task = resolve_task(job.task)
    preset = cls.Config.preset(job.scale)
    cfg = preset.with_overrides(job.overrides)
    settings = _plain(cfg.to_dict())
    recorded = _recorded_settings(job)
    if recorded is not None and recorded != settings and same_record(recorded, settings, _plain(preset.to_dict())):
        settings = recorded  # a run recorded before settings were added (at their presets): its record stands
    return {
        "format": CONFIG_FORMAT,
        "task": job.task,
        "task_id": f"cuco_bench/{task.world}",
        "algo": job.algo,
        "seed": job.seed,
        "scale": job.scale,
        "budget": job_budget(cls, task, job.scale, cfg),
        "algo_config": settings,
        "test_episodes": TEST_EPISODES,
    }


def _recorded_settings(job: Job):
    """The ``algo_config`` of the job's config.json, if it has a readable one (check_run_dir reports a
    damaged one)."""
    import json

    try:
        recorded = json.loads((job.path / "config.json").read_text()).get("algo_config")
    except (OSError, ValueError, AttributeError):
        return None
    return recorded if isinstance(recorded, dict) else None


def check_run_dir(job: Job, config: dict) -> str:
    """What to do with the job's run directory: "new" (absent, or started but with no step done: it may
    be replaced; or, with ``job.restart``, unfinished: it is started over), "finished" (skip it), or
    "resume"; UserError when it holds a run of other settings, an unfinished run without ``--resume``,
    damaged files, or progress and checkpoints without the config.json that says whose they are."""
    rd = RunDir(job.path)
    if not rd.config_path.exists():
        left = [
            name
            for name, there in (
                ("progress.csv", rd.progress_path.exists()),
                ("summary.json", rd.summary_path.exists()),
                ("checkpoints", bool(rd.checkpoints())),
            )
            if there
        ]
        if left and not job.restart:
            raise UserError(
                f"run {rd.path} holds {' and '.join(left)} but no config.json, so which run they "
                "belong to is unknown: restore its config.json (e.g. from git) to resume it, or "
                f"start it over with --restart (which deletes {'them' if len(left) > 1 else 'it'})"
            )
        return "new"
    try:
        old = read_json(rd.config_path, "run config", reads=CONFIG_FORMAT)
    except ValueError as exc:
        raise UserError(
            f"{exc}; restore it (e.g. from git), or delete the run directory {rd.path} to start it again"
        ) from None
    if rd.summary_path.exists():
        try:
            read_json(rd.summary_path, "run summary", reads=SUMMARY_FORMAT)
        except ValueError as exc:
            raise UserError(f"{exc}; restore it (e.g. from git), or delete it to resume the run") from None
    started = bool(rd.read_progress()) or bool(rd.checkpoints()) or rd.summary_path.exists()
    if not started:
        return "new"
    if job.restart and not rd.is_finished():
        return "new"
    differs = [k for k in ("algo_config", "budget") if old.get(k) != config[k]]
    if differs:
        a, b = old.get("algo_config"), config["algo_config"]
        a = a if isinstance(a, dict) else {}
        preset = _plain(resolve_algorithm(job.algo).Config.preset(job.scale).to_dict())
        keys = (
            [
                k
                for k in sorted(set(a) | set(b))
                if a.get(k) != b.get(k)  # (a setting added since, at its
                and not (a and k not in a and b.get(k) == preset.get(k))
            ]
            if "algo_config" in differs
            else []
        )  # preset, is no difference)
        what = (
            ", ".join(f"{k}={a.get(k)!r} there, {b.get(k)!r} now" for k in keys)
            or f"budget {old.get('budget')} there, {config['budget']} now"
        )
        raise UserError(
            f"run {rd.path} was {'finished' if rd.is_finished() else 'started'} with other settings "
            f"({what}); use the same --scale and --set, another --results, or delete that directory"
        )
    if rd.is_finished():
        return "finished"
    if not job.resume:
        raise UserError(
            f"run {rd.path} exists but is unfinished: resume it with --resume, start it over with "
            "--restart, or delete it"
        )
    return "resume"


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


# ---------------------------------------------------------------------------------------- reporters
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


# ---------------------------------------------------------------------------------------- one job
def test_controller(task, body, controller, episodes: int = TEST_EPISODES) -> list[float]:
    """Returns of deterministic test episodes of ``controller`` on ``body`` (not counted in any budget)."""
    from .envs import play_episode

    return [play_episode(task, body, controller)[0] for _ in range(episodes)]


class JobRun:
    """One job's run: :meth:`open` (settings, lock, algorithm, resume), :meth:`loop` (steps until the
    budget is spent), :meth:`finish` (the test of the best body and controller, summary.json),
    :meth:`close` (workers and lock released)."""

    def __init__(self, job: Job, reporters=()):
        self.job, self.rd = job, RunDir(job.path)
        self.reporters = list(reporters)
        self.executor, self.locked = None, False
        self.rows, self.step, self.resumed_at = [], 0, None
        self.running = 0  # the step under way (or the last one, between two)
        self.started = None  # perf_counter at the run's start (after open)
        self.threads = None  # torch's threads before the job, restored by close

    def emit(self, hook: str, *args) -> None:
        for r in self.reporters:
            getattr(r, hook)(self, *args)

    def wall_time(self) -> float:
        return time.perf_counter() - self.started

    @property
    def done(self) -> bool:
        return self.ctx.exhausted or self.algo.finished

    @property
    def paused(self) -> bool:
        """The run reached the job's ``stop_after`` step before its end: it stops there, unfinished."""
        return bool(self.job.stop_after) and self.step >= self.job.stop_after and not self.done

    def checkpoint(self) -> dict:
        """What a checkpoint after the current step holds."""
        return {
            "algo": self.algo.state_dict(),
            **self.ctx.ledger.state_dict(),
            "step": self.step,
            "wall_time": self.wall_time(),
            "n_rows": len(self.rows),
        }

    def step_start(self) -> dict | None:
        """What a checkpoint inside the step about to run holds besides the step's finished map jobs: the
        state it starts from (None: the algorithm is checkpointed between steps only)."""
        if not self.algo.partial_steps:
            return None
        return {
            "algo": copy.deepcopy(self.algo.state_dict()),
            **self.ctx.ledger.state_dict(),
            "step": self.step,
            "n_rows": len(self.rows),
        }

    def mid_step(self, at_start: dict) -> dict:
        """A checkpoint inside the running step: :meth:`step_start`'s, with the map jobs finished so far."""
        return {**at_start, "wall_time": self.wall_time(), "partial": self.ctx.replay.partial_state()}

    def between_chunks(self, fn) -> None:
        """Call ``fn()`` between two chunks of jobs of the step's map calls (a mid-step checkpoint)."""
        self.ctx.workers.on_chunk = fn

    # ---- open
    def open(self, state: str, config: dict) -> None:
        """Lock the run directory, build the algorithm, and restore the latest checkpoint (``state``
        "resume") or start afresh ("new")."""
        import torch

        job, rd = self.job, self.rd
        rd.lock()
        self.locked = True
        # One torch thread, wherever the job runs (inline for --jobs 1, in a pool worker otherwise, on
        # any number of cores): a product's sums split over threads come out in a different order, and
        # one such difference changes every later update. Parallelism is across jobs and --workers.
        self.threads = torch.get_num_threads()
        torch.set_num_threads(1)
        self.cls, self.task = resolve_algorithm(job.algo), resolve_task(job.task)
        cfg = self.cls.Config.preset(job.scale).with_overrides(job.overrides)
        self.budget = config["budget"]
        self.run_id = run_identity(config)  # what its checkpoints carry, and what it resumes from
        # the population's trainings: in this process, or over the job's workers (processes or Ray tasks)
        self.executor = make_executor(job.executor if job.workers > 1 else "local", job.workers)
        self.ctx = Context(self.task, self.budget, job.scale, mapper=self.executor, device=job.device)
        self.ctx.workers.chunk = max(1, int(job.workers))
        self.algo = self.cls(self.task, cfg, job.seed, self.ctx)  # before any file is written
        if state == "new":  # (a run started over with --restart: what it had done goes)
            for stale in (rd.progress_path, rd.summary_path):
                stale.unlink(missing_ok=True)
            rd.clear_checkpoints()
            atomic_write_json(rd.config_path, config)
        wall0 = 0.0
        if state == "resume":
            payload = rd.load_latest_checkpoint(
                warn=lambda m: self.emit("warning", m), run_id=self.run_id, required=True
            )
            if payload is not None:
                self.algo.load_state_dict(payload["algo"])
                self.ctx.ledger.load_state_dict(payload)
                self.ctx.replay.resume(payload.get("partial") or {})
                self.step, wall0 = payload["step"], payload["wall_time"]
                self.rows = self._rows_of(payload)
                self.resumed_at = self.step
        self.started = time.perf_counter() - wall0
        self.ctx.ledger.on_unit = lambda: self.emit("unit", self.unit_info())
        self.emit(
            "start",
            {
                "job": job.key,
                "scale": job.scale,
                "budget": self.budget,
                "spent": self.ctx.spent,
                "units": self.ctx.ledger.units,
                "resumed_at": self.resumed_at,
                "kept": self.ctx.replay.kept,
            },
        )
        moved = provenance.record(rd.path, self.step, "start" if self.resumed_at is None else "resume")
        if moved:
            self.emit("warning", moved)

    def unit_info(self) -> dict:
        """What the ``unit`` hook of the reporters gets (see :meth:`Reporter.unit`)."""
        return {"step": self.running, "units": self.ctx.ledger.units, "spent": self.ctx.spent, "budget": self.budget}

    def _rows_of(self, payload) -> list:
        rows = self.rd.read_progress()[: payload["n_rows"]]
        found = [int(float(r.get("step") or 0)) for r in rows]
        if found != list(range(1, payload["n_rows"] + 1)):
            raise UserError(
                f"{self.rd.progress_path} does not match the checkpoint of step {payload['step']}: the checkpoint "
                f"needs rows for steps 1-{payload['n_rows']}, the file has {len(found)} row(s)"
                f"{' (steps ' + _ranges(found) + ')' if found else ''}; restore the file (e.g. from git) "
                f"or delete {self.rd.path} to start the run again"
            )
        return rows

    # ---- loop
    def loop(self) -> None:
        ctx, algo, ledger = self.ctx, self.algo, self.ctx.ledger
        idle = 0  # steps in a row that spent no env step: a run that can never finish
        while not self.done and not self.paused:
            s0, u0 = ledger.spent, ledger.units
            ctx.replay.begin_step()
            self.running = self.step + 1
            self.emit("before_step")
            rec = algo.step()
            ctx.replay.end_step()
            self.step += 1
            idle = idle + 1 if ctx.spent == s0 else 0
            if ledger.units == u0 and ledger.spent > s0:  # a step of its own envs (an iteration) is one unit
                ledger.unit_done(ledger.spent - s0)
            wall = time.perf_counter() - self.started
            # the step's rate over its whole wall time: a step resumed from a checkpoint inside it
            # began before the resumption (the checkpoint's wall time holds its earlier part)
            step_wall = wall - (float(self.rows[-1]["wall_time"]) if self.rows else 0.0)
            row = {
                "step": self.step,
                "env_steps": ctx.spent,
                "wall_time": round(wall, 3),
                "steps_per_s": (ctx.spent - s0) / max(step_wall, 1e-9),
                "units": ledger.units,
            }
            row.update({k: v for k, v in rec.items() if k not in row})
            self.rows.append(row)
            self.emit("step", row)
            if idle >= MAX_IDLE_STEPS:
                raise UserError(
                    f"{idle} steps in a row spent no env step, so the budget can never "
                    f"be spent; check the settings (--set {_fmt_sets(self.job.overrides) or '...'})"
                )

    # ---- finish
    def finish(self) -> dict:
        from .bodies import save_body

        job, rd, ctx = self.job, self.rd, self.ctx
        body, controller = self.algo.best()
        if body is None:  # no valid body found: every test episode ends at once with reward 0
            returns = [0.0] * TEST_EPISODES
        else:
            returns = test_controller(self.task, body, controller)
            save_body(body, rd.path / "best_body.json")
            controller.save(rd.path / "best_controller.pt")
        summary = {
            "format": SUMMARY_FORMAT,
            "status": "finished",
            "task": job.task,
            "algo": job.algo,
            "seed": job.seed,
            "scale": job.scale,
            "final_score": float(np.mean(returns)),
            "test_returns": returns,
            "best_train_score": _number(self.rows[-1].get("best_score")) if self.rows else None,
            "env_steps": ctx.spent,
            "budget": self.budget,
            "overshoot": max(ctx.spent - self.budget, 0),
            "units": ctx.ledger.units,
            "largest_unit": ctx.ledger.largest_unit,
            "steps": self.step,
            "wall_time": self.wall_time(),
            "best_body": None if body is None else np.asarray(body).tolist(),
        }
        summary.update(self.algo.summary())  # what an algorithm keeps beside its final score
        atomic_write_json(rd.summary_path, summary)
        if job.drop_checkpoints:  # after the summary: a run killed before it resumes from them
            drop_checkpoints(rd, lambda m: self.emit("warning", m))
        self.emit("finish", summary)
        return summary

    # ---- close
    def close(self, stopped: bool = False) -> None:
        if self.executor is not None:
            self.executor.stop() if stopped else self.executor.close()
            self.executor = None
        if self.locked:
            self.rd.unlock()
            self.locked = False
        if self.threads is not None:
            import torch

            torch.set_num_threads(self.threads)
            self.threads = None


def drop_checkpoints(rd: RunDir, warn) -> None:
    """``--drop-checkpoints``: a finished run's checkpoints go (its config, progress rows, summary, best
    body and controller stay), as for runs committed to a repository (the campaign); one that cannot be
    deleted is a warning, not a failed run."""
    try:
        rd.clear_checkpoints()
    except OSError as exc:
        warn(f"the finished run's checkpoints in {rd.ckpt_dir} could not be deleted: {exc}")


def run_job(job: Job, reporters=None) -> dict:
    """Run (or resume, or skip) one job; returns its outcome. ``reporters``: observers of the run besides
    its progress rows, log file and checkpoints (default: warnings printed)."""
    rd = RunDir(job.path)
    try:
        config = job_config(job)
        state = check_run_dir(job, config)
    except UserError as exc:
        return {"job": job.key, "status": "error", "message": str(exc), "run_dir": str(rd.path)}
    if state == "finished":
        if job.drop_checkpoints and rd.checkpoints():  # a run stopped between its summary and their removal
            drop_checkpoints(rd, lambda m: print(f"warning: {job.key}: {m}"))
        return {"job": job.key, "status": "skipped (finished)", "run_dir": str(rd.path)}
    extra = [PrintWarnings()] if reporters is None else list(reporters)
    from . import tensorboard as tb

    events = [tb.TensorBoardEvents()] if job.tensorboard and tb.available() else []
    run = JobRun(
        job,
        [
            ProgressRows(),
            *events,
            *([LogFile(job.log)] if job.log else []),
            *extra,
            Checkpoints(job.checkpoint_interval),
        ],
    )
    try:
        run.open(state, config)
        run.loop()
        if run.paused:  # --stop-after: saved where it stands, resumed by a later --resume without it
            run.emit("stop")
            return {"job": job.key, "status": f"paused at step {run.step}", "run_dir": str(rd.path)}
        summary = run.finish()
        return {"job": job.key, "status": "finished", "final_score": summary["final_score"], "run_dir": str(rd.path)}
    except LockedError as exc:
        return {"job": job.key, "status": "locked", "message": str(exc), "run_dir": str(rd.path)}
    except UserError as exc:  # the user's mistake: one line
        return {"job": job.key, "status": "error", "message": str(exc), "run_dir": str(rd.path)}
    except Exception as exc:  # a bug (cuco-bench's or a plugin's): the other jobs go on, the traceback is kept
        tb = traceback.format_exc()
        where = f"traceback in {rd.path / 'error.txt'}"
        try:
            atomic_write_bytes(rd.path / "error.txt", tb.encode())
        except OSError as write_exc:  # (a full disk: the job's own error comes first)
            where = f"its traceback could not be written: {write_exc}"
        return {
            "job": job.key,
            "status": "failed",
            "message": f"{exc.__class__.__name__}: {exc} ({where})",
            "run_dir": str(rd.path),
            "traceback": tb,
        }
    except (Stopped, KeyboardInterrupt):  # Ctrl-C, SIGTERM: save what is unsaved, stop the workers at once
        try:
            if run.started is not None:
                with holding_stops():  # the stopping parent's own SIGTERM to its workers follows at once
                    run.emit("stop")
        finally:
            run.close(stopped=True)
        raise
    except BaseException:
        run.close(stopped=True)
        raise
    finally:
        run.close()


MAX_IDLE_STEPS = 20


def _number(v):
    """A progress row's value as a number (rows read back from progress.csv on resume hold strings)."""
    if isinstance(v, str):
        try:
            return float(v) if v.strip() else None
        except ValueError:
            return v
    return v


def _fmt_sets(overrides: dict) -> str:
    return " ".join(f"{k}={v}" for k, v in overrides.items())


def _ranges(steps: list[int]) -> str:
    """[1, 2, 3, 5, 6] -> "1-3, 5-6"."""
    out, start = [], None
    for i, s in enumerate(steps):
        if start is None:
            start = s
        if i + 1 == len(steps) or steps[i + 1] != s + 1:
            out.append(f"{start}-{s}" if s != start else f"{s}")
            start = None
    return ", ".join(out)


def _plain(d):
    import json

    return json.loads(json.dumps(d))


# ---------------------------------------------------------------------------------------- many jobs
def run_jobs(jobs: list[Job], n_parallel: int = 1, executor: str = "local", progress: bool = True) -> list[dict]:
    """Run jobs, ``n_parallel`` at a time (``executor`` "local": in this process or a process pool;
    "ray": Ray tasks), with progress bars; returns each job's outcome in order.

    With Ray each job writes its run directory on the node that runs it, so ``--results`` must be
    storage that every node sees at the same path (a shared file system): each job checks that it
    sees a marker the head wrote there, and fails with a clear message if not."""
    from tqdm import tqdm

    todo = [j for j in jobs if not RunDir(j.path).is_finished()]  # (plan_jobs checked their settings)
    outcomes = {
        j.key: {"job": j.key, "status": "skipped (finished)", "run_dir": str(j.path)} for j in jobs if j not in todo
    }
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
            on_error=lambda i, exc: {
                "job": todo[i].key,
                "status": "failed",
                "message": f"{exc.__class__.__name__}: {exc}",
                "run_dir": str(todo[i].path),
            },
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
        from tqdm import tqdm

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
    from dataclasses import replace

    from .executors import RAY_RETRIES, lost_reason

    job = kw["job"]
    handle(
        "warning",
        job.key,
        f"{lost_reason(exc)}; running it again from its last checkpoint on another "
        f"node (retry {attempt} of {RAY_RETRIES})",
    )
    return {**kw, "job": replace(job, resume=True, restart=False)}


def _run_job_task(job, sink, shared=None):
    if shared is not None:
        try:
            check_shared_results(job, shared)
        except UserError as exc:
            return {"job": job.key, "status": "error", "message": str(exc), "run_dir": str(job.path)}
    return run_job(job, reporters=[Progress(sink)])


SHARED_MARKER = ".cuco-bench-head"


def mark_shared_results(jobs) -> str:
    """Write a marker with a fresh token into each results directory of ``jobs`` (on the head); returns
    the token, which :func:`check_shared_results` looks for where the job runs."""
    import uuid

    token = uuid.uuid4().hex
    for results in {Path(j.results) for j in jobs}:
        atomic_write_json(results / SHARED_MARKER, {"token": token, "host": os.uname().nodename})
    return token


def check_shared_results(job: Job, token: str) -> None:
    """``UserError`` unless this node sees the head's marker in the job's results directory: a Ray
    node that does not share the file system would write the run where the user never sees it."""
    import json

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


__all__ = ["Job", "JobRun", "Reporter", "parse_seeds", "plan_jobs", "run_job", "run_jobs", "test_controller"]
