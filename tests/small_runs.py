"""Small runs of any registered algorithm and their comparison: a tiny budget per algorithm, a Climber
job's settings at that budget, two finished runs equal but for their timings."""

import json

import cuco_bench.jobs as jobs
from cuco_bench.registry import resolve_algorithm
from cuco_bench.store import RunDir

TIMING = {"wall_time", "steps_per_s", "rollout_s", "update_s"}  # the only columns allowed to differ


SUMMARY_TIMING = {"wall_time"}


def plan(algo):
    """A tiny budget for ``algo``: 4 CuCo iterations over Climber's two stages, or 4 robots in two
    generations of 3 (GA's second: one child beside its 2 survivors); for a plugin this file does not
    know, its own settings and budget (None)."""
    cls = resolve_algorithm(algo)
    if hasattr(cls.Config, "pop_size"):
        return {"pop_size": "3", "controller_updates": "2"}, 4 * 2 * 512  # 2 PPO updates of 512 steps
    if hasattr(cls.Config, "cma_popsize"):  # examples/map_elites: 4 bodies of one CMA-ES generation of 2
        return {"batch_size": "2", "cma_popsize": "2", "cma_generations": "1"}, 4 * 2 * 400
    if hasattr(cls.Config, "num_steps"):  # CuCo and its variants
        return {"num_steps": "64"}, 4 * 4 * 64  # 4 envs x 64 steps per iteration
    return {}, None  # another installed plugin: its own smoke settings and budget


def small_job_kw(monkeypatch, algo="random-search", checkpoint_interval=0):
    """A Climber job's settings at ``plan``'s budget (checkpointed after every training and step unless
    ``checkpoint_interval`` says otherwise)."""
    overrides, steps = plan(algo)
    if steps is not None:
        monkeypatch.setattr(jobs, "job_budget", lambda cls, task, scale, config: steps)
    return dict(
        task="climber", algo=algo, seed=0, scale="smoke", overrides=overrides, checkpoint_interval=checkpoint_interval
    )


def rows_without_timing(rd):
    return [{k: v for k, v in r.items() if k not in TIMING} for r in rd.read_progress()]


def assert_same_run(ref, other):
    """The two finished runs' progress rows and summaries are equal but for their timings."""
    a, b = RunDir(ref.path), RunDir(other.path)
    assert rows_without_timing(b) == rows_without_timing(a)
    sa, sb = (json.loads(rd.summary_path.read_text()) for rd in (a, b))
    assert {k: v for k, v in sb.items() if k not in SUMMARY_TIMING} == {
        k: v for k, v in sa.items() if k not in SUMMARY_TIMING
    }
