"""The resume contract, for every registered algorithm: a run killed after a checkpoint, committed,
cloned elsewhere and resumed there ends exactly as the uninterrupted run does."""

import json
import shutil
import subprocess

import pytest

import cuco_bench.runner as runner
from cuco_bench.executors import Stopped
from cuco_bench.registry import algorithm_names, resolve_algorithm
from cuco_bench.runner import Job, Reporter, run_job
from cuco_bench.store import RunDir

TIMING = {"wall_time", "steps_per_s", "rollout_s", "update_s"}  # the only columns allowed to differ
SUMMARY_TIMING = {"wall_time"}


class Killed(BaseException):
    """Stands for a kill: not an Exception, so the runner does not catch it (as with SIGKILL, the
    progress row of the step is written, the step is not checkpointed)."""


class KillAfter(Reporter):
    """Kills the run once step ``n`` has run and written its progress row, before its checkpoint."""

    def __init__(self, n):
        self.n = n

    def step(self, run, row):
        if run.step == self.n:
            raise Killed


def plan(algo):
    """A tiny budget for ``algo``: 4 CuCo iterations over Climber's two stages, or 4 robots in two
    generations of 3 (GA's second: one child beside its 2 survivors)."""
    cls = resolve_algorithm(algo)
    if hasattr(cls.Config, "pop_size"):
        return {"pop_size": "3", "controller_updates": "2"}, 4 * 2 * 512  # 2 PPO updates of 512 steps
    return {"num_steps": "64"}, 4 * 4 * 64                # 4 envs x 64 steps per iteration


def far_apart_checkpoints(algo, monkeypatch) -> dict:
    """A Climber job's settings at ``plan``'s budget, with checkpoints never due."""
    overrides, steps = plan(algo)
    monkeypatch.setattr(runner, "job_budget", lambda cls, task, scale, config: steps)
    return dict(task="climber", algo=algo, seed=0, scale="smoke", overrides=overrides, checkpoint_interval=10 ** 9)


def git(*args, cwd):
    subprocess.run(["git", *args], cwd=cwd, check=True, capture_output=True)


def rows_without_timing(rd):
    return [{k: v for k, v in r.items() if k not in TIMING} for r in rd.read_progress()]


def assert_same_run(ref, other):
    """The two finished runs' progress rows and summaries are equal but for their timings."""
    a, b = RunDir(ref.path), RunDir(other.path)
    assert rows_without_timing(b) == rows_without_timing(a)
    sa, sb = (json.loads(rd.summary_path.read_text()) for rd in (a, b))
    assert {k: v for k, v in sb.items() if k not in SUMMARY_TIMING} == \
        {k: v for k, v in sa.items() if k not in SUMMARY_TIMING}


@pytest.mark.slow
@pytest.mark.parametrize("algo", algorithm_names())
def test_killed_committed_cloned_and_resumed_run_ends_exactly_as_the_uninterrupted_one(algo, tmp_path,
                                                                                     monkeypatch):
    overrides, steps = plan(algo)
    monkeypatch.setattr(runner, "job_budget", lambda cls, task, scale, config: steps)
    kw = dict(task="climber", algo=algo, seed=0, scale="smoke", overrides=overrides, checkpoint_interval=0)

    ref = Job(results=str(tmp_path / "ref"), **kw)
    assert run_job(ref)["status"] == "finished"

    here = tmp_path / "here"
    with pytest.raises(Killed):
        run_job(Job(results=str(here), **kw), reporters=[KillAfter(2)])  # killed in step 2, checkpoint at 1
    assert not RunDir(Job(results=str(here), **kw).path).summary_path.exists()
    # committed, and cloned on another machine
    git("init", "-q", cwd=here)
    git("add", "-A", cwd=here)
    git("-c", "user.name=t", "-c", "user.email=t@t", "commit", "-q", "-m", "run", cwd=here)
    there = tmp_path / "there"
    git("clone", "-q", str(here), str(there), cwd=tmp_path)
    shutil.rmtree(here)
    resumed = Job(results=str(there), resume=True, **kw)
    out = run_job(resumed)
    assert out["status"] == "finished", out

    assert_same_run(ref, resumed)


POPULATION = [a for a in algorithm_names() if resolve_algorithm(a).partial_steps]


def test_the_population_methods_checkpoint_inside_a_generation():
    assert set(POPULATION) >= {"ga", "bo", "cppn_neat", "random-search"}


@pytest.mark.parametrize("algo", POPULATION)
def test_a_run_killed_inside_a_generation_resumes_without_training_a_robot_twice(algo, tmp_path, monkeypatch):
    import cuco_bench.rl.controller as controller

    overrides, steps = plan(algo)
    monkeypatch.setattr(runner, "job_budget", lambda cls, task, scale, config: steps)
    kw = dict(task="climber", algo=algo, seed=0, scale="smoke", overrides=overrides, checkpoint_interval=0)
    real, calls = controller.train_controller, {"n": 0}

    def counted(**k):
        calls["n"] += 1
        if calls["n"] == calls.get("die"):
            raise Killed
        return real(**k)

    monkeypatch.setattr(controller, "train_controller", counted)
    ref = Job(results=str(tmp_path / "ref"), **kw)
    assert run_job(ref)["status"] == "finished"
    trainings = calls["n"]

    calls.update(n=0, die=2)  # killed in the first generation's second training
    log = tmp_path / "campaign.log"
    here = Job(results=str(tmp_path / "here"), log=str(log), **kw)
    with pytest.raises(Killed):
        run_job(here)
    payload = RunDir(here.path).load_latest_checkpoint()
    assert payload["step"] == 0 and [len(done) for _, done in payload["partial"]["maps"]] == [1]
    calls.update(n=0, die=None)
    out = run_job(Job(results=str(tmp_path / "here"), resume=True, log=str(log), **kw))
    assert out["status"] == "finished", out
    assert calls["n"] == trainings - 1  # the finished training came back from the checkpoint
    # a step's rate is over its whole wall time, the part before the kill included
    rows = RunDir(here.path).read_progress()
    walls = [0.0] + [float(r["wall_time"]) for r in rows]
    spent = [0] + [int(float(r["env_steps"])) for r in rows]
    for i, r in enumerate(rows):  # (wall times are rounded to the millisecond)
        rate = float(r["steps_per_s"])
        assert rate * (walls[i + 1] - walls[i]) == pytest.approx(spent[i + 1] - spent[i], rel=0.01, abs=rate * 2e-3)
    # the log tells a start from a resumption, also one before the first progress row
    events = [line.split(" ", 2)[2] for line in log.read_text().splitlines()]
    assert events[0].startswith("started (scale smoke")
    assert events[1] == "resumed at step 0 (0 env steps; 1 training of step 1 kept)"
    assert sum(e.startswith("started") for e in events) == 1 and events[-1].startswith("finished")

    assert_same_run(ref, here)


class StopBefore(Reporter):
    """A SIGTERM (as ``make campaign-stop`` sends) arriving as step ``n`` starts."""

    def __init__(self, n):
        self.n = n

    def before_step(self, run):
        if run.step + 1 == self.n:
            raise Stopped("signal 15")


@pytest.mark.parametrize("algo", ["cuco", "ga"])
def test_a_stopped_run_saves_what_its_last_checkpoint_lacks_and_resumes_exactly(algo, tmp_path, monkeypatch):
    """Checkpoints far apart (never due): a run stopped by SIGTERM saves the state of its last step on
    the way out (CuCo, stopped as its third iteration starts), or the trainings its generation has
    finished (GA, stopped inside the first generation's second training), and resumes from there to
    the uninterrupted run's numbers."""
    import cuco_bench.rl.controller as controller

    kw = far_apart_checkpoints(algo, monkeypatch)
    ref = Job(results=str(tmp_path / "ref"), **kw)
    assert run_job(ref)["status"] == "finished"

    here = Job(results=str(tmp_path / "here"), **kw)
    if algo == "ga":
        real, calls = controller.train_controller, {"n": 0}

        def stopped_in_the_second(**k):
            calls["n"] += 1
            if calls["n"] == 2:
                raise Stopped("signal 15")
            return real(**k)

        monkeypatch.setattr(controller, "train_controller", stopped_in_the_second)
        with pytest.raises(Stopped):
            run_job(here)
        monkeypatch.setattr(controller, "train_controller", real)
    else:
        with pytest.raises(Stopped):
            run_job(here, reporters=[StopBefore(3)])
    payload = RunDir(here.path).load_latest_checkpoint()
    assert payload is not None, "the stop saved no checkpoint"
    if algo == "ga":
        assert payload["step"] == 0 and [len(done) for _, done in payload["partial"]["maps"]] == [1]
    else:
        assert payload["step"] == 2 and payload["n_rows"] == 2
    out = run_job(Job(results=str(tmp_path / "here"), resume=True, **kw))
    assert out["status"] == "finished", out
    assert_same_run(ref, here)


@pytest.mark.parametrize("algo", ["cuco", "ga"])
def test_a_run_paused_by_stop_after_continues_to_the_uninterrupted_runs_end(algo, tmp_path, monkeypatch):
    """``--stop-after N`` (a departure study's 300 iterations): the run stops after its step N,
    checkpointed and unfinished (no summary), says so, stays paused when asked again, and a later
    resume without it ends with the uninterrupted run's numbers."""
    kw = far_apart_checkpoints(algo, monkeypatch)
    ref = Job(results=str(tmp_path / "ref"), **kw)
    assert run_job(ref)["status"] == "finished"
    here = Job(results=str(tmp_path / "here"), stop_after=1, **kw)
    assert run_job(here)["status"] == "paused at step 1"
    rd = RunDir(here.path)
    assert not rd.summary_path.exists() and len(rd.read_progress()) == 1
    assert RunDir(here.path).load_latest_checkpoint()["step"] == 1
    again = Job(results=str(tmp_path / "here"), stop_after=1, resume=True, **kw)
    assert run_job(again)["status"] == "paused at step 1" and len(rd.read_progress()) == 1
    out = run_job(Job(results=str(tmp_path / "here"), resume=True, **kw))
    assert out["status"] == "finished", out
    assert_same_run(ref, here)


def test_a_jobs_numbers_do_not_depend_on_the_threads_it_was_started_with(tmp_path, monkeypatch):
    """A job runs its networks on one torch thread wherever it runs (inline for --jobs 1 on a
    many-core machine, or in a pool worker), so its numbers are the same either way: on two threads
    a product's sums come out in another order and the next updates drift apart."""
    import torch

    monkeypatch.setattr(runner, "job_budget", lambda cls, task, scale, config: 2 * 4 * 512)
    kw = dict(task="climber", algo="cuco", seed=0, scale="smoke", overrides={"num_steps": "512"},
              checkpoint_interval=0)
    before = torch.get_num_threads()
    rows = []
    try:
        for threads in (1, 2):
            torch.set_num_threads(threads)
            job = Job(results=str(tmp_path / f"threads-{threads}"), **kw)
            assert run_job(job)["status"] == "finished"
            assert torch.get_num_threads() == threads  # restored after the job
            rows.append(rows_without_timing(RunDir(job.path)))
    finally:
        torch.set_num_threads(before)
    assert rows[0] == rows[1]
