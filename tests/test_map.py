"""The runner's generic worker map, ``ctx.map(fn, jobs, cost)``: any picklable top-level function as the
inner loop, counted in the budget, checkpointed between its jobs and replayed after a mid-step resume."""

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

import cuco_bench.runner as runner
from cuco_bench import registry
from cuco_bench.algorithm import AlgoConfig, Algorithm, Context, job_key
from cuco_bench.runner import Job, run_job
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
        return {"best_score": self.best_value, "eval_score": float("nan"), "best_body": None,
                "names": ",".join(r["name"] for r in done)}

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
    monkeypatch.setattr(runner, "job_budget", lambda cls, task, scale, config: 100)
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
    assert run_job(ref)["status"] == "finished"
    total = CALLS["n"]
    assert total == 4 + 4 + 2  # 100 steps: two steps of 4 jobs, then the 2 that fit

    CALLS.update(n=0, die=3)  # killed in the first step's third job
    here = Job(results=str(tmp_path / "here"), **toy)
    with pytest.raises(Killed):
        run_job(here)
    payload = RunDir(here.path).load_latest_checkpoint()
    assert payload["step"] == 0 and [len(done) for _, done in payload["partial"]["maps"]] == [2]
    CALLS.update(n=0, die=None)
    assert run_job(Job(results=str(tmp_path / "here"), resume=True, **toy))["status"] == "finished"
    assert CALLS["n"] == total - 2  # the two finished jobs came back from the checkpoint

    def rows(job):
        return [{k: v for k, v in r.items() if k not in ("wall_time", "steps_per_s")}
                for r in RunDir(job.path).read_progress()]
    assert rows(here) == rows(ref) and len(rows(ref)) == 3
    a, b = (json.loads(RunDir(j.path).summary_path.read_text()) for j in (ref, here))
    assert {k: v for k, v in a.items() if k != "wall_time"} == {k: v for k, v in b.items() if k != "wall_time"}
    assert (a["env_steps"], a["units"], a["largest_unit"]) == (100, 10, 10)


# the fingerprint main's Context.map gave these trainings before the map was generic (computed there)
OLD_TRAINING_KEY = "0375c83bfcf10cc0c03fa309ddff622f95f5a83151500fe6e4148f1a95bd81ee"


def test_a_training_checkpointed_inside_a_step_before_the_generic_map_still_replays():
    """Mid-step checkpoints written before hold the trainings under their old fingerprint (task, body,
    seed, config): ctx.train still gets them back from such a checkpoint instead of training again."""
    import torch

    from cuco_bench.rl.controller import ControllerResult, controller_config

    def mapper(fn, jobs):
        raise AssertionError(f"trained {len(jobs)} robot(s) the checkpoint holds")

    cfg = controller_config("smoke")
    stored = ControllerResult(task="Walker-v0", body=np.eye(5, dtype=int).tolist(), fitness=1.5, best_update=1,
                              policy_spec={}, state_dict={"w": torch.zeros(2)}, obs_norm=None, env_steps=2048,
                              eval_steps=0).to_dict()
    ctx = Context("walker", 10 ** 6, "smoke", mapper=mapper)
    ctx.replay.resume({"maps": [[OLD_TRAINING_KEY, [stored]]]})
    [result] = ctx.train([np.eye(5, dtype=int)], [3], cfg)
    assert result.fitness == 1.5 and ctx.spent == 2048 and ctx.ledger.units == 1
    ctx.replay.end_step()  # nothing left unasked
    # and a checkpoint written now holds the generic key, of train_job and the jobs
    assert ctx.replay.partial_state()["maps"][0][0] != OLD_TRAINING_KEY
