"""No file cuco-bench reads can run code: crafted pickles through every entry point that loads one.

Each crafted file is a ``torch.save`` of objects whose unpickling would create a marker file (through
``builtins.open`` and through ``os.system``); a loader with ``weights_only=False`` would run them. Every
entry point must leave the markers absent and say clearly what is wrong (or, for a checkpoint, report
it as damaged and fall back).
"""

import hashlib
import io
import json
import os
import re
import shlex
import subprocess
import sys

import pytest
import torch

W5 = [[1, 1, 1, 1, 1], [3, 3, 2, 3, 3], [3, 3, 2, 3, 3], [4, 4, 0, 4, 4], [4, 4, 0, 4, 4]]


class OpensAFile:
    def __init__(self, path):
        self.path = str(path)

    def __reduce__(self):
        return (open, (self.path, "w"))


class RunsAShellCommand:
    def __init__(self, path):
        self.path = str(path)

    def __reduce__(self):
        return (os.system, (f"touch {shlex.quote(self.path)}",))


def outcome(fn, *args, **kwargs):
    """What ``fn`` returned, or the exception it raised (the markers are checked before the outcome)."""
    try:
        return fn(*args, **kwargs)
    except Exception as exc:  # noqa: BLE001
        return exc


@pytest.fixture
def evil(tmp_path):
    """``evil(path, **fields)`` writes a crafted file; ``evil.markers`` are the files it would create."""
    markers = [tmp_path / "opened-by-pickle", tmp_path / "touched-by-pickle"]

    def write(path, **fields):
        payload = {**fields, "x": OpensAFile(markers[0]), "y": [RunsAShellCommand(markers[1])]}
        torch.save(payload, path)
        return path

    write.markers = markers
    write.untouched = lambda: not any(m.exists() for m in markers)
    return write


def test_the_crafted_file_would_run_code(evil, tmp_path):
    path = evil(tmp_path / "evil.pt", format="cuco-bench-controller/1")
    torch.load(path, weights_only=False)  # what every loader did before
    assert all(m.exists() for m in evil.markers)


@pytest.mark.parametrize("fmt", ["cuco-bench-controller/1", "cuco-bench-cuco/2", None])
def test_controller_loaders_refuse_crafted_files(evil, tmp_path, fmt):
    from cuco_bench.rl.controller import MLPController, load_any_controller, load_controller

    path = evil(tmp_path / "evil.pt", **({"format": fmt} if fmt else {}))
    for load in (MLPController.load, load_controller, load_any_controller):
        err = outcome(load, path)
        assert evil.untouched(), f"{load.__qualname__} ran the crafted file's code"
        assert isinstance(err, ValueError) and re.search(r"evil\.pt.*could not be read", str(err)), err
        assert "\n" not in str(err)


def test_controller_loaders_still_read_real_files(tmp_path):
    from cuco_bench.rl.controller import ControllerResult, MLPController, load_any_controller, save_controller
    from cuco_bench.rl.policy import MLPActorCritic

    p = MLPActorCritic(74, 16)
    res = ControllerResult(
        task="Walker-v0",
        body=W5,
        fitness=1.0,
        best_update=1,
        policy_spec=p.spec(),
        state_dict=p.state_dict(),
        obs_norm={"mean": [0.0] * 74, "var": [1.0] * 74, "count": 5.0},
        env_steps=1,
        eval_steps=1,
    )
    path = save_controller(res, tmp_path / "c.pt")
    c = load_any_controller(path)
    assert isinstance(c, MLPController) and c(torch.zeros(1, 74).numpy()).shape == (1, 16)
    torch.save({"format": "something-else/1", "w": torch.zeros(1)}, tmp_path / "other.pt")
    with pytest.raises(ValueError, match="is not a controller file cuco-bench knows"):
        load_any_controller(tmp_path / "other.pt")
    with pytest.raises(ValueError, match="is not a cuco-bench controller file"):
        MLPController.load(tmp_path / "other.pt")


def test_rollout_command_refuses_a_crafted_controller(evil, tmp_path, capsys):
    from cuco_bench.cli import main

    path = evil(tmp_path / "evil.pt", format="cuco-bench-controller/1")
    rc = outcome(main, ["rollout", "--task", "walker", "--controller", str(path)])
    assert evil.untouched(), "cuco-bench rollout --controller ran the crafted file's code"
    err = capsys.readouterr().err.strip()
    assert rc == 2 and err.startswith("cuco-bench: error: controller file") and "evil.pt" in err and "\n" not in err
    # and as a user runs it
    r = subprocess.run(
        [sys.executable, "-m", "cuco_bench", "rollout", "--task", "walker", "--controller", str(path), "--json"],
        capture_output=True,
        text=True,
    )
    assert evil.untouched()
    assert r.returncode == 2 and "could not be read" in r.stderr and r.stdout == ""


def test_show_command_refuses_a_crafted_controller(evil, tmp_path, capsys):
    from cuco_bench.cli import main

    run = tmp_path / "results" / "smoke" / "walker" / "ga" / "seed-0"
    run.mkdir(parents=True)
    (run / "config.json").write_text(
        json.dumps({"task": "walker", "algo": "ga", "seed": 0, "scale": "smoke", "budget": 1000})
    )
    (run / "summary.json").write_text(
        json.dumps(
            {
                "status": "finished",
                "final_score": 1.0,
                "test_returns": [1.0] * 5,
                "env_steps": 1000,
                "overshoot": 0,
                "units": 1,
                "wall_time": 1.0,
                "best_body": W5,
            }
        )
    )
    (run / "best_body.json").write_text(json.dumps(W5))
    evil(run / "best_controller.pt", format="cuco-bench-controller/1")
    rc = outcome(main, ["show", str(run), "--out", str(tmp_path)])
    assert evil.untouched(), "cuco-bench show ran the crafted file's code"
    err = capsys.readouterr().err.strip()
    assert rc == 2 and "best_controller.pt" in err and "could not be read" in err and "\n" not in err


def _plant_checkpoint(rd, step, data: bytes):
    path = rd.ckpt_dir / f"ckpt-{step:06d}.pt"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(data)
    path.with_suffix(".sha256").write_text(hashlib.sha256(data).hexdigest())
    return path


def test_a_crafted_checkpoint_with_a_matching_checksum_is_reported_and_skipped(evil, tmp_path):
    from cuco_bench.store import RunDir

    rd = RunDir(tmp_path / "run")
    rd.save_checkpoint(1, {"algo": {"seen": [], "evaluated": 0}, "step": 1}, run_id="run")
    bad = _plant_checkpoint(rd, 2, evil(tmp_path / "evil.pt", algo={}, step=2).read_bytes())
    warnings = []
    payload = outcome(rd.load_latest_checkpoint, warn=warnings.append)
    assert evil.untouched(), "loading the checkpoint ran the crafted file's code"
    assert payload == {"algo": {"seen": [], "evaluated": 0}, "step": 1}  # the previous, intact one
    assert len(warnings) == 1 and str(bad) in warnings[0] and "damaged" in warnings[0]
    # a plain file that is not a checkpoint, or has no format tag, is not resumed from
    for step, plain in ((5, {"format": "cuco-bench-controller/1", "algo": {}}), (6, {"algo": {}, "step": 6})):
        other = io.BytesIO()
        torch.save(plain, other)
        _plant_checkpoint(rd, step, other.getvalue())
        assert rd.load_latest_checkpoint(warn=warnings.append) == {"algo": {"seen": [], "evaluated": 0}, "step": 1}
        assert any(f"ckpt-00000{step}.pt is damaged: it is not a cuco-bench checkpoint" in w for w in warnings)
    # a payload that is not plain data is refused when it is written, not found out at resume
    import numpy as np

    with pytest.raises(TypeError, match=r"checkpoint\['algo'\]\['bodies'\]\[0\] is a numpy.ndarray"):
        rd.save_checkpoint(3, {"algo": {"bodies": [np.zeros(2)]}}, run_id="run")


def test_resume_with_a_crafted_checkpoint_never_runs_it(evil, tmp_path):
    from cuco_bench.atomic import atomic_write_json
    from cuco_bench.jobs import TEST_EPISODES, Job
    from cuco_bench.registry import resolve_algorithm, resolve_task
    from cuco_bench.runner import run_job
    from cuco_bench.scales import budget
    from cuco_bench.store import RunDir

    job = Job("walker", "random-search", 0, scale="smoke", results=str(tmp_path / "results"), resume=True)
    cls, task = resolve_algorithm(job.algo), resolve_task(job.task)
    rd = RunDir(job.path)
    atomic_write_json(
        rd.config_path,
        {  # what run_job wrote when the run started
            "task": job.task,
            "task_id": f"cuco_bench/{task.world}",
            "algo": job.algo,
            "seed": job.seed,
            "scale": job.scale,
            "budget": budget(task, job.scale),
            "algo_config": cls.Config.preset(job.scale).to_dict(),
            "test_episodes": TEST_EPISODES,
        },
    )
    bad = _plant_checkpoint(
        rd, 1, evil(tmp_path / "evil.pt", algo={}, spent=0, units=0, step=1, wall_time=0.0, n_rows=0).read_bytes()
    )
    warnings = []

    class Stop(Exception):
        pass

    from cuco_bench.reporters import Reporter

    class Watch(Reporter):
        def warning(self, run, message):
            warnings.append(message)

        def start(self, run, info):
            raise Stop("the run started: enough")  # it starts afresh; no need to train anything

    out = run_job(job, reporters=[Watch()])
    assert evil.untouched(), "resuming the run ran the crafted checkpoint's code"
    # its only checkpoint unreadable, the run stops and says so (it used to start over from step 0)
    assert out.status == "error" and "none of its checkpoints can be read" in out.message, out
    assert bad.name in out.message and "--restart" in out.message
    assert len(warnings) == 1 and str(bad) in warnings[0] and "damaged" in warnings[0]
