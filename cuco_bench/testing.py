"""The conformance kit: the checks a co-design algorithm or a task must pass, for a plugin's own tests.

A plugin's author calls them from a test file of five lines (docs/plugins.md, "Test it")::

    from cuco_bench.testing import check_algorithm, check_task

    def test_my_algorithm_conforms():
        check_algorithm("my-algo")          # or the class; task="walker" by default

Each check raises ``AssertionError`` (or the error the run met) saying what broke. Everything runs at
the ``smoke`` scale in a temporary folder (or ``results``), in this process; ``budget`` cuts the
run's budget of env steps further and ``overrides`` are ``--set`` settings, to keep a check fast.

- :func:`check_smoke_run`: a run spends its budget, overshoots it by at most one unit of work, writes
  its run directory (rows 1..n, a summary, the best body and controller), and its best controller
  meets the contract (a known ``obs_view``; deterministic; saved, it loads again without pickle and
  plays the same test episodes); a finished run is skipped when asked again.
- :func:`check_resume`: a run killed after its step ``k`` (checkpointed at ``k - 1``), moved elsewhere
  and resumed ends with the same progress rows and summary as the uninterrupted run (but for
  timings).
- :func:`check_mid_step_resume` (algorithms with ``partial_steps``): a run killed inside its first
  step, between two jobs of its map, resumes from the mid-step checkpoint without running the
  finished job again, and ends as the uninterrupted run.
- :func:`check_bad_settings`: an unknown setting, a value of the wrong type, one outside its
  ``LIMITS`` or not among its ``CHOICES`` is a one-line ``cuco_bench.errors.UserError`` naming the
  setting, before any file is written.
- :func:`check_task`: the task's map loads, its design space and curriculum agree, its observation and
  action sizes are what its envs return (both views, every curriculum size), gymnasium's
  ``check_env`` passes, a vector env counts its steps, and an episode ends by ``max_steps``.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import shutil
import tempfile
import typing
from pathlib import Path

import gymnasium
import numpy as np
from gymnasium.utils.env_checker import check_env

from . import jobs
from .bodies import sample_body
from .envs import OBS_VIEWS, VoxelTaskEnv, VoxelVectorEnv
from .errors import UserError
from .jobs import Job, RunOptions, plan_jobs
from .registry import algorithm_names, gym_id, register_envs, resolve_algorithm, resolve_task
from .reporters import PrintWarnings
from .rl.controller import load_any_controller
from .runner import run_job, test_controller
from .store import RunDir

TIMING = {"wall_time", "steps_per_s", "rollout_s", "update_s"}  # progress columns allowed to differ
SUMMARY_TIMING = {"wall_time"}
RUN_FILES = {
    "config.json",
    "progress.csv",
    "summary.json",
    "outcome.json",
    "best_body.json",
    "best_controller.pt",
    "checkpoints",
}


class Killed(BaseException):
    """Stands for a kill (SIGKILL): not an ``Exception``, so the runner does not catch it."""


# ---------------------------------------------------------------------------------------- helpers
def _name(cls_or_name) -> str:
    cls = resolve_algorithm(cls_or_name)
    if isinstance(cls_or_name, str):
        return cls_or_name
    for name in algorithm_names():
        if resolve_algorithm(name) is cls:
            return name
    raise AssertionError(
        f"{cls.__qualname__} is not registered: declare it under the entry point group "
        "cuco_bench.algorithms (docs/plugins.md) and install its package"
    )


@contextlib.contextmanager
def _folder(results):
    if results is not None:
        yield Path(results)
        return
    with tempfile.TemporaryDirectory(prefix="cuco-bench-check-") as tmp:
        yield Path(tmp)


@contextlib.contextmanager
def _budget(budget):
    """The runner's budget of every job set to ``budget`` env steps (None: the algorithm's own)."""

    if budget is None:
        yield
        return
    real = jobs.job_budget
    jobs.job_budget = lambda cls, task, scale, config: int(budget)
    try:
        yield
    finally:
        jobs.job_budget = real


def _job(algo, task, results, overrides, **kw):
    return Job(
        task,
        _name(algo),
        0,
        scale="smoke",
        results=str(results),
        overrides=dict(overrides or {}),
        checkpoint_interval=0,
        **kw,
    )


def rows_without_timing(rd) -> list[dict]:
    return [{k: v for k, v in r.items() if k not in TIMING} for r in rd.read_progress()]


def assert_same_run(ref_path, other_path) -> None:
    """The two finished runs' progress rows and summaries are equal but for their timings."""

    a, b = RunDir(ref_path), RunDir(other_path)
    ra, rb = rows_without_timing(a), rows_without_timing(b)
    assert rb == ra, f"progress rows differ from the uninterrupted run's:\n{ra}\n{rb}"
    sa, sb = (json.loads(rd.summary_path.read_text()) for rd in (a, b))
    sa, sb = ({k: v for k, v in s.items() if k not in SUMMARY_TIMING} for s in (sa, sb))
    assert sb == sa, f"summary differs from the uninterrupted run's: {sa} vs {sb}"


class KillAfter:
    """A reporter that kills the run once its step ``n`` has written its progress row, before the
    step is checkpointed."""

    def __init__(self, n):
        self.n = n

    def __getattr__(self, hook):  # every other hook of cuco_bench.runner.Reporter: nothing
        return lambda *a, **k: None

    def step(self, run, row, *info):
        if run.step == self.n:
            raise Killed


class _CountJobs:
    """A reporter that runs the map's jobs through a counting mapper (in this process), killing the
    run as its job number ``die`` starts."""

    def __init__(self, die=None):
        self.die, self.jobs = die, 0

    def __getattr__(self, hook):
        return lambda *a, **k: None

    def start(self, run, *info):
        def mapper(fn, jobs):
            out = []
            for kw in jobs:
                self.jobs += 1
                if self.jobs == self.die:
                    raise Killed
                out.append(fn(**kw))
            return out

        workers = getattr(run.ctx, "workers", None)  # the runner's map hands its jobs to this mapper
        if workers is not None:
            workers.mapper = mapper
        else:
            run.ctx._mapper = mapper


def _run(job, reporters=()):
    return run_job(job, reporters=[PrintWarnings(), *reporters])


# ---------------------------------------------------------------------------------------- algorithms
def check_smoke_run(cls_or_name, task: str = "walker", overrides=None, budget=None, results=None) -> dict:
    """A smoke-scale run of the algorithm on ``task`` (see the module's docstring); returns its summary."""

    with _folder(results) as folder, _budget(budget):
        job = _job(cls_or_name, task, folder, overrides)
        out = _run(job)
        assert out.status == "finished", out
        rd = RunDir(job.path)
        s = json.loads(rd.summary_path.read_text())
        files = RUN_FILES if s["best_body"] is not None else RUN_FILES - {"best_body.json", "best_controller.pt"}
        missing = files - {p.name for p in rd.path.iterdir()}
        assert not missing, f"the run directory {rd.path} lacks {sorted(missing)}"
        assert s["env_steps"] >= s["budget"], f"the run stopped at {s['env_steps']} env steps of its {s['budget']}"
        assert s["env_steps"] <= s["budget"] + s["largest_unit"], (
            f"the run overshot its budget {s['budget']} by more than one unit of work ({s['largest_unit']}): {s['env_steps']}"
        )
        assert 0 < s["largest_unit"] <= s["budget"], (
            f"a unit of work of {s['largest_unit']} env steps, budget {s['budget']}"
        )
        assert len(s["test_returns"]) == 5 and np.isfinite(s["final_score"]), s["test_returns"]
        rows = rd.read_progress()
        assert [int(r["step"]) for r in rows] == list(range(1, len(rows) + 1)), "progress rows are not steps 1..n"
        assert int(rows[-1]["env_steps"]) == s["env_steps"], "the last progress row's env_steps is not the summary's"
        if s["best_body"] is not None:
            check_controller(
                task, np.asarray(s["best_body"]), load_any_controller(rd.path / "best_controller.pt"), s["test_returns"]
            )
        assert _run(job).status == "skipped (finished)", "a finished run was not skipped"
        return s


def check_controller(task, body, controller, returns=None) -> None:
    """A controller meets the contract: a known ``obs_view``, a ``save`` method, and deterministic test
    episodes: two in a row give one return (an open-loop controller needs ``reset()``, which each
    episode calls; a second episode is where a missing one shows), the one of every episode of
    ``returns`` (the run's test, of the controller before it was saved)."""

    view = getattr(controller, "obs_view", "flat")
    assert view in OBS_VIEWS, f"obs_view {view!r} is not one of {OBS_VIEWS}"
    assert callable(getattr(controller, "save", None)), "the controller has no save(path)"
    got = test_controller(task, body, controller, episodes=2)
    assert len(set(got)) == 1, (
        f"two test episodes gave different returns {got}: not deterministic "
        "(an open-loop controller needs reset(), which each episode calls)"
    )
    if returns is not None:
        assert set(returns) == set(got), f"the loaded controller plays {got[0]}, the run's test gave {returns}"


def check_resume(
    cls_or_name, task: str = "walker", overrides=None, budget=None, results=None, kill_after: int = 2, move=None
) -> None:
    """A run killed after step ``kill_after`` (or its last step, if it has fewer), moved with
    ``move(src, dst)`` (default: a copy, then the original deleted) and resumed, ends as the
    uninterrupted one."""

    with _folder(results) as folder, _budget(budget):
        ref = _job(cls_or_name, task, folder / "ref", overrides)
        assert _run(ref).status == "finished"
        k = max(1, min(int(kill_after), len(RunDir(ref.path).read_progress())))
        here = _job(cls_or_name, task, folder / "here", overrides)
        try:
            _run(here, [KillAfter(k)])
        except Killed:
            pass
        else:
            raise AssertionError(f"the run was not killed at its step {k}")
        assert not RunDir(here.path).summary_path.exists()
        there = folder / "there"
        (move or _copy_and_delete)(folder / "here", there)
        resumed = _job(cls_or_name, task, there, overrides, resume=True)
        out = _run(resumed)
        assert out.status == "finished", out
        assert_same_run(ref.path, resumed.path)


def _copy_and_delete(src, dst):
    shutil.copytree(src, dst)
    shutil.rmtree(src)


def check_mid_step_resume(
    cls_or_name, task: str = "walker", overrides=None, budget=None, results=None, log: str = ""
) -> Path:
    """For an algorithm with ``partial_steps``: killed as its map's second job starts (the first job's
    result checkpointed), the run resumes, runs every job but that one again, and ends as the
    uninterrupted run. Its map must have at least two jobs in its first step. Returns the resumed
    run's directory (``log``: the log file its two parts append to, as ``--log``)."""

    assert resolve_algorithm(cls_or_name).partial_steps, "the algorithm has no partial_steps"
    with _folder(results) as folder, _budget(budget):
        ref = _job(cls_or_name, task, folder / "ref", overrides)
        counted = _CountJobs()
        assert _run(ref, [counted]).status == "finished"
        here = _job(cls_or_name, task, folder / "here", overrides, log=str(log or ""))
        try:
            _run(here, [_CountJobs(die=2)])
        except Killed:
            pass
        else:
            raise AssertionError("the run's map never started a second job")
        payload = RunDir(here.path).load_latest_checkpoint()
        assert payload is not None and payload["step"] == 0, "no checkpoint inside the first step"
        assert [len(done) for _, done in payload["partial"]["maps"]] == [1], payload["partial"]
        again = _CountJobs()
        out = _run(_job(cls_or_name, task, folder / "here", overrides, resume=True, log=str(log or "")), [again])
        assert out.status == "finished", out
        assert again.jobs == counted.jobs - 1, (
            f"the resumed run ran {again.jobs} jobs, the uninterrupted one {counted.jobs}: the finished job ran again"
        )
        assert_same_run(ref.path, here.path)
        return here.path


def bad_settings(cls_or_name) -> list[tuple[str, str, str]]:
    """(setting, bad value, what the error must say) for each setting of the algorithm's config."""

    cfg_cls = resolve_algorithm(cls_or_name).Config
    limits, choices = {}, {}
    for c in reversed(cfg_cls.__mro__):
        limits.update(c.__dict__.get("LIMITS", {}))
        choices.update(c.__dict__.get("CHOICES", {}))
    hints = typing.get_type_hints(cfg_cls)
    out = [("no_such_setting", "1", "has no setting 'no_such_setting'")]
    for f in dataclasses.fields(cfg_cls):
        typ = hints.get(f.name)
        if typ in (int, float):
            out.append((f.name, "not-a-number", f"setting {f.name!r} needs a value of type {typ.__name__}"))
        if typ is bool:
            out.append((f.name, "maybe", f"setting {f.name!r} needs a value of type bool"))
        low, high = limits.get(f.name, (None, None))
        if low is not None:
            out.append((f.name, str(low - 1), f"setting {f.name!r} must be"))
        if high is not None:
            out.append((f.name, str(high + 1), f"setting {f.name!r} must be"))
        if f.name in choices:
            out.append((f.name, "no-such-choice", f"setting {f.name!r} must be one of"))
    return out


def check_bad_settings(cls_or_name, task: str = "walker") -> None:
    """Every bad ``--set`` of :func:`bad_settings` is refused by the runner's planning with a one-line
    :class:`~cuco_bench.errors.UserError` naming the setting, and nothing is written."""

    name = _name(cls_or_name)
    with tempfile.TemporaryDirectory(prefix="cuco-bench-check-") as tmp:
        for key, value, message in bad_settings(name):
            try:
                plan_jobs([name], [task], [0], RunOptions(scale="smoke", results=tmp, overrides={key: value}))
            except UserError as exc:  # (a plain ValueError is a bug: it fails the check with its traceback)
                text = str(exc)
                assert message in text and "\n" not in text, f"--set {key}={value}: {text!r} (expected {message!r})"
            else:
                raise AssertionError(f"--set {key}={value} was accepted")
        assert not any(Path(tmp).iterdir()), "a refused setting wrote files"


def check_algorithm(cls_or_name, task: str = "walker", overrides=None, budget=None) -> None:
    """Every check of an algorithm: bad settings, a smoke run, kill-and-resume, and (with
    ``partial_steps``) a mid-step resume."""

    check_bad_settings(cls_or_name, task)
    check_smoke_run(cls_or_name, task, overrides, budget)
    check_resume(cls_or_name, task, overrides, budget)
    if resolve_algorithm(cls_or_name).partial_steps:
        check_mid_step_resume(cls_or_name, task, overrides, budget)


# ---------------------------------------------------------------------------------------- tasks
def check_task(cls_or_name, seed: int = 0) -> None:
    """A task's map, sizes and envs (see the module's docstring)."""

    cls = resolve_task(cls_or_name)
    assert issubclass(cls, VoxelTaskEnv), f"{cls.__qualname__} is not a cuco_bench.envs.VoxelTaskEnv"
    assert cls.world, f"{cls.__qualname__} names no world"
    world = cls.world_map()
    assert isinstance(world, dict) and world.get("objects"), f"the map of {cls.world} holds no objects"
    assert cls.curriculum and tuple(cls.curriculum[-1]) == tuple(cls.design_space), (
        f"the curriculum {cls.curriculum} does not end at the design space {cls.design_space}"
    )
    assert int(cls.max_steps) > 0
    rng = np.random.default_rng(seed)
    for shape in cls.curriculum:
        body = sample_body(shape, rng)
        for view in ("flat", "modular"):
            env = cls(body, obs_view=view)
            obs, _ = env.reset()
            assert env.observation_space.contains(obs), f"{view} observation outside its space (body {shape})"
            n_act = int(np.isin(body, (3, 4)).sum())
            want = (n_act,) if view == "flat" else (shape[0] * shape[1],)
            assert env.action_space.shape == want, f"{view} action space {env.action_space.shape}, expected {want}"
            if view == "flat":
                before, after = cls.task_obs(env.batch.state)
                k = sum(a.shape[1] for a in before + after)
                assert obs.shape == (k + 2 * int(env.batch.n_pts[0]),), f"flat observation {obs.shape}"
    register_envs()
    if gym_id(cls) not in gymnasium.registry:  # a task class not (yet) declared under cuco_bench.tasks
        gymnasium.register(id=gym_id(cls), entry_point=cls)
    body = sample_body(cls.curriculum[0], rng)
    for view in ("flat", "modular"):
        env = gymnasium.make(gym_id(cls), body=body, obs_view=view, render_mode="rgb_array")
        check_env(env.unwrapped)
        frame = env.unwrapped.render()
        assert frame.ndim == 3 and frame.shape[2] == 3, f"render gave {frame.shape}"
    venv = VoxelVectorEnv(cls, [body, body])
    venv.reset()
    ended = False
    for t in range(int(cls.max_steps)):
        _, r, term, trunc, _ = venv.step(np.zeros(venv.action_space.shape))
        assert np.isfinite(r).all(), f"non-finite reward at step {t + 1}"
        if (term | trunc).all():
            ended = True
            break
    assert ended, f"an episode did not end by max_steps ({cls.max_steps})"
    assert venv.env_steps == 2 * (t + 1), "the vector env does not count one step per env per step"


__all__ = [
    "KillAfter",
    "Killed",
    "assert_same_run",
    "bad_settings",
    "check_algorithm",
    "check_bad_settings",
    "check_controller",
    "check_mid_step_resume",
    "check_resume",
    "check_smoke_run",
    "check_task",
    "rows_without_timing",
]
