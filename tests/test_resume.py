"""The resume contract, for every registered algorithm: a run killed after a checkpoint, committed,
cloned elsewhere and resumed there ends exactly as the uninterrupted run does."""

import json
import shutil
import subprocess
import sys

import pytest
from small_runs import assert_same_run, plan, rows_without_timing, small_job_kw

import cuco_bench.jobs as jobs
import cuco_bench.runner as runner
from cuco_bench.executors import Stopped
from cuco_bench.jobs import Job, RunOptions
from cuco_bench.registry import algorithm_names, resolve_algorithm
from cuco_bench.reporters import Reporter
from cuco_bench.runner import run_job
from cuco_bench.store import RunDir


class Killed(BaseException):
    """Stands for a kill: not an Exception, so the runner does not catch it (as with SIGKILL, the
    progress row of the step is written, the step is not checkpointed)."""


def far_apart_checkpoints(algo, monkeypatch) -> dict:
    """:func:`small_job_kw` with checkpoints never due."""
    return small_job_kw(monkeypatch, algo, checkpoint_interval=10**9)


def finished_and_paused(tmp_path, kw):
    """The uninterrupted run of ``kw`` (under ref/) and the same run paused after its first step (here/)."""
    ref = Job(results=str(tmp_path / "ref"), **kw)
    assert run_job(ref).status == "finished"
    job = Job(results=str(tmp_path / "here"), stop_after=1, **kw)
    assert run_job(job).text == "paused at step 1"
    return ref, job


class Warnings(Reporter):
    """A reporter that keeps the run's warnings in ``self.messages``."""

    def __init__(self):
        self.messages = []

    def warning(self, run, message):
        self.messages.append(message)


def git(*args, cwd):
    subprocess.run(["git", *args], cwd=cwd, check=True, capture_output=True)


@pytest.mark.slow
@pytest.mark.parametrize("algo", algorithm_names())
def test_killed_committed_cloned_and_resumed_run_ends_exactly_as_the_uninterrupted_one(algo, tmp_path, monkeypatch):
    from cuco_bench.testing import check_resume

    overrides, steps = plan(algo)

    def commit_and_clone(here, there):  # committed, and cloned on another machine
        git("init", "-q", cwd=here)
        git("add", "-A", cwd=here)
        git("-c", "user.name=t", "-c", "user.email=t@t", "commit", "-q", "-m", "run", cwd=here)
        git("clone", "-q", str(here), str(there), cwd=tmp_path)
        shutil.rmtree(here)

    # killed in step 2 (checkpoint at 1), moved, resumed: the uninterrupted run's rows and summary
    check_resume(algo, "climber", overrides, budget=steps, results=tmp_path, kill_after=2, move=commit_and_clone)


POPULATION = [a for a in algorithm_names() if resolve_algorithm(a).partial_steps]


def test_the_population_methods_checkpoint_inside_a_generation():
    assert set(POPULATION) >= {"ga", "bo", "cppn_neat", "random-search"}


@pytest.mark.parametrize("algo", POPULATION)
def test_a_run_killed_inside_a_generation_resumes_without_training_a_robot_twice(algo, tmp_path):
    """The kit's mid-step check (killed as the first generation's second job starts, resumed from the
    checkpoint inside the step without running the finished job again, ending as the uninterrupted
    run), then what the resumed run wrote: rates over whole steps and the log's events."""
    from cuco_bench.testing import check_mid_step_resume

    overrides, steps = plan(algo)
    log = tmp_path / "campaign.log"
    here = check_mid_step_resume(algo, "climber", overrides, budget=steps, results=tmp_path, log=str(log))
    # a step's rate is over its whole wall time, the part before the kill included
    rows = RunDir(here).read_progress()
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
    assert run_job(ref).status == "finished"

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
    assert out.status == "finished", out
    assert_same_run(ref, here)


@pytest.mark.parametrize("algo", ["cuco", "ga"])
def test_a_run_paused_by_stop_after_continues_to_the_uninterrupted_runs_end(algo, tmp_path, monkeypatch):
    """``--stop-after N`` (a departure study's 300 iterations): the run stops after its step N,
    checkpointed and unfinished (no summary), says so, stays paused when asked again, and a later
    resume without it ends with the uninterrupted run's numbers."""
    kw = far_apart_checkpoints(algo, monkeypatch)
    ref, here = finished_and_paused(tmp_path, kw)
    rd = RunDir(here.path)
    assert not rd.summary_path.exists() and len(rd.read_progress()) == 1
    assert RunDir(here.path).load_latest_checkpoint()["step"] == 1
    again = Job(results=str(tmp_path / "here"), stop_after=1, resume=True, **kw)
    assert run_job(again).text == "paused at step 1" and len(rd.read_progress()) == 1
    out = run_job(Job(results=str(tmp_path / "here"), resume=True, **kw))
    assert out.status == "finished", out
    assert_same_run(ref, here)


def test_a_jobs_numbers_do_not_depend_on_the_threads_it_was_started_with(tmp_path, monkeypatch):
    """A job runs its networks on one torch thread wherever it runs (inline for --jobs 1 on a
    many-core machine, or in a pool worker), so its numbers are the same either way: on two threads
    a product's sums come out in another order and the next updates drift apart."""
    import torch

    monkeypatch.setattr(jobs, "job_budget", lambda cls, task, scale, config: 2 * 4 * 512)
    kw = dict(task="climber", algo="cuco", seed=0, scale="smoke", overrides={"num_steps": "512"}, checkpoint_interval=0)
    before = torch.get_num_threads()
    rows = []
    try:
        for threads in (1, 2):
            torch.set_num_threads(threads)
            job = Job(results=str(tmp_path / f"threads-{threads}"), **kw)
            assert run_job(job).status == "finished"
            assert torch.get_num_threads() == threads  # restored after the job
            rows.append(rows_without_timing(RunDir(job.path)))
    finally:
        torch.set_num_threads(before)
    assert rows[0] == rows[1]


# ---- a run resumes only from its own state (issue 28, property 3)


def files_of(path):
    return {str(p.relative_to(path)): p.read_bytes() for p in sorted(path.rglob("*")) if p.is_file()}


def test_checkpoints_carry_the_runs_identity(tmp_path, monkeypatch):
    import torch

    from cuco_bench.jobs import job_config
    from cuco_bench.store import run_identity

    kw = small_job_kw(monkeypatch)
    job = Job(results=str(tmp_path), stop_after=1, **kw)
    assert run_job(job).text == "paused at step 1"
    rd = RunDir(job.path)
    ident = run_identity(json.loads(rd.config_path.read_text()))
    assert ident == run_identity(job_config(job))
    for path in rd.checkpoints():
        raw = torch.load(path, weights_only=True)
        assert raw["identity"] == {"run": ident, "step": int(path.stem.split("-")[1])}, path
    other = dict(json.loads(rd.config_path.read_text()), seed=1)
    assert run_identity(other) != ident


def test_a_run_directory_that_lost_its_config_and_progress_does_not_keep_the_old_checkpoints(tmp_path, monkeypatch):
    """The old checkpoints are another run's, as far as anyone can tell: the run is refused (naming the
    directory) and nothing is touched; --restart starts it over, with only its own checkpoints."""
    from cuco_bench.jobs import plan_jobs

    kw = small_job_kw(monkeypatch)
    ref, job = finished_and_paused(tmp_path, kw)
    rd = RunDir(job.path)
    rd.config_path.unlink()
    rd.progress_path.unlink()
    before = files_of(rd.ckpt_dir)
    with pytest.raises(ValueError, match="no config.json") as info:
        plan_jobs(
            [kw["algo"]],
            [kw["task"]],
            [0],
            RunOptions(scale="smoke", results=str(tmp_path / "here"), overrides=kw["overrides"]),
        )
    assert str(rd.path) in str(info.value) and "--restart" in str(info.value) and "\n" not in str(info.value)
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "cuco_bench",
            "run",
            "--algo",
            kw["algo"],
            "--task",
            kw["task"],
            "--scale",
            "smoke",
            "--results",
            str(tmp_path / "here"),
            "--no-progress",
            "--resume",
            *[f"--set={k}={v}" for k, v in kw["overrides"].items()],
        ],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 2 and r.stderr.startswith("cuco-bench: error: run ") and "no config.json" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr
    out = run_job(Job(results=str(tmp_path / "here"), **kw))
    assert out.status == "error" and str(rd.path) in out.message and "--restart" in out.message, out
    out = run_job(Job(results=str(tmp_path / "here"), resume=True, **kw))
    assert out.status == "error" and "no config.json" in out.message, out
    assert files_of(rd.ckpt_dir) == before and not rd.config_path.exists() and not rd.progress_path.exists()
    plan_jobs(
        [kw["algo"]],
        [kw["task"]],
        [0],
        RunOptions(scale="smoke", results=str(tmp_path / "here"), overrides=kw["overrides"], restart=True),
    )
    out = run_job(Job(results=str(tmp_path / "here"), restart=True, **kw))
    assert out.status == "finished", out
    assert_same_run(ref, job)
    assert rd.load_latest_checkpoint()["n_rows"] == len(rd.read_progress())


def test_resume_refuses_another_runs_checkpoints(tmp_path, monkeypatch):
    """Seed 0's checkpoints copied into seed 1's run (same step, matching progress rows): not resumed."""
    import shutil as sh

    kw = small_job_kw(monkeypatch)
    a = Job(results=str(tmp_path), stop_after=1, **kw)
    b = Job(results=str(tmp_path), stop_after=1, **{**kw, "seed": 1})
    assert run_job(a).text == run_job(b).text == "paused at step 1"
    rb = RunDir(b.path)
    sh.rmtree(rb.ckpt_dir)
    sh.copytree(RunDir(a.path).ckpt_dir, rb.ckpt_dir)
    progress = rb.progress_path.read_bytes()
    seen = Warnings()
    out = run_job(Job(results=str(tmp_path), resume=True, **{**kw, "seed": 1}), reporters=[seen])
    assert out.status == "error" and "none of its checkpoints can be read" in out.message, out
    assert all(p.name in out.message for p in rb.checkpoints()) and "\n" not in out.message
    assert seen.messages and all("another run's" in w for w in seen.messages), seen.messages
    assert rb.progress_path.read_bytes() == progress and not rb.summary_path.exists()


def test_resume_with_no_readable_checkpoint_stops_and_names_them(tmp_path, monkeypatch):
    """Every checkpoint damaged: --resume stops with one line naming them (it used to start over from
    step 0, silently); --restart starts over on purpose."""
    kw = small_job_kw(monkeypatch)
    ref, job = finished_and_paused(tmp_path, kw)
    rd = RunDir(job.path)
    assert len(rd.checkpoints()) == 2
    for p in rd.checkpoints():
        p.write_bytes(p.read_bytes()[:100])
    kept = files_of(rd.path / "checkpoints"), rd.progress_path.read_bytes()
    seen = Warnings()
    out = run_job(Job(results=str(tmp_path / "here"), resume=True, **kw), reporters=[seen])
    assert out.status == "error", out
    msg = out.message
    assert "none of its checkpoints can be read" in msg and "--restart" in msg and "\n" not in msg, msg
    assert all(p.name in msg for p in rd.checkpoints()) and str(rd.ckpt_dir) in msg, msg
    assert "falling back to the previous one" in seen.messages[0] and "falling back" not in seen.messages[-1], (
        seen.messages
    )
    assert (files_of(rd.path / "checkpoints"), rd.progress_path.read_bytes()) == kept
    out = run_job(Job(results=str(tmp_path / "here"), restart=True, **kw))
    assert out.status == "finished", out
    assert_same_run(ref, job)


def test_a_checkpoint_without_its_identity_is_not_resumed_from(tmp_path, monkeypatch):
    """A checkpoint with an intact checksum but no identity (which run and step it holds) is refused as
    damaged, naming why: --resume stops with one line rather than run on from a checkpoint of no known run."""
    import hashlib
    import io

    import torch

    kw = small_job_kw(monkeypatch)
    _, job = finished_and_paused(tmp_path, kw)
    rd = RunDir(job.path)
    for p in rd.checkpoints():
        raw = torch.load(p, weights_only=True)
        raw.pop("identity")
        buf = io.BytesIO()
        torch.save(raw, buf)
        p.write_bytes(buf.getvalue())
        p.with_suffix(".sha256").write_text(hashlib.sha256(buf.getvalue()).hexdigest())
    progress = rd.progress_path.read_bytes()
    seen = Warnings()
    out = run_job(Job(results=str(tmp_path / "here"), resume=True, **kw), reporters=[seen])
    assert out.status == "error" and "none of its checkpoints can be read" in out.message, out
    assert "its identity is not a cuco-bench checkpoint's" in out.message and "\n" not in out.message, out
    assert seen.messages and all("is damaged: its identity" in w for w in seen.messages), seen.messages
    assert rd.progress_path.read_bytes() == progress and not rd.summary_path.exists()


def test_a_run_resumed_after_its_last_step_records_its_best_train_score_as_a_number(tmp_path, monkeypatch):
    """Killed in its final test, after its last step's checkpoint: the resumed run's progress rows all
    come back from progress.csv (text), and summary.json's best_train_score was a string."""
    kw = small_job_kw(monkeypatch)
    ref = Job(results=str(tmp_path / "ref"), **kw)
    assert run_job(ref).status == "finished"
    real = runner.test_controller

    def killed(*a, **k):
        raise Killed

    monkeypatch.setattr(runner, "test_controller", killed)
    here = Job(results=str(tmp_path / "here"), **kw)
    with pytest.raises(Killed):
        run_job(here)
    monkeypatch.setattr(runner, "test_controller", real)
    assert run_job(Job(results=str(tmp_path / "here"), resume=True, **kw)).status == "finished"
    s = json.loads(RunDir(here.path).summary_path.read_text())
    assert isinstance(s["best_train_score"], float), s["best_train_score"]
    assert_same_run(ref, here)


def test_a_failed_job_whose_traceback_cannot_be_written_still_says_what_failed(tmp_path, monkeypatch):
    """A full disk fails the job, then the write of its error.txt too: the job's outcome still names the
    error (it was an unnamed OSError out of the runner, and an empty error.txt)."""
    kw = small_job_kw(monkeypatch)

    class Broken(Reporter):
        def step(self, run, row):
            raise RuntimeError("something broke")

    job = Job(results=str(tmp_path), **kw)
    (job.path / "error.txt").mkdir(parents=True)  # error.txt cannot be written
    out = run_job(job, reporters=[Broken()])
    assert out.status == "failed" and "RuntimeError: something broke" in out.message, out
    assert "error.txt" in out.message and "could not" in out.message, out


def test_a_run_killed_between_a_checkpoints_two_files_leaves_none_that_reads_as_damaged(tmp_path, monkeypatch):
    """A checkpoint is two files (the payload and its checksum): a SIGKILL between their writes must not
    leave a checkpoint without its checksum, which would read as damaged, and a run whose only checkpoint
    it was could not resume (found by the SIGKILL test of tests/test_runner.py, killing as the first
    checkpoint appeared)."""
    import cuco_bench.store as store

    rd = RunDir(tmp_path / "run")
    rd.path.mkdir(parents=True)
    rd.save_checkpoint(1, {"x": 1}, run_id="run")
    real = store.atomic_write_bytes
    writes = []

    def killed_after_the_first(path, data):
        if writes:
            raise Killed  # the process dies here: the second file is never written
        writes.append(path)
        real(path, data)

    monkeypatch.setattr(store, "atomic_write_bytes", killed_after_the_first)
    with pytest.raises(Killed):
        rd.save_checkpoint(2, {"x": 2}, run_id="run")
    monkeypatch.setattr(store, "atomic_write_bytes", real)
    problems = []
    assert rd.load_latest_checkpoint(warn=problems.append, required=True)["x"] == 1 and not problems


def test_a_run_says_on_which_machine_each_part_ran_and_warns_when_it_moves(tmp_path, monkeypatch):
    """machines.jsonl: a line per start and resume (the step it went on from, the CPU, the libraries);
    a resume on another CPU or libraries than the last part's is a warning, in the log too."""
    from cuco_bench import provenance

    kw = small_job_kw(monkeypatch)
    log = tmp_path / "run.log"
    job = Job(results=str(tmp_path), stop_after=1, log=str(log), **kw)
    assert run_job(job).text == "paused at step 1"
    lines = provenance.read(job.path)
    here = provenance.environment()
    assert [(x["event"], x["step"]) for x in lines] == [("start", 0)]
    assert {k: lines[0][k] for k in here} == here and here["torch"] and here["cpu"]
    # the last part ran elsewhere: the resume says so, and what changed
    lines[0]["cpu"], lines[0]["numba"] = "Other CPU", "0.1"
    (job.path / provenance.FILE).write_text(json.dumps(lines[0]) + "\n")
    seen = Warnings()
    assert run_job(Job(results=str(tmp_path), resume=True, log=str(log), **kw), reporters=[seen]).status == "finished"
    assert len(seen.messages) == 1 and seen.messages[0].startswith("resumed on another machine or libraries")
    lines = provenance.read(job.path)
    assert [(x["event"], x["step"]) for x in lines] == [("start", 0), ("resume", 1)]
    assert {k: lines[1][k] for k in here} == here
    warning = next(line for line in log.read_text().splitlines() if "warning:" in line)
    assert "cpu 'Other CPU' -> " in warning and "numba '0.1' -> " in warning and "from step 1 on" in warning
    # the same machine again: a line, no warning
    assert provenance.record(job.path, 2, "resume") is None and len(provenance.read(job.path)) == 3
