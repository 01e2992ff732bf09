"""The committed campaign's queue and runs: every run resumes with today's code, holds what its reports
read, ran its scale's defaults, and the pre-registered decision reads its rows."""

import json
import shutil

import pytest
import torch

from cuco_bench import tensorboard as tb
from cuco_bench.cli import main
from cuco_bench.queue.entries import parse_queue
from cuco_bench.reports.campaign_runs import read_run, train_window
from cuco_bench.reports.decision import SEEDS, WINDOW, run_values
from cuco_bench.reports.decision import main as decision_main
from cuco_bench.reports.departures import SINGLE_SETTINGS
from cuco_bench.jobs import Job, check_run_dir, job_config
from cuco_bench.runner import JobRun
from cuco_bench.store import RunDir, run_identity
from cuco_bench.results import load_runs


def test_the_committed_campaign_queue_is_valid(campaign):
    entries = parse_queue(campaign / "queue")
    assert any(e.key == "pusher/cuco/seed-0" and e.stop_after == 300 for e in entries)
    assert any(e.algo == "cuco+corrected" for e in entries)
    # BO at the paper's budget is in the queue, two seeds
    assert {e.seed for e in entries if e.algo == "bo" and e.scale == "paper"} == {0, 1}


def test_an_unfinished_committed_run_resumes_from_its_last_checkpoint(campaign, tmp_path):
    """A copy of every unfinished paper-scale run opens on its last checkpoint, its rows cut there."""
    dirs = sorted(d for d in (campaign / "paper").glob("*/*/seed-*") if RunDir(d).checkpoints())
    assert dirs
    for src in dirs:
        task, algo, seed = src.parts[-3], src.parts[-2], int(src.name[5:])
        job = Job(task, algo, seed, scale="paper", results=str(tmp_path / src.relative_to(campaign).parts[0]), resume=True)
        shutil.copytree(src, job.path, ignore=shutil.ignore_patterns(".lock", ".*.tmp"))  # as a clone has it
        config = job_config(job)
        assert check_run_dir(job, config) == "resume", src
        run = JobRun(job, [])
        try:
            run.open("resume", config)
            last = max(int(p.stem.split("-")[1]) for p in RunDir(src).checkpoints())
            assert run.resumed_at == last and len(run.rows) == last, src
        finally:
            run.close()


@pytest.mark.parametrize("run", ["paper/pusher/cuco/seed-0", "paper/pusher/cuco+corrected/seed-0"])
def test_a_committed_run_has_todays_settings_and_refuses_others(run, campaign, tmp_path):
    """A committed run's config.json holds the settings today's code gives it, so it resumes; asked for
    another setting, it is refused, naming it."""
    src = campaign / run
    recorded = json.loads((src / "config.json").read_text())
    dst = tmp_path / run
    dst.mkdir(parents=True)
    for name in ("config.json", "progress.csv"):
        shutil.copy(src / name, dst / name)
    scale, task, algo, seed = run.split("/")
    job = Job(task, algo, int(seed[5:]), scale=scale, results=str(tmp_path), resume=True)
    config = job_config(job)
    assert config["algo_config"] == recorded["algo_config"]
    assert check_run_dir(job, config) == "resume"
    job.overrides = {"adam_eps": "1e-6"}
    with pytest.raises(ValueError, match=r"other settings \(adam_eps="):
        check_run_dir(job, job_config(job))


def test_every_committed_checkpoint_carries_its_runs_identity(campaign):
    """Each checkpoint kept (the latest, and CuCo's stage ends) holds the identity of its run's
    config.json and the step its name says, so none resumes a run of other settings."""
    found = sorted(campaign.rglob("checkpoints/*.pt")) + sorted(campaign.rglob("stage-ends/*.pt"))
    assert found
    for path in found:
        config = json.loads((path.parents[1] / "config.json").read_text())
        identity = torch.load(path, map_location="cpu", weights_only=True).get("identity")
        assert identity == {"run": run_identity(config), "step": int(path.stem.split("-")[1])}, path


def test_the_committed_runs_are_of_their_scales_defaults(campaign):
    """Every committed run ran its scale's defaults, but for the departure study's single-setting runs,
    each in its own folder with its one correction; a retired variant's (corrected-v0) cannot be checked,
    and says so."""
    runs = load_runs(campaign)
    allowed = {folder: " ".join(sorted(sets.split())) for folder, sets in SINGLE_SETTINGS.values()}
    assert len(runs)
    for d, settings in zip(runs["run_dir"], runs["settings"]):
        folder = type(campaign)(d).resolve().relative_to(campaign).parts[0]
        assert settings == allowed.get(folder, ""), (d, settings)
    unchecked = set(runs[~runs["settings_checked"]]["algo"])
    assert all(a.endswith("+corrected-v0") for a in unchecked)


def test_the_committed_finished_runs_hold_what_reports_them(campaign):
    """A finished run holds its config, progress rows, summary, best body and controller (at paper scale:
    most small runs were committed without their controllers) and no checkpoint."""
    dirs = sorted(p.parent for p in campaign.rglob("config.json") if (p.parent / "progress.csv").exists())
    assert len(dirs) > 100
    for d in dirs:
        rd = RunDir(d)
        names = {p.name for p in d.iterdir()}
        if rd.is_finished():
            keeps_body = (
                json.loads(rd.summary_path.read_text()).get("best_body") is not None
                and d.relative_to(campaign).parts[0] == "paper"
            )
            assert {"config.json", "progress.csv", "summary.json"} <= names, d
            assert not keeps_body or {"best_body.json", "best_controller.pt"} <= names, d
            assert not rd.checkpoints(), f"{d} is finished but keeps its checkpoints"


def test_the_pre_registered_cuco_decision_reads_the_committed_runs(campaign, capsys):
    """``python -m cuco_bench.reports.decision`` on the committed campaign: the study's values as the
    runs' rows give them, every official seed's, and the decision or what it waits for."""
    values = run_values(campaign)
    assert values["walker"]["cuco"][0] == train_window(read_run(campaign / "paper/walker/cuco/seed-0"), WINDOW)
    assert values["pusher"]["cuco+corrected"][0] == train_window(
        read_run(campaign / "study/paper/pusher/cuco+corrected/seed-0"), WINDOW
    )
    assert all(values[t][v][s] is not None for t in SEEDS for v in values[t] for s in (0, 1))
    assert decision_main(["--results", str(campaign)]) == 0
    out = capsys.readouterr().out
    assert "| walker | `cuco` | 0: " in out and "101: 3.10" in out and "107: 1.63" in out
    assert "Decision: " in out or "No decision yet" in out


def test_export_tb_of_a_committed_run_writes_one_event_per_row(campaign, tmp_path, capsys):
    src = campaign / "paper" / "pusher" / "ga+corrected" / "seed-0"
    out = tmp_path / "tb"
    before = (src / tb.EVENT_FILE).stat().st_mtime if (src / tb.EVENT_FILE).exists() else None
    assert main(["export-tb", str(src), "--out", str(out)]) == 0
    after = (src / tb.EVENT_FILE).stat().st_mtime if (src / tb.EVENT_FILE).exists() else None
    assert before == after  # with --out the campaign's folder is not written
    rows = RunDir(src).read_progress()
    got = tb.read_events(out)
    assert {"progress/scores", "progress/population_fitness"} <= set(got["histograms"])
    steps = [int(float(r["env_steps"])) for r in rows]
    assert max(len(points) for points in got["scalars"].values()) == len(steps)  # one event per row
    for tag, points in got["scalars"].items():
        assert {s for s, _ in points} <= set(steps), tag
    capsys.readouterr()
    assert main(["tensorboard", str(tmp_path), "--print", "--port", "7007"]) == 0
    assert "1 run(s) with an event file" in capsys.readouterr().out
