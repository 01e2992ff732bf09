"""Planning jobs: the run options, the (task, algorithm, seed) jobs a command asks for, each checked before
anything runs (names, settings, budgets, the run directory it would use)."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, fields, replace
from pathlib import Path

from .algorithm import algorithm_id
from .atomic import check_output_file
from .errors import UserError
from .registry import algorithm_name, expand_tasks, resolve_algorithm, resolve_task, task_name
from .rl.device import resolve_device
from .scales import check_scale
from .settings import split_overrides
from .store import CONFIG_FORMAT, SUMMARY_FORMAT, RunDir, read_json, run_dir

TEST_EPISODES = 5


# a run whose budget covers less than this share of one step's units (a generation's robots) is refused
MIN_STEP_SHARE = 0.5


@dataclass(kw_only=True)
class RunOptions:
    """How a command runs its jobs: every option of ``cuco-bench run`` but which runs (tasks, algorithms,
    seeds). The CLI makes one; :func:`plan_jobs` checks it and gives each job a copy."""

    scale: str = "small"
    results: str = "results"
    overrides: dict = field(default_factory=dict)  # --set KEY=VALUE (ALGO.KEY=VALUE for one algorithm)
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

    def options(self) -> dict:
        """The options alone, as keywords of :class:`RunOptions` (a :class:`Job`'s, without its run)."""
        return {f.name: getattr(self, f.name) for f in fields(RunOptions)}


@dataclass
class Job(RunOptions):
    """One run, (task, algorithm, seed), with its options; its ``overrides`` are its algorithm's own."""

    task: str
    algo: str
    seed: int

    @property
    def key(self) -> str:
        return f"{self.task}/{self.algo}/seed-{self.seed}"

    @property
    def path(self) -> Path:
        return run_dir(Path(self.results), self.scale, self.task, self.algo, self.seed)


def plan_jobs(algos, tasks, seeds, options: RunOptions) -> list[Job]:
    """Jobs for every (task, algorithm, seed), validating every name and setting before anything runs.

    Seed-major order: every (task, algorithm) cell gets its first seed before any gets its second, so
    a table drawn while a long batch runs has all its cells at the same number of seeds."""
    o = options
    check_scale(o.scale)
    algos, tasks = [a for a in algos if str(a).strip()], [t for t in tasks if str(t).strip()]
    if not algos:
        raise UserError("no algorithm given (--algo); see 'cuco-bench algorithms'")
    if not tasks:
        raise UserError("no task given (--task); see 'cuco-bench tasks'")
    if not seeds:
        raise UserError("no seed given (--seeds)")
    if int(o.workers) < 1:
        raise UserError(f"--workers must be at least 1, got {o.workers}")
    ci = float(o.checkpoint_interval)
    if not (ci >= 0 and ci != float("inf")):  # also rejects NaN
        raise UserError(f"--checkpoint-interval must be a number of seconds >= 0, got {o.checkpoint_interval}")
    if o.resume and o.restart:
        raise UserError("give --resume (continue unfinished runs) or --restart (start them over), not both")
    if int(o.stop_after) < 0:
        raise UserError(f"--stop-after must be a number of steps >= 0 (0: run to the end), got {o.stop_after}")
    if o.log:  # a log that cannot be a file is refused now, not when the first job has started
        check_output_file(o.log, "--log")
    o = replace(
        o,
        results=str(o.results),
        device=str(resolve_device(o.device)),  # "auto" decided here, once for every job; a bad name refused
        checkpoint_interval=ci,
        log=str(o.log or ""),
        stop_after=int(o.stop_after),
        workers=int(o.workers),
        resume=bool(o.resume),
        restart=bool(o.restart),
        tensorboard=bool(o.tensorboard),
        drop_checkpoints=bool(o.drop_checkpoints),
    )
    # every name once, as the registry spells it: the job's, its config.json's and its run directory's
    algo_names = list(dict.fromkeys(algorithm_name(a) for a in algos))  # GA,ga: once
    names = list(dict.fromkeys(task_name(t) for t in expand_tasks(tasks)))  # walker,Walker-v0: once
    for t in names:  # a task whose map is not installed: refused now, naming the task
        try:
            resolve_task(t).world_map()
        except ValueError as exc:
            raise UserError(f"task {t!r}: {exc}") from None
    # --set KEY=VALUE for every algorithm, --set ALGO.KEY=VALUE for one (raises on a bad one)
    per_algo = split_overrides({a: resolve_algorithm(a) for a in algo_names}, o.overrides or {}, o.scale)
    for a in algo_names:  # settings whose one unit or step the budget cannot hold: refused before anything runs
        cls = resolve_algorithm(a)
        cfg = cls.Config.preset(o.scale).with_overrides(per_algo[a])
        for name in names:
            check_work_fits(cls, resolve_task(name), o.scale, cfg, per_algo[a])
    jobs = [
        Job(t, a, int(seed), **{**o.options(), "overrides": per_algo[a]})
        for seed in seeds
        for t in names
        for a in algo_names
    ]
    for job in jobs:  # a run directory holding other settings is refused before anything runs
        try:
            check_run_dir(job, job_config(job))
        except OSError as exc:  # a name too long, no permission, ...: the run directory cannot be used
            raise UserError(
                f"--results {o.results!r} cannot hold run {job.key}: {exc.strerror or exc} ({str(job.path)!r})"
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
    sets = f" (--set {format_sets(overrides)})" if overrides else ""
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
        keys = [k for k in sorted(set(a) | set(b)) if a.get(k) != b.get(k)] if "algo_config" in differs else []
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


def format_sets(overrides: dict) -> str:
    return " ".join(f"{k}={v}" for k, v in overrides.items())


def _plain(d):

    return json.loads(json.dumps(d))
