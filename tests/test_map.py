"""The runner's generic worker map, ``ctx.map(fn, jobs, cost)``: any picklable top-level function as the
inner loop, counted in the budget, checkpointed between its jobs and replayed after a mid-step resume."""

import json

import numpy as np
import pytest

import cuco_bench.batch as batch
import cuco_bench.jobs as jobs
from cuco_bench import registry
from cuco_bench.algorithm import AlgoConfig, Algorithm, Context, job_key
from cuco_bench.errors import UserError
from cuco_bench.jobs import Job, RunOptions
from cuco_bench.reporters import Reporter
from cuco_bench.runner import run_job
from cuco_bench.store import RunDir

CALLS = {"n": 0, "die": None}


class Killed(BaseException):
    """Stands for a kill (not an Exception: the runner does not catch it)."""


def toy_job(x, steps):
    """A map job that is no PPO: a number, its double as a numpy array, and the steps it "took"."""
    CALLS["n"] += 1
    if CALLS["n"] == CALLS["die"]:
        raise Killed
    return {"env_steps": int(steps), "value": np.array([x, 2.0 * x]), "name": f"job {x:g}"}


def other_job(x, steps):
    return {"env_steps": int(steps)}


def no_steps_job(x, steps):
    return {"value": x}


class ToyMap(Algorithm):
    """A population method whose robots are numbers: 4 jobs of 10 env steps per step."""

    Config = AlgoConfig
    partial_steps = True

    def __init__(self, task, config, seed, ctx):
        super().__init__(task, config, seed, ctx)
        self.best_value = float("-inf")

    def step(self):
        jobs = [{"x": float(v), "steps": 10} for v in self.rng.random(4)]
        results = self.ctx.map(toy_job, jobs, 10)
        done = [r for r in results if r is not None]
        assert all(isinstance(r["value"], list) for r in done)  # numpy arrays come back as lists, replayed or not
        self.best_value = max([self.best_value] + [r["value"][1] for r in done])
        return {
            "best_score": self.best_value,
            "eval_score": float("nan"),
            "best_body": None,
            "names": ",".join(r["name"] for r in done),
        }

    def state_dict(self):
        return {"rng": self.rng_state(), "best": self.best_value}

    def load_state_dict(self, state):
        self.set_rng_state(state["rng"])
        self.best_value = state["best"]

    def best(self):
        return None, None


@pytest.fixture
def toy(monkeypatch):
    real = registry.algorithm_specs
    monkeypatch.setattr(registry, "algorithm_specs", lambda: {**real(), "toy-map": "test_map:ToyMap"})
    monkeypatch.setattr(jobs, "job_budget", lambda cls, task, scale, config: 100)
    CALLS.update(n=0, die=None)
    return dict(task="walker", algo="toy-map", seed=0, scale="smoke", checkpoint_interval=0)


def test_map_runs_any_function_and_fits_the_budget():
    ctx = Context("walker", 25, "smoke")
    out = ctx.map(toy_job, [{"x": float(i), "steps": 10} for i in range(5)], 10)
    assert [r is None for r in out] == [False, False, False, True, True]  # 3 x 10 covers 25: one job past it
    assert out[2] == {"env_steps": 10, "value": [2.0, 4.0], "name": "job 2"}
    assert (ctx.spent, ctx.remaining, ctx.exhausted) == (30, 0, True)
    assert (ctx.ledger.units, ctx.ledger.largest_unit) == (3, 10)
    assert ctx.map(toy_job, [{"x": 1.0, "steps": 10}], 10) == [None]  # nothing left


def test_a_job_must_say_its_env_steps_and_the_old_call_is_pointed_to_train():
    ctx = Context("walker", 100, "smoke")
    with pytest.raises(TypeError, match="env_steps"):
        ctx.map(no_steps_job, [{"x": 1.0, "steps": 1}], 1)
    with pytest.raises(TypeError, match=r"ctx\.train"):
        ctx.map([np.ones((5, 5))], [0], object())


def test_the_replay_key_covers_the_function_and_the_jobs():
    jobs = [{"x": 1.0, "steps": 10}]
    assert job_key(toy_job, jobs) != job_key(other_job, jobs)
    assert job_key(toy_job, jobs) != job_key(toy_job, [{"x": 1.5, "steps": 10}])
    assert job_key(toy_job, [{"x": np.float64(1.0), "steps": np.int64(10)}]) == job_key(toy_job, jobs)
    ctx = Context("walker", 100, "smoke")
    ctx.replay.resume({"maps": [[job_key(toy_job, jobs), [{"env_steps": 10}]]]})
    with pytest.raises(RuntimeError, match="not a function of its state_dict"):
        ctx.map(other_job, jobs, 10)  # same jobs, another function: not the call the checkpoint saw


def test_a_map_killed_between_its_jobs_resumes_without_running_one_twice(toy, tmp_path):
    ref = Job(results=str(tmp_path / "ref"), **toy)
    assert run_job(ref).status == "finished"
    total = CALLS["n"]
    assert total == 4 + 4 + 2  # 100 steps: two steps of 4 jobs, then the 2 that fit

    CALLS.update(n=0, die=3)  # killed in the first step's third job
    here = Job(results=str(tmp_path / "here"), **toy)
    with pytest.raises(Killed):
        run_job(here)
    payload = RunDir(here.path).load_latest_checkpoint()
    assert payload["step"] == 0 and [len(done) for _, done in payload["partial"]["maps"]] == [2]
    CALLS.update(n=0, die=None)
    assert run_job(Job(results=str(tmp_path / "here"), resume=True, **toy)).status == "finished"
    assert CALLS["n"] == total - 2  # the two finished jobs came back from the checkpoint

    def rows(job):
        return [
            {k: v for k, v in r.items() if k not in ("wall_time", "steps_per_s")}
            for r in RunDir(job.path).read_progress()
        ]

    assert rows(here) == rows(ref) and len(rows(ref)) == 3
    a, b = (json.loads(RunDir(j.path).summary_path.read_text()) for j in (ref, here))
    assert {k: v for k, v in a.items() if k != "wall_time"} == {k: v for k, v in b.items() if k != "wall_time"}
    assert (a["env_steps"], a["units"], a["largest_unit"]) == (100, 10, 10)


def test_a_checkpoint_of_other_map_jobs_is_not_replayed():
    """A mid-step checkpoint's map call is given back only to the same call (``job_key``: the function
    and every job): trainings held under another fingerprint are an error, never trained again or
    handed to other jobs."""
    import torch

    from cuco_bench.rl.controller import ControllerResult, controller_config, train_job

    def mapper(fn, jobs):
        raise AssertionError(f"trained {len(jobs)} robot(s) the checkpoint holds")

    cfg = controller_config("smoke")
    body = np.eye(5, dtype=int)
    stored = ControllerResult(
        task="Walker-v0",
        body=body.tolist(),
        fitness=1.5,
        best_update=1,
        policy_spec={},
        state_dict={"w": torch.zeros(2)},
        obs_norm=None,
        env_steps=2048,
        eval_steps=0,
    ).to_dict()
    job = dict(task="Walker-v0", body=body.tolist(), config=cfg, seed=3, device="cpu")
    ctx = Context("walker", 10**6, "smoke", mapper=mapper)
    ctx.replay.resume({"maps": [[job_key(train_job, [job]), [stored]]]})
    [result] = ctx.train([body], [3], cfg)
    assert result.fitness == 1.5 and ctx.spent == 2048 and ctx.ledger.units == 1
    ctx.replay.end_step()  # nothing left unasked
    other = Context("walker", 10**6, "smoke", mapper=mapper)
    other.replay.resume({"maps": [[job_key(train_job, [dict(job, seed=4)]), [stored]]]})
    with pytest.raises(RuntimeError, match="does not replay to the same map jobs"):
        other.train([body], [3], cfg)


# ---------------------------------------------------------------------------------------- progress
class Units(Reporter):
    """Keeps every unit event (the hook that moves the progress bar inside a step)."""

    def __init__(self):
        self.events, self.started = [], None

    def start(self, run, info):
        self.started = info

    def unit(self, run, info):
        self.events.append((info["step"], info["units"], info["spent"]))


def test_progress_moves_per_finished_map_job(toy, tmp_path):
    seen = Units()
    assert run_job(Job(results=str(tmp_path), **toy), reporters=[seen]).status == "finished"
    assert seen.started == {
        "job": "walker/toy-map/seed-0",
        "scale": "smoke",
        "budget": 100,
        "spent": 0,
        "units": 0,
        "resumed_at": None,
        "kept": 0,
    }
    assert seen.events == [(1 + i // 4, i + 1, 10 * (i + 1)) for i in range(10)]  # each job, as it finishes


def test_a_resumed_run_tells_its_reporters_what_the_checkpoint_kept(toy, tmp_path):
    CALLS.update(n=0, die=3)
    with pytest.raises(Killed):
        run_job(Job(results=str(tmp_path), **toy))
    CALLS.update(n=0, die=None)
    seen = Units()
    run_job(Job(results=str(tmp_path), resume=True, **toy), reporters=[seen])
    assert (seen.started["resumed_at"], seen.started["kept"], seen.started["spent"]) == (0, 2, 0)


def test_progress_moves_per_cuco_iteration(tmp_path, monkeypatch):
    monkeypatch.setattr(jobs, "job_budget", lambda cls, task, scale, config: 4 * 4 * 64)
    seen = Units()
    job = Job(
        "climber",
        "cuco",
        0,
        scale="smoke",
        results=str(tmp_path),
        overrides={"num_steps": "64"},
        checkpoint_interval=10**9,
    )
    assert run_job(job, reporters=[seen]).status == "finished"
    assert seen.events == [(i, i, 256 * i) for i in range(1, 5)]


@pytest.mark.parametrize("interval, lines", [(0.0, 1 + 10 + 3), (30.0, 1)])
def test_no_progress_prints_a_line_per_unit_at_most_every_interval(toy, tmp_path, capsys, monkeypatch, interval, lines):
    monkeypatch.setattr(batch, "PROGRESS_LINE_INTERVAL_S", interval)
    [outcome] = batch.run_jobs([Job(results=str(tmp_path), **toy)], progress=False)
    assert outcome.status == "finished"
    out = capsys.readouterr().out.splitlines()
    printed = [line for line in out if line.startswith("walker/toy-map/seed-0 ")]
    # (cuco-bench queue takes a child's last "key:" line for its outcome: progress lines are not such)
    assert not any(line.startswith("walker/toy-map/seed-0:") for line in out)
    assert len(printed) == lines, printed  # the start, each job (10), each step (3); or the start alone
    assert printed[0] == "walker/toy-map/seed-0 started: 0/100 env steps (0.0%), 0 units of work done"
    if interval == 0.0:
        assert printed[1] == "walker/toy-map/seed-0 step 1: 10/100 env steps (10.0%), 1 units of work done"


# ---------------------------------------------------------------------------------------- refused up front
@pytest.mark.parametrize(
    "algo, sets, why",
    [
        (
            "ga",
            {"controller_updates": "100000"},
            "one robot's training takes up to 51,200,000 env steps, 2,083x the run's whole budget of 24,576",
        ),
        (
            "ga",
            {"pop_size": "100000"},
            "one generation is 100,000 x one robot's training of up to 2,048 env steps, "
            "and the run's whole budget of 24,576 covers 12 of them, less than half a generation",
        ),
        (
            "cuco",
            {"num_steps": "10000000"},
            "one iteration takes up to 40,000,000 env steps, 1,628x the run's whole budget",
        ),
    ],
)
def test_work_the_budget_cannot_hold_is_refused_before_anything_runs(algo, sets, why, tmp_path):
    with pytest.raises(UserError) as exc:
        jobs.plan_jobs([algo], ["walker"], [0], RunOptions(scale="smoke", results=str(tmp_path), overrides=sets))
    assert why in str(exc.value) and "\n" not in str(exc.value)
    assert not any(tmp_path.iterdir())


def test_every_algorithms_own_settings_fit_every_tasks_budget(tmp_path):
    from cuco_bench.registry import algorithm_names, task_names
    from cuco_bench.scales import SCALES

    for scale in SCALES:
        assert jobs.plan_jobs(algorithm_names(), task_names(), [0], RunOptions(scale=scale, results=str(tmp_path)))


def test_the_command_line_refuses_a_training_larger_than_the_budget_in_one_line(tmp_path, capsys):
    from cuco_bench.cli import main

    assert (
        main(
            [
                "run",
                "--algo",
                "ga",
                "--task",
                "walker",
                "--scale",
                "smoke",
                "--results",
                str(tmp_path),
                "--set",
                "controller_updates=100000",
            ]
        )
        == 2
    )
    err = capsys.readouterr().err.strip()
    assert err.startswith("cuco-bench: error: ga on walker at scale 'smoke': one robot's training") and "\n" not in err


# ---------------------------------------------------------------------------------------- errors apart from bugs
class ToyBroken(ToyMap):
    """A plugin with a bug in its step: numpy's broadcasting ValueError."""

    def step(self):
        self.ctx.map(toy_job, [{"x": 1.0, "steps": 10}], 10)
        return {"best_score": float(np.ones(3) + np.ones(4))}


def test_a_plugins_plain_value_error_is_a_bug_with_its_traceback(toy, tmp_path, monkeypatch, capsys):
    from cuco_bench.cli import main

    real = registry.algorithm_specs
    monkeypatch.setattr(registry, "algorithm_specs", lambda: {**real(), "toy-broken": "test_map:ToyBroken"})
    job = Job(results=str(tmp_path / "a"), **{**toy, "algo": "toy-broken"})
    out = run_job(job)
    assert out.status == "failed" and out.message.startswith("ValueError: operands could not be broadcast"), out
    text = (job.path / "error.txt").read_text()
    assert text.startswith("Traceback") and "in step" in text and "operands could not be broadcast" in text
    # the command line shows the traceback and the line that names the run directory
    assert (
        main(
            [
                "run",
                "--algo",
                "toy-broken",
                "--task",
                "walker",
                "--scale",
                "smoke",
                "--no-progress",
                "--results",
                str(tmp_path / "b"),
            ]
        )
        == 1
    )
    cap = capsys.readouterr()
    assert "Traceback" in cap.err and "operands could not be broadcast" in cap.err
    [line] = [x for x in cap.out.splitlines() if x.startswith("walker/toy-broken/seed-0: failed")]
    assert str(tmp_path / "b" / "smoke" / "walker" / "toy-broken" / "seed-0" / "error.txt") in line


def test_a_bad_set_is_still_one_line_and_exit_2(tmp_path, capsys):
    from cuco_bench.cli import main

    assert (
        main(
            [
                "run",
                "--algo",
                "ga",
                "--task",
                "walker",
                "--scale",
                "smoke",
                "--results",
                str(tmp_path),
                "--set",
                "pop_size=lots",
            ]
        )
        == 2
    )
    err = capsys.readouterr().err
    assert (
        err
        == "cuco-bench: error: setting 'pop_size' needs a value of type int, got 'lots' (cuco-bench algorithms ga --scale smoke lists them)\n"
    )
