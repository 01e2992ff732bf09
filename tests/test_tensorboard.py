"""TensorBoard event files: what a run writes live (and after a kill and a resume), and what
``cuco-bench export-tb`` writes from a progress.csv, read back with the tensorboard package's readers,
hold progress.csv's numbers, one event per row, with env steps on the x axis."""

import dataclasses
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from small_runs import plan

import cuco_bench.jobs as jobs
from cuco_bench import tensorboard as tb
from cuco_bench.cli import main
from cuco_bench.jobs import Job
from cuco_bench.runner import run_job
from cuco_bench.store import RunDir
from cuco_bench.testing import KillAfter, Killed


def expected(rows):
    """progress.csv's numbers, parsed here on their own: {tag: [(x, value)]} of every numeric column and
    {tag: [(x, list)]} of every column of number lists, x = the row's env steps."""
    scalars, lists = {}, {}
    for r in rows:
        x = int(float(r["env_steps"]))
        for col, v in r.items():
            if col == "env_steps" or v in ("", None):
                continue
            try:
                number = float(v)
            except ValueError:
                parsed = json.loads(v) if v.startswith("[") else None
                if parsed and all(isinstance(e, (int, float)) for e in parsed):
                    lists.setdefault(tb.tag(col), []).append((x, parsed))
                continue
            scalars.setdefault(tb.tag(col), []).append((x, number))
    return scalars, lists


def raw_steps(path):
    """The step of every event in the file, in file order, as the tensorboard package's loader reads it
    (the accumulator would hide a repeated step: it purges out-of-order events)."""
    from tensorboard.backend.event_processing.event_file_loader import EventFileLoader

    return [e.step for e in EventFileLoader(str(path)).Load() if e.HasField("summary")]


def assert_events_hold_progress(run_dir):
    rows = RunDir(run_dir).read_progress()
    assert rows
    scalars, lists = expected(rows)
    got = tb.read_events(run_dir)
    assert raw_steps(Path(run_dir) / tb.EVENT_FILE) == [int(float(r["env_steps"])) for r in rows]
    assert set(got["scalars"]) == set(scalars)
    for tag, points in scalars.items():
        assert [s for s, _ in got["scalars"][tag]] == [s for s, _ in points], tag
        # TensorBoard's scalars are float32
        assert [v for _, v in got["scalars"][tag]] == [float(np.float32(v)) for _, v in points], tag
    assert set(got["histograms"]) == set(lists)
    for tag, points in lists.items():
        assert [s for s, _ in got["histograms"][tag]] == [s for s, _ in points], tag
        for (_, h), (_, values) in zip(got["histograms"][tag], points):
            assert h.num == len(values) and h.min == min(values) and h.max == max(values)
            assert h.sum == pytest.approx(sum(values), abs=1e-9) and sum(h.bucket) == len(values)
    return got


def kw_of(algo, monkeypatch):
    overrides, steps = plan(algo)
    monkeypatch.setattr(jobs, "job_budget", lambda cls, task, scale, config: steps)
    return dict(task="climber", algo=algo, seed=0, scale="smoke", overrides=overrides, checkpoint_interval=0)


@pytest.mark.parametrize("algo", ["ga", "cuco"])
def test_a_runs_event_file_holds_its_progress_csv_also_after_a_kill_and_resume(algo, tmp_path, monkeypatch):
    kw = kw_of(algo, monkeypatch)
    ref = Job(results=str(tmp_path / "ref"), **kw)
    assert run_job(ref).status == "finished"
    whole = assert_events_hold_progress(ref.path)
    assert {"score/best_score", "time/steps_per_s", "progress/step"} <= set(whole["scalars"])
    if algo == "cuco":
        assert {
            "score/train_score",
            "score/design_success",
            "ppo/entropy",
            "ppo/approx_kl",
            "time/rollout_s",
            "time/update_s",
        } <= set(whole["scalars"])
    else:
        assert "progress/scores" in whole["histograms"]  # every robot's score of a generation

    job = Job(results=str(tmp_path / "here"), **kw)
    with pytest.raises(Killed):  # step 2's row (and event) written, its checkpoint not: resumes after step 1
        run_job(job, reporters=[KillAfter(2)])
    assert raw_steps(job.path / tb.EVENT_FILE)[-1] == int(RunDir(job.path).read_progress()[1]["env_steps"])
    assert run_job(Job(results=str(tmp_path / "here"), resume=True, **kw)).status == "finished"
    again = assert_events_hold_progress(job.path)
    assert list(job.path.glob("*tfevents*")) == [job.path / tb.EVENT_FILE]  # one event file per run
    # the resumed run's numbers are the uninterrupted run's, timings apart
    timing = {tb.tag(c) for c in ("wall_time", "steps_per_s", "rollout_s", "update_s")}
    assert {t: v for t, v in again["scalars"].items() if t not in timing} == {
        t: v for t, v in whole["scalars"].items() if t not in timing
    }


def test_no_tensorboard_and_no_package_write_no_event_file(tmp_path, monkeypatch):
    kw = kw_of("random-search", monkeypatch)
    off = Job(results=str(tmp_path / "off"), tensorboard=False, **kw)
    assert run_job(off).status == "finished"
    assert not list(off.path.glob("*tfevents*"))
    monkeypatch.setattr(tb, "available", lambda: False)
    missing = Job(results=str(tmp_path / "missing"), **kw)
    assert run_job(missing).status == "finished"
    assert not list(missing.path.glob("*tfevents*"))
    plan = ([kw["algo"]], [kw["task"]], [0])
    options = jobs.RunOptions(
        scale="smoke", results=str(tmp_path), overrides=kw["overrides"]
    )  # (settings its budget holds)
    assert jobs.plan_jobs(*plan, options)[0].tensorboard
    assert not jobs.plan_jobs(*plan, dataclasses.replace(options, tensorboard=False))[0].tensorboard


def test_export_tb_writes_the_live_files_numbers_from_progress_csv(tmp_path, monkeypatch, capsys):
    kw = kw_of("ga", monkeypatch)
    job = Job(results=str(tmp_path / "r"), **kw)
    assert run_job(job).status == "finished"
    live = tb.read_events(job.path)
    out = tmp_path / "exported"
    assert main(["export-tb", str(tmp_path / "r"), "--out", str(out)]) == 0
    exported = out / job.path.relative_to(tmp_path / "r")
    assert "1 event file(s)" in capsys.readouterr().out
    shutil.copy(job.path / "progress.csv", exported / "progress.csv")
    assert tb.read_events(exported)["scalars"] == live["scalars"]
    assert_events_hold_progress(exported)


def test_export_tb_and_tensorboard_refuse_a_folder_without_runs(tmp_path, capsys):
    assert main(["export-tb", str(tmp_path)]) == 2
    assert "no run directory" in capsys.readouterr().err
    assert main(["tensorboard", str(tmp_path / "nowhere"), "--print"]) == 2
    assert "no results folder" in capsys.readouterr().err
