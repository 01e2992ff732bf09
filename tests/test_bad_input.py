"""Bad input and a failing disk give one clear line (exit status 2 from the CLI), never a traceback, a
hang or a silently wrong result."""

from __future__ import annotations

import builtins
import errno
import json
import os
import re
import socket
import sys
from pathlib import Path

import numpy as np
import pytest
from cli_calls import W3, in_process, one_error_line
from waiting import COMMAND, run_awaited, wait_for_event, work_bound

from cuco_bench.atomic import WriteError, atomic_write_bytes, atomic_write_json
from cuco_bench.locks import LockedError
from cuco_bench.store import RunDir

ROOT = Path(__file__).resolve().parents[1]
# the work the tests below await, in work units (waiting.work_unit_s; COMMAND, a refused command's, is
# there too): about 1.5 times the most it measured on a 2-core machine (in brackets: alone; in make
# test-under-load, beside two busy processes); a wait's bound is waiting.MARGIN times it
RACE = 5  # two racers' 1000 trials at the stale locks (3.3; 0.5)
RACE_STEP = 1  # one trial of the other racer, awaited at the barrier: far less than a unit
FIFO_READ = 1  # a reader's read of a FIFO its writer has closed: far less than a unit (0.0; 0.0)
MAKE_DRY_RUN = 1  # make -n of one target: far less than a unit (0.0; 0.0)


def cli(*args, cwd=None):
    """``cuco-bench ARGS`` in a subprocess: (exit status, stdout, stderr)."""
    p = run_awaited(
        [sys.executable, "-m", "cuco_bench.cli", *map(str, args)],
        f"cuco-bench {' '.join(map(str, args))}",
        work_bound(COMMAND),
        cwd=cwd or ROOT,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )
    return p.returncode, p.stdout, p.stderr


# ---- 1. locks and full disks


@pytest.mark.parametrize(
    "content",
    [
        "",
        "   \n",
        "garbage",
        "\x00\xff\x10",
        f"{socket.gethostname()} notapid",
        f"{socket.gethostname()} 999999999",
        f"{socket.gethostname()} 0",
        f"{socket.gethostname()} 12 extra",
    ],
)
def test_a_lock_without_a_live_owner_is_reclaimed(tmp_path, content):
    rd = RunDir(tmp_path / "run")
    rd.path.mkdir()
    (rd.path / ".lock").write_bytes(content.encode("latin-1"))
    rd.lock()
    assert (rd.path / ".lock").read_text() == f"{socket.gethostname()} {os.getpid()}"
    assert not list(rd.path.glob(".*.tmp"))
    rd.unlock()


def test_a_live_or_foreign_lock_is_respected(tmp_path):
    rd = RunDir(tmp_path / "run")
    rd.path.mkdir()
    for holder in (f"{socket.gethostname()} {os.getpid()}", "some-other-host 12345"):
        (rd.path / ".lock").write_text(holder)
        with pytest.raises(LockedError, match="in use by another runner"):
            rd.lock()
        assert (rd.path / ".lock").read_text() == holder


def _take_locks(dirs, barrier, got, offset):
    """One racer: for each run directory, at the barrier with the other, take its lock, hold it until
    both have tried, and release it."""
    for i, d in enumerate(dirs):
        rd = RunDir(d)
        barrier.wait()
        try:
            rd.lock()
            got[offset + i] = 1
        except LockedError:
            got[offset + i] = 0
        barrier.wait()
        if got[offset + i]:
            rd.unlock()


@pytest.mark.concurrency
def test_two_runners_racing_for_a_stale_lock_never_both_get_it(tmp_path):
    """The stale-lock reclaim used to read the lock and then unlink whatever was there, which could be the
    lock the other runner had just taken: both got it in 3 of 800 trials (issue 28)."""
    import multiprocessing as mp

    trials = 1000
    dirs = [tmp_path / f"run-{i}" for i in range(trials)]
    for d in dirs:
        d.mkdir()
        (d / ".lock").write_text(f"{socket.gethostname()} 999999999")  # a runner that is gone
    ctx = mp.get_context("fork")
    barrier, got = ctx.Barrier(2, timeout=work_bound(RACE_STEP)), ctx.Array("b", 2 * trials, lock=False)
    racers = [ctx.Process(target=_take_locks, args=(dirs, barrier, got, k * trials)) for k in range(2)]
    for r in racers:
        r.start()
    try:
        wait_for_event(
            lambda: all(r.exitcode is not None for r in racers),
            f"the end of both racers' {trials} trials",
            work_bound(RACE),
            seen=lambda: f"exit codes {[r.exitcode for r in racers]}, {sum(got)} locks taken so far",
        )
    finally:
        for r in racers:  # (only when the test failed)
            if r.exitcode is None:
                r.kill()
            r.join()
    assert [r.exitcode for r in racers] == [0, 0]
    both = [i for i in range(trials) if got[i] and got[trials + i]]
    neither = [i for i in range(trials) if not got[i] and not got[trials + i]]
    assert not both, f"both runners held the lock in {len(both)} of {trials} trials"
    assert not neither, f"neither runner got the stale lock in {len(neither)} of {trials} trials"
    assert not [p for d in dirs for p in d.iterdir()], "a lock or a temporary file was left behind"


def _failing_open(code):
    real_open = builtins.open

    def fake_open(file, mode="r", *a, **k):
        f = real_open(file, mode, *a, **k)
        if "w" in mode and str(file).endswith(".tmp"):

            def write(_data):
                raise OSError(code, os.strerror(code))

            f.write = write
        return f

    return fake_open


def test_a_full_disk_gives_one_line_and_leaves_no_temporary_file(tmp_path, monkeypatch):
    monkeypatch.setattr(builtins, "open", _failing_open(errno.ENOSPC))
    target = tmp_path / "run" / "summary.json"
    with pytest.raises(WriteError) as info:
        atomic_write_json(target, {"a": 1})
    assert str(info.value) == f"no space left on {target}'s device"
    assert isinstance(info.value, ValueError) and isinstance(info.value, OSError)
    assert info.value.__cause__ is None and info.value.__suppress_context__
    assert not target.exists() and not list(target.parent.glob(".*.tmp"))
    # a lock on a full disk: the same line, no leftovers
    with pytest.raises(WriteError, match="no space left on .*\\.lock's device"):
        RunDir(tmp_path / "run").lock()
    assert not list((tmp_path / "run").glob(".*")), list((tmp_path / "run").iterdir())


def test_other_write_errors_give_the_os_message(tmp_path, monkeypatch):
    monkeypatch.setattr(builtins, "open", _failing_open(errno.EIO))
    target = tmp_path / "x.bin"
    with pytest.raises(WriteError, match=f"could not write {target}: Input/output error"):
        atomic_write_bytes(target, b"x")
    assert not list(tmp_path.glob(".*.tmp"))


def _device_copy(tmp_path, name, major, minor):
    """A character device like the system's (``/dev/null``: 1, 3; ``/dev/full``: 1, 7) made in the test's
    folder, so a wrong write replaces this one, never the real node; skipped where mknod is not allowed."""
    import stat

    node = tmp_path / name
    try:
        os.mknod(node, 0o666 | stat.S_IFCHR, os.makedev(major, minor))
    except (PermissionError, OSError) as exc:
        pytest.skip(f"cannot make a device node here: {exc}")
    return node


def test_train_out_to_a_device_writes_to_it_and_leaves_it_a_device(tmp_path, capsys):
    """``--out /dev/null`` discards: the node stays a character device (atomic_write renamed its temporary
    file over the node before); ``--out /dev/full`` fails with one line and leaves the node too."""
    import stat

    body = tmp_path / "b.json"
    body.write_text(json.dumps(W3))
    train = ("train", "--task", "walker", "--body", body, "--scale", "smoke", "--set", "num_updates=1", "--out")
    null = _device_copy(tmp_path, "null", 1, 3)
    rc, _, _ = in_process(capsys, *train, null)
    assert rc == 0 and stat.S_ISCHR(os.stat(null).st_mode)
    full = _device_copy(tmp_path, "full", 1, 7)
    with pytest.raises(WriteError, match=f"no space left on {full}'s device"):
        atomic_write_bytes(full, b"x" * 10)
    assert stat.S_ISCHR(os.stat(full).st_mode) and not list(tmp_path.glob(".*.tmp"))


@pytest.mark.concurrency
def test_an_output_fifo_gets_the_bytes_and_stays_a_fifo(tmp_path):
    import stat
    import threading

    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    got = []
    reader = threading.Thread(target=lambda: got.append(fifo.read_bytes()), daemon=True)
    reader.start()
    atomic_write_json(fifo, {"a": 1})
    wait_for_event(
        lambda: not reader.is_alive(), "the FIFO's reader at its end", work_bound(FIFO_READ), seen=lambda: f"read {got}"
    )
    assert json.loads(got[0]) == {"a": 1} and stat.S_ISFIFO(os.stat(fifo).st_mode)


def test_an_output_symlink_stays_a_link_and_its_target_gets_the_file(tmp_path):
    target = tmp_path / "data" / "real.json"
    target.parent.mkdir()
    target.write_text("old")
    link = tmp_path / "link.json"
    link.symlink_to(target)
    atomic_write_json(link, {"a": 2})
    assert link.is_symlink() and json.loads(target.read_text()) == {"a": 2}
    assert not list(tmp_path.rglob(".*.tmp"))


def test_an_output_socket_is_refused_with_one_line(tmp_path):
    sock_path = tmp_path / "s.sock"
    server = socket.socket(socket.AF_UNIX)
    try:
        server.bind(str(sock_path))
        with pytest.raises(
            WriteError, match=f"will not write {sock_path}: it is a socket; give the name of a regular file"
        ):
            atomic_write_bytes(sock_path, b"x")
    finally:
        server.close()


# ---- 2. tracebacks where a line is due


def test_a_body_path_that_is_a_directory(tmp_path, capsys):
    from cuco_bench.bodies import load_body

    with pytest.raises(ValueError, match="is a directory"):
        load_body(tmp_path)
    rc, _, err = in_process(capsys, "rollout", "--task", "walker", "--body", tmp_path, "--actions", "x.npy")
    assert rc == 2 and str(tmp_path) in one_error_line(err)


@pytest.mark.parametrize(
    "content, why", [(b"\xff\xfe\x00", "not valid JSON"), (b"[[1, 9]]", "valid body"), (b'"text"', "valid body")]
)
def test_a_damaged_body_file_names_itself(tmp_path, content, why):
    from cuco_bench.bodies import load_body

    path = tmp_path / "b.json"
    path.write_bytes(content)
    with pytest.raises(ValueError, match=why) as info:
        load_body(path)
    assert str(path) in str(info.value)
    bad_npy = tmp_path / "b.npy"
    bad_npy.write_bytes(b"not numpy")
    with pytest.raises(ValueError, match="b.npy") as info:
        load_body(bad_npy)


def test_a_body_of_json_booleans_is_refused_with_where(tmp_path, capsys):
    """JSON ``true`` is no voxel type, even beside integers (numpy would read it as 1, a rigid voxel)."""
    path = tmp_path / "b.json"
    path.write_text("[[3, 3, 3], [1, true, 1]]")
    rc, _, err = in_process(capsys, "train", "--task", "walker", "--body", path, "--scale", "smoke")
    assert rc == 2 and one_error_line(err).endswith(
        f"body file {str(path)!r} does not hold a valid body: body has "
        "true at row 1, column 1, not a voxel type; valid types are 0..4 "
        "(integers)"
    )


def test_a_seed_list_above_the_limit_is_refused_before_planning(tmp_path, capsys):
    from cuco_bench.cli import MAX_SEEDS, parse_seeds

    assert parse_seeds(f"0-{MAX_SEEDS - 1}") == list(range(MAX_SEEDS)) == parse_seeds(f"5,0-{MAX_SEEDS - 1},3-9")
    rc, _, err = in_process(
        capsys,
        "run",
        "--algo",
        "ga",
        "--task",
        "walker",
        "--seeds",
        "0-100000,7",
        "--scale",
        "smoke",
        "--results",
        tmp_path,
    )
    assert rc == 2 and one_error_line(err) == (
        "cuco-bench: error: --seeds '0-100000,7' asks for 100,001 seeds; one "
        "command runs at most 1,000 (e.g. --seeds 0-999, then --seeds 1000-1999)"
    )
    assert not list(tmp_path.iterdir())


def test_a_controller_trained_on_another_task_is_refused(tmp_path, capsys):
    body = tmp_path / "b.json"
    body.write_text(json.dumps(W3))
    rc, _, _ = in_process(
        capsys,
        "train",
        "--task",
        "walker",
        "--body",
        body,
        "--scale",
        "smoke",
        "--set",
        "num_updates=1",
        "--out",
        tmp_path / "c.pt",
    )
    assert rc == 0
    rc, _, err = in_process(capsys, "rollout", "--task", "climber", "--controller", tmp_path / "c.pt")
    assert rc == 2 and one_error_line(err).endswith(
        "was trained on Walker-v0, not Climber-v0; give --task Walker-v0 or a controller trained on Climber-v0"
    )


def test_a_damaged_actions_file_names_itself(tmp_path, capsys):
    body = tmp_path / "b.json"
    body.write_text(json.dumps(W3))
    acts = tmp_path / "a.npy"
    acts.write_bytes(b"\x93NUMPY garbage")
    rc, _, err = in_process(capsys, "rollout", "--task", "walker", "--body", body, "--actions", acts)
    assert rc == 2 and "actions file" in one_error_line(err) and str(acts) in err


def test_gif_and_out_naming_a_directory_leave_no_temporary_files(tmp_path, capsys):
    body = tmp_path / "b.json"
    body.write_text(json.dumps(W3))
    np.save(tmp_path / "a.npy", np.zeros((3, 4)))
    d = tmp_path / "x"
    d.mkdir()
    rc, _, err = in_process(
        capsys, "rollout", "--task", "walker", "--body", body, "--actions", tmp_path / "a.npy", "--gif", d
    )
    assert rc == 2 and "--gif" in one_error_line(err) and "is a directory" in err
    rc, _, err = in_process(
        capsys, "train", "--task", "walker", "--body", body, "--scale", "smoke", "--set", "num_updates=1", "--out", d
    )
    assert rc == 2 and "--out" in one_error_line(err) and "is a directory" in err
    from cuco_bench.sim.render import body_image, save_gif, save_png

    with pytest.raises(ValueError, match="is a directory"):
        save_png(body_image(W3), d)
    with pytest.raises(ValueError, match="is a directory"):
        save_gif([body_image(W3)], d)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.npy", "b.json", "x"]


def test_a_controller_with_the_right_tag_and_a_bad_spec(tmp_path, capsys):
    import torch

    from cuco_bench.rl.controller import CONTROLLER_FORMAT

    body = tmp_path / "b.json"
    body.write_text(json.dumps(W3))
    for i, data in enumerate(
        [
            {"format": CONTROLLER_FORMAT},
            {
                "format": CONTROLLER_FORMAT,
                "task": "walker",
                "body": W3,
                "fitness": 0.0,
                "policy_spec": {"obs_dim": 3, "act_dim": 2},
                "state_dict": {"x": torch.zeros(2)},
                "obs_norm": None,
                "config": {},
                "best_update": 0,
                "env_steps": 0,
                "wall_time": 0.0,
            },
        ]
    ):
        path = tmp_path / f"c{i}.pt"
        torch.save(data, path)
        rc, _, err = in_process(capsys, "rollout", "--task", "walker", "--body", body, "--controller", path)
        assert rc == 2 and str(path) in one_error_line(err)
    path = tmp_path / "cuco.pt"
    torch.save({"format": "cuco-bench-cuco/2", "spec": {"nonsense": 1}}, path)
    rc, _, err = in_process(capsys, "rollout", "--task", "walker", "--body", body, "--controller", path)
    assert rc == 2 and str(path) in one_error_line(err)


def _fake_run(tmp_path):
    d = tmp_path / "smoke" / "walker" / "ga" / "seed-0"
    d.mkdir(parents=True)
    (d / "config.json").write_text(
        json.dumps({"task": "walker", "algo": "ga", "seed": 0, "scale": "smoke", "budget": 100})
    )
    return d


@pytest.mark.parametrize(
    "name, content",
    [
        ("config.json", "{not json"),
        ("config.json", '{"task": "walker"}'),
        ("config.json", "[1, 2]"),
        ("summary.json", "{bad"),
        ("summary.json", '{"final_score": 1}'),
        ("progress.csv", "step,env_steps\n1,abc\n"),
        ("progress.csv", "step,env_steps\n1,2,3,4\n"),
        ("progress.csv", "step,env_steps\n1,\x00\x00\n"),
    ],
)
def test_show_on_a_damaged_run_names_the_file(tmp_path, capsys, name, content):
    d = _fake_run(tmp_path)
    (d / name).write_text(content)
    rc, _, err = in_process(capsys, "show", d, "--no-gif")
    assert rc == 2 and str(d / name) in one_error_line(err), err


def test_show_out_naming_a_file(tmp_path, capsys):
    d = _fake_run(tmp_path)
    f = tmp_path / "file"
    f.write_text("x")
    rc, _, err = in_process(capsys, "show", d, "--out", f)
    assert rc == 2 and "is a file" in one_error_line(err)


def test_load_runs_names_a_damaged_config(tmp_path):
    from cuco_bench.results import load_runs

    d = _fake_run(tmp_path)
    (d / "config.json").write_text("{")
    with pytest.raises(ValueError, match="config.json"):
        load_runs(tmp_path)


@pytest.mark.concurrency
def test_a_report_at_an_unknown_scale_is_one_line(tmp_path):
    p = run_awaited(
        [
            sys.executable,
            "-m",
            "cuco_bench.reports.table1",
            "--scale",
            "huge",
            "--results",
            tmp_path,
            "--out",
            tmp_path / "o",
        ],
        "the report's refusal of the scale",
        work_bound(COMMAND),
        cwd=ROOT,
    )
    assert p.returncode == 2 and "Traceback" not in p.stderr
    assert (
        p.stderr.strip()
        == "cuco_bench.reports.table1: error: unknown scale 'huge'; valid scales: smoke, small, medium, paper"
    )


# ---- 3. where things went


def test_rollout_says_where_the_gif_went(tmp_path, capsys):
    body = tmp_path / "b.json"
    body.write_text(json.dumps(W3))
    np.save(tmp_path / "a.npy", np.zeros((3, 4)))
    gif = tmp_path / "out" / "r.gif"
    rc, out, _ = in_process(
        capsys, "rollout", "--task", "walker", "--body", body, "--actions", tmp_path / "a.npy", "--gif", gif
    )
    assert rc == 0 and gif.exists() and f"wrote {gif}" in out


def test_each_algorithm_has_its_own_line(capsys):
    rc, out, _ = in_process(capsys, "algorithms")
    lines = out.strip().splitlines()
    descriptions = [line.split(None, 1)[1].rsplit("  [", 1)[0] for line in lines]
    assert rc == 0 and len(lines) >= 12 and len(set(descriptions)) == len(descriptions), out
    assert "DESIGN" not in out and "§" not in out
    assert any(line.startswith("cuco-ncu") and "curriculum" in line for line in lines)


# ---- 4. reports do not overwrite committed results by accident


@pytest.mark.parametrize("module", ["table1", "curves", "ablations", "aggregate", "gallery", "stage_times", "export"])
@pytest.mark.parametrize("empty", [True, False])
def test_a_report_without_runs_writes_nothing(tmp_path, module, empty):
    import importlib

    results = tmp_path / "results"
    if empty:
        (results / "smoke").mkdir(parents=True)
    out = tmp_path / "out"
    out.mkdir()
    (out / "table1.md").write_text("committed")
    main = importlib.import_module(f"cuco_bench.reports.{module}").main
    with pytest.raises(ValueError) as info:
        main(["--scale", "smoke", "--results", str(results), "--out", str(out)])
    assert (
        str(info.value) == f"no runs under {results / 'smoke'}: run `make "
        f"{'ablations' if module == 'ablations' else 'table1'}` first"
    )
    assert [p.name for p in out.iterdir()] == ["table1.md"] and (out / "table1.md").read_text() == "committed"
    from cuco_bench.reports.figures import run_main

    assert run_main(main, ["--scale", "smoke", "--results", str(results), "--out", str(out)]) == 2


# ---- 5. show's body picture


def test_the_body_picture_has_a_legend_and_the_box_its_own_colour():
    from cuco_bench.envs import TaskBatch
    from cuco_bench.registry import resolve_task
    from cuco_bench.sim.body import RIGID
    from cuco_bench.sim.render import BOX, COLORS, body_image, render_frame

    plain = body_image(W3)
    with_key = body_image(W3, legend=True, box=True)
    assert with_key.shape[0] > plain.shape[0] + 5 * 12  # five legend rows under the body
    colours = {tuple(c) for c in with_key.reshape(-1, 3)}
    assert BOX in colours and BOX != COLORS[RIGID]
    batch = TaskBatch(resolve_task("lifter"), [W3])
    frame = render_frame(batch.sim, 0)
    assert BOX in {tuple(c) for c in frame.reshape(-1, 3)}


def test_an_unknown_benchmark_case_is_one_line():
    import subprocess
    import sys

    r = subprocess.run(
        [sys.executable, "-m", "cuco_bench", "bench", "sim", "--case", "nosuch"], capture_output=True, text=True
    )
    assert r.returncode == 2 and "unknown benchmark case 'nosuch'; valid cases: walker_W3" in r.stderr, r.stderr


def test_ga_bo_and_random_search_draw_their_own_first_bodies():
    """At smoke they used to give identical scores: one random generation from the same seed."""
    from cuco_bench.algorithms.bo import BO
    from cuco_bench.algorithms.ga import GA
    from cuco_bench.algorithms.random_search import RandomSearch

    from cuco_bench.algorithm import Context
    from cuco_bench.bodies import sample_body

    firsts = set()
    for cls in (GA, BO, RandomSearch):
        algo = cls("walker", cls.Config.preset("smoke"), 0, Context("walker", 10**6, "smoke"))
        firsts.add(sample_body((5, 5), algo.rng).tobytes())
    assert len(firsts) == 3


# ---- 6. a run directory's damaged files (issue 28)


@pytest.mark.concurrency
@pytest.mark.parametrize(
    "name, content",
    [("config.json", "[]"), ("summary.json", "[1, 2]"), ("config.json", '"text"'), ("summary.json", "{bad")],
)
def test_run_on_a_run_directory_with_a_damaged_json_file_names_it(tmp_path, name, content):
    d = tmp_path / "smoke" / "walker" / "random-search" / "seed-0"
    d.mkdir(parents=True)
    (d / "config.json").write_text(
        json.dumps({"task": "walker", "algo": "random-search", "seed": 0, "scale": "smoke", "budget": 100})
    )
    (d / name).write_text(content)
    rc, out, err = cli(
        "run",
        "--algo",
        "random-search",
        "--task",
        "walker",
        "--scale",
        "smoke",
        "--results",
        tmp_path,
        "--no-progress",
        "--resume",
    )
    assert rc == 2 and str(d / name) in one_error_line(err) and "damaged" in err, (out, err)


# ---- 7. names and values that did the wrong thing silently (issue 28)


def test_task_names_are_case_insensitive_and_another_version_is_refused():
    from cuco_bench.tasks.platform_jumper import PlatformJumper
    from cuco_bench.tasks.walker import Walker

    from cuco_bench.registry import resolve_task

    for name in ("walker", "WALKER", "Walker", "walker-v0", "Walker-v0", "WALKER-V0", "cuco_bench/Walker-v0"):
        assert resolve_task(name) is Walker, name
    for name in ("platform_jumper", "PlatformJumper", "PLATFORM_JUMPER", "platform-jumper", "PlatformJumper-v0"):
        assert resolve_task(name) is PlatformJumper, name
    with pytest.raises(ValueError, match=r"'walker-v9'.*Walker-v0") as info:
        resolve_task("walker-v9")
    assert "\n" not in str(info.value)
    with pytest.raises(ValueError, match="unknown task 'swim'; valid tasks: walker"):
        resolve_task("swim")


@pytest.mark.concurrency
def test_run_refuses_another_version_of_a_task(tmp_path):
    r = run_awaited(
        [
            sys.executable,
            "-m",
            "cuco_bench",
            "run",
            "--algo",
            "random-search",
            "--task",
            "walker-v9",
            "--scale",
            "smoke",
            "--results",
            str(tmp_path),
            "--no-progress",
        ],
        "run's refusal of the task's version",
        work_bound(COMMAND),
    )
    assert r.returncode == 2 and "walker-v9" in one_error_line(r.stderr) and not (tmp_path / "smoke").exists()


def test_show_refuses_a_negative_attention_step(tmp_path, capsys):
    d = _fake_run(tmp_path)
    rc, _, err = in_process(capsys, "show", d, "--attention-step", "-5")
    assert rc == 2 and "--attention-step" in one_error_line(err) and "-5" in err
    assert not list(d.glob("*.png"))


def test_complex_valued_actions_are_refused(tmp_path, capsys):
    body = tmp_path / "b.json"
    body.write_text(json.dumps(W3))
    acts = tmp_path / "a.npy"
    np.save(acts, np.zeros((3, 4), dtype=np.complex128) + 0.5j)
    rc, _, err = in_process(capsys, "rollout", "--task", "walker", "--body", body, "--actions", acts)
    assert rc == 2 and str(acts) in one_error_line(err) and "real" in err
    # the env API too: an error, not numpy's ComplexWarning and the real part
    import warnings

    import gymnasium

    env = gymnasium.make("cuco_bench/Walker-v0", body=np.array(W3))
    env.reset(seed=0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(ValueError, match=r"Walker: actions must be real numbers, got complex ones \(complex128\)"):
            env.unwrapped.step(np.zeros(env.action_space.shape, dtype=np.complex128) + 0.5j)


def test_a_controller_for_another_body_says_so(tmp_path, capsys):
    from cuco_bench.rl.controller import ControllerResult, save_controller
    from cuco_bench.rl.policy import MLPActorCritic

    W5 = [[1, 1, 1, 1, 1], [3, 3, 2, 3, 3], [3, 3, 2, 3, 3], [4, 4, 0, 4, 4], [4, 4, 0, 4, 4]]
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
    body = tmp_path / "b.json"
    body.write_text(json.dumps(W3))
    rc, _, err = in_process(capsys, "rollout", "--task", "walker", "--body", body, "--controller", path)
    line = one_error_line(err)
    assert rc == 2 and str(path) in line and "16 actuators" in line and "4 actuators" in line, line
    assert "broadcast" not in line


def test_train_out_in_a_folder_that_does_not_exist_is_refused(tmp_path, capsys):
    body = tmp_path / "b.json"
    body.write_text(json.dumps(W3))
    out = tmp_path / "no" / "such" / "c.pt"
    rc, _, err = in_process(
        capsys, "train", "--task", "walker", "--body", body, "--scale", "smoke", "--set", "num_updates=1", "--out", out
    )
    assert rc == 2 and "--out" in one_error_line(err) and "does not exist" in err
    assert not (tmp_path / "no").exists()


@pytest.mark.concurrency
def test_run_log_naming_a_directory_is_refused_before_any_job_starts(tmp_path):
    logdir = tmp_path / "logs"
    logdir.mkdir()
    r = run_awaited(
        [
            sys.executable,
            "-m",
            "cuco_bench",
            "run",
            "--algo",
            "random-search",
            "--task",
            "walker",
            "--scale",
            "smoke",
            "--results",
            str(tmp_path / "r"),
            "--no-progress",
            "--log",
            str(logdir),
        ],
        "run's refusal of the log",
        work_bound(COMMAND),
    )
    assert r.returncode == 2 and "--log" in one_error_line(r.stderr) and "is a directory" in r.stderr
    assert not (tmp_path / "r").exists()


@pytest.mark.concurrency
def test_run_results_with_a_too_long_name_is_one_line(tmp_path):
    results = tmp_path / ("x" * 300)
    r = run_awaited(
        [
            sys.executable,
            "-m",
            "cuco_bench",
            "run",
            "--algo",
            "random-search",
            "--task",
            "walker",
            "--scale",
            "smoke",
            "--results",
            str(results),
            "--no-progress",
        ],
        "run's refusal of the results folder",
        work_bound(COMMAND),
    )
    assert r.returncode == 2 and "--results" in one_error_line(r.stderr) and "too long" in r.stderr, r.stderr


@pytest.mark.concurrency
def test_a_summary_with_a_score_that_is_not_a_number_names_its_file(tmp_path):
    from cuco_bench.results import load_runs

    d = _fake_run(tmp_path)
    (d / "summary.json").write_text(json.dumps({"status": "finished", "final_score": "abc", "env_steps": 100}))
    with pytest.raises(ValueError, match="final_score") as info:
        load_runs(tmp_path)
    assert str(d / "summary.json") in str(info.value)
    p = run_awaited(
        [
            sys.executable,
            "-m",
            "cuco_bench.reports.table1",
            "--scale",
            "smoke",
            "--results",
            tmp_path,
            "--out",
            tmp_path / "o",
        ],
        "the report's refusal of the summary",
        work_bound(COMMAND),
        cwd=ROOT,
    )
    assert p.returncode == 2 and "Traceback" not in p.stderr and str(d / "summary.json") in p.stderr, p.stderr


def test_a_torch_save_that_fails_for_a_full_disk_is_one_line(tmp_path):
    """torch.save writes through its own C++ writer, which raises RuntimeError, not OSError (a full disk:
    /dev/full)."""
    import torch

    from cuco_bench.atomic import atomic_write

    if not os.path.exists("/dev/full"):
        pytest.skip("no /dev/full")
    target = tmp_path / "c.pt"
    (tmp_path / f".c.pt.{os.getpid()}.tmp").symlink_to("/dev/full")
    with pytest.raises(WriteError) as info:
        atomic_write(target, lambda tmp: torch.save({"w": torch.zeros(1000)}, tmp))
    assert str(target) in str(info.value) and "\n" not in str(info.value), info.value
    assert not target.exists() and not list(tmp_path.glob(".*.tmp"))


def test_train_out_on_a_full_disk_is_refused_before_the_training(tmp_path, capsys, monkeypatch):
    """The probe writes where the controller's temporary file will be: /dev/full stands for a full disk."""
    import cuco_bench.rl.controller as controller

    if not os.path.exists("/dev/full"):
        pytest.skip("no /dev/full")
    body = tmp_path / "b.json"
    body.write_text(json.dumps(W3))
    out = tmp_path / "c.pt"
    (tmp_path / f".c.pt.{os.getpid()}.tmp").symlink_to("/dev/full")
    trained = []
    monkeypatch.setattr(controller, "train_controller", lambda *a, **k: trained.append(1))
    rc, _, err = in_process(
        capsys, "train", "--task", "walker", "--body", body, "--scale", "smoke", "--set", "num_updates=1", "--out", out
    )
    line = one_error_line(err)
    assert rc == 2 and "no space left" in line and str(out) in line, err
    assert not trained and not out.exists() and not list(tmp_path.glob(".*.tmp"))
    assert os.path.exists("/dev/full")  # the probe removed its own file, not what it pointed at


@pytest.mark.concurrency
@pytest.mark.parametrize(
    "args, seeds",
    [([], "0-2"), (["NSEEDS=5"], "0-4"), (["SEED_LIST=3"], "3"), (["SEED_LIST=0,2,5"], "0,2,5")],
)
def test_make_seeds_is_a_number_of_seeds_and_seed_list_the_seeds(args, seeds):
    import shutil

    if shutil.which("make") is None:
        pytest.skip("no make")
    r = run_awaited(["make", "-n", "table1", *args], "make -n table1", work_bound(MAKE_DRY_RUN), cwd=ROOT)
    assert r.returncode == 0 and f"--seeds {seeds} " in r.stdout, r.stdout + r.stderr


@pytest.mark.concurrency
def test_make_seeds_that_is_not_a_number_of_seeds_is_one_line():
    import shutil

    if shutil.which("make") is None:
        pytest.skip("no make")
    for setting in ("NSEEDS=0-2", "SEEDS=3"):  # (SEEDS is no setting: not ignored, refused)
        r = run_awaited(["make", "-n", "table1", setting], "make -n's refusal", work_bound(MAKE_DRY_RUN), cwd=ROOT)
        assert (
            r.returncode == 2
            and "number of seeds" in r.stderr
            and setting in r.stderr
            and "SEED_LIST" in r.stderr
            and "cuco-bench" not in r.stdout
        ), r.stderr


# ---- 7. for every command: a user's mistake is one line (exit 2), a bug keeps its traceback


def _boom(*args, **kwargs):
    raise ValueError("boom")


def _queue(tmp_path, text="walker ga 0 scale=smoke\n"):
    q = tmp_path / "queue"
    q.write_text(text)
    return q


# (command line, module and function patched to raise a plain ValueError: a bug inside the command)
BUGS = {
    "show": (lambda p: ["show", _fake_run(p), "--no-gif"], "cuco_bench.store", "read_json"),
    "queue status": (lambda p: ["queue", "status", _queue(p)], "cuco_bench.queue.status", "status_table"),
    "queue run": (lambda p: ["queue", "run", _queue(p)], "cuco_bench.queue.scheduler", "parse_queue"),
    "algorithms": (lambda p: ["algorithms", "ga"], "cuco_bench.registry", "describe_algorithm"),
    "scales": (lambda p: ["scales"], "cuco_bench.scales", "settings"),
    "tasks": (lambda p: ["tasks"], "cuco_bench.envs", "task_rows"),
    "bench": (lambda p: ["bench", "sim"], "cuco_bench.bench", "run_bench"),
    "export-tb": (lambda p: ["export-tb", p], "cuco_bench.tensorboard", "export"),
    "rollout": (
        lambda p: ["rollout", "--task", "walker", "--body", _w3(p), "--actions", _acts(p)],
        "cuco_bench.rollout",
        "rollout",
    ),
    "train": (
        lambda p: ["train", "--task", "walker", "--body", _w3(p), "--scale", "smoke", "--out", p / "c.pt"],
        "cuco_bench.rl.controller",
        "controller_config",
    ),
}


def _w3(tmp_path):
    body = tmp_path / "w3.json"
    body.write_text(json.dumps(W3))
    return body


def _acts(tmp_path, value=0.0):
    path = tmp_path / f"a{value}.npy"
    np.save(path, np.full((3, 4), value))
    return path


@pytest.mark.parametrize("command", list(BUGS))
def test_a_plain_value_error_inside_any_command_is_a_bug_with_its_traceback(tmp_path, capsys, monkeypatch, command):
    import importlib

    from cuco_bench.cli import main

    make_args, module, name = BUGS[command]
    args = [str(a) for a in make_args(tmp_path)]
    monkeypatch.setattr(importlib.import_module(module), name, _boom)
    with pytest.raises(ValueError, match="^boom$"):  # out of main, so Python prints its traceback
        main(args)
    assert "cuco-bench: error" not in capsys.readouterr().err


@pytest.mark.concurrency
def test_a_bug_in_queue_status_prints_its_traceback_and_bad_input_one_line(tmp_path):
    code = (
        "import sys, cuco_bench.queue.status as q\n"
        "def boom(*a, **k): raise ValueError('boom')\n"
        "q.status_table = boom\n"
        "from cuco_bench.cli import main\n"
        "sys.exit(main(['queue', 'status', sys.argv[1]]))\n"
    )
    p = run_awaited(
        [sys.executable, "-c", code, str(_queue(tmp_path))], "queue status's traceback", work_bound(COMMAND), cwd=ROOT
    )
    assert p.returncode == 1 and "Traceback" in p.stderr and p.stderr.strip().endswith("ValueError: boom"), p.stderr
    assert "cuco-bench: error" not in p.stderr
    rc, out, err = cli("queue", "status", _queue(tmp_path, "walker ga x\n"))  # the same command, a bad line
    assert rc == 2 and "bad seed 'x'" in one_error_line(err), err


def test_a_bug_in_a_report_keeps_its_traceback_and_bad_input_is_one_line(tmp_path, capsys, monkeypatch):
    from cuco_bench.reports import table1
    from cuco_bench.reports.figures import run_main

    from cuco_bench.errors import UserError

    argv = ["--scale", "smoke", "--results", str(tmp_path), "--out", str(tmp_path / "o")]
    monkeypatch.setattr(table1, "read_results", _boom)
    with pytest.raises(ValueError, match="^boom$"):
        run_main(table1.main, argv)
    assert "error" not in capsys.readouterr().err

    def mistake(*args, **kwargs):
        raise UserError("no runs here")

    monkeypatch.setattr(table1, "read_results", mistake)
    assert run_main(table1.main, argv) == 2
    assert capsys.readouterr().err.strip() == "cuco_bench.reports.table1: error: no runs here"


def _controller_file(tmp_path):
    path = tmp_path / "c.pt"
    import torch

    torch.save({"format": "something else"}, path)
    return path


def _dir_with_a_run_without_progress(tmp_path):
    (tmp_path / "runs" / "r").mkdir(parents=True)
    return tmp_path / "runs"


def _file(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    return path


def _run_with(tmp_path, name, text):
    d = _fake_run(tmp_path)
    (d / name).write_text(text)
    return d


SUMMARY = {"final_score": 0.1, "test_returns": [0.1], "env_steps": 100, "overshoot": 0, "units": 1, "wall_time": 1.0}

# bad input to each command other than run (the cases tested elsewhere are not repeated here)
BAD_INPUT = [
    (
        lambda p: ["show", _file(p, "f.json", "{}")],
        "f.json is a file, not a run directory (a folder holding config.json)",
    ),
    (
        lambda p: [
            "show",
            _run_with(p, "summary.json", json.dumps({**SUMMARY, "best_train_score": "abc"})),
            "--no-gif",
        ],
        "summary.json' is damaged: its best_train_score is 'abc', not a number",
    ),
    (
        lambda p: ["export-tb", _run_with(p, "progress.csv", "step,env_steps\n1,abc\n")],
        "progress.csv' is damaged: row 1 has env_steps 'abc', not a number",
    ),
    (
        lambda p: ["rollout", "--task", "walker", "--body", _w3(p), "--actions", _file(p, "a.npy", "0 0 0 0\n")],
        "a.npy' is not a .npy array file (it does not begin as numpy.save writes one); give a .npy of shape",
    ),
    (
        lambda p: ["rollout", "--task", "walker", "--body", _file(p, "b.npy", "[[3, 3]]"), "--actions", _acts(p)],
        "b.npy' is not a .npy array file (it does not begin as numpy.save writes one)",
    ),
    (lambda p: ["train", "--task", "swimmer", "--body", _w3(p), "--out", p / "c.pt"], "unknown task 'swimmer'"),
    (
        lambda p: ["train", "--task", "walker", "--body", _w3(p), "--scale", "huge", "--out", p / "c.pt"],
        "unknown scale 'huge'",
    ),
    (
        lambda p: ["train", "--task", "walker", "--body", _w3(p), "--device", "tpu", "--out", p / "c.pt"],
        "device 'tpu' is not valid",
    ),
    (
        lambda p: ["train", "--task", "walker", "--body", _w3(p), "--set", "num_updates=0", "--out", p / "c.pt"],
        "setting 'num_updates' must be >= 1",
    ),
    (
        lambda p: ["train", "--task", "walker", "--body", _body(p, [[3, 0, 3]]), "--out", p / "c.pt"],
        "Walker: body is disconnected",
    ),
    (
        lambda p: ["rollout", "--task", "walker", "--body", _body(p, [[1, 1, 1]]), "--actions", _acts(p)],
        "Walker: body has no actuator",
    ),
    (
        lambda p: ["rollout", "--task", "walker", "--body", _w3(p), "--actions", _acts(p, np.nan)],
        "Walker: actions must be finite, got nan at step 0",
    ),
    (
        lambda p: ["rollout", "--task", "walker", "--body", _w3(p), "--controller", _controller_file(p)],
        "is not a controller file cuco-bench knows",
    ),
    (lambda p: ["rollout", "--task", "walker", "--body", _w3(p)], "give exactly one of --actions"),
    (lambda p: ["show", p / "nowhere"], "is not a run directory (no such folder)"),
    (lambda p: ["show", p], "is not a run directory (no config.json)"),
    (lambda p: ["bench", "ppo", "--updates", "0"], "--updates must be at least 1, got 0"),
    (lambda p: ["bench", "sim", "--seconds", "0"], "--seconds must be a time per case > 0"),
    (lambda p: ["queue", "status", p / "nowhere"], "does not exist"),
    (lambda p: ["queue", "status", _queue(p), "--slots", "0"], "--slots must be at least 1, got 0"),
    (lambda p: ["queue", "status", _queue(p, "swimmer ga 0\n")], "unknown task 'swimmer'"),
    (lambda p: ["queue", "status", _queue(p, "walker nope 0\n")], "unknown algorithm 'nope'"),
    (lambda p: ["queue", "status", _queue(p, "walker ga 0 scale=huge\n")], "unknown scale 'huge'"),
    (lambda p: ["queue", "status", _queue(p, "walker ga 0 mutation_rate=2\n")], "'mutation_rate'"),
    (lambda p: ["queue", "run", _queue(p, "walker ga 0 order=sideways\n")], "bad order=sideways"),
    (lambda p: ["queue", "run", _queue(p), "--poll", "0"], "--poll must be a number of seconds > 0"),
    (lambda p: ["export-tb", _dir_with_a_run_without_progress(p)], "no run directory (a folder with a progress.csv)"),
    (lambda p: ["algorithms", "ga", "--scale", "huge"], "unknown scale 'huge'"),
    (lambda p: ["algorithms", "cuco+nosuch"], "unknown variant 'nosuch' of cuco"),
]


def _body(tmp_path, cells):
    path = tmp_path / "body.json"
    path.write_text(json.dumps(cells))
    return path


@pytest.mark.parametrize("make_args, says", BAD_INPUT, ids=[f"{i}" for i in range(len(BAD_INPUT))])
def test_bad_input_to_any_command_is_one_line_and_exit_2(tmp_path, capsys, make_args, says):
    args = make_args(tmp_path)
    rc, _, err = in_process(capsys, *args)
    assert rc == 2 and says in one_error_line(err), (args, err)


@pytest.mark.parametrize(
    "module, argv, says",
    [
        ("normalisation", ["--scale", "huge"], "unknown scale 'huge'"),
        ("normalisation", ["--scale", "smoke", "--record", "--results", "{p}"], "no runs under"),
        ("campaign", ["--results", "{p}/nowhere", "--out", "{p}/o"], "no results folder"),
        ("cuco_vs_official", ["--run", "{p}", "--out", "{p}/o"], "has no progress rows"),
        ("curves", ["--scale", "huge", "--results", "{p}"], "unknown scale 'huge'"),
    ],
)
def test_bad_input_to_a_report_is_one_line_and_exit_2(tmp_path, capsys, module, argv, says):
    import importlib

    from cuco_bench.reports.figures import run_main

    main = importlib.import_module(f"cuco_bench.reports.{module}").main
    assert run_main(main, [a.format(p=tmp_path) for a in argv]) == 2
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith(f"cuco_bench.reports.{module}: error: ") and says in lines[0], err
    assert not (tmp_path / "o").exists()


# ---- files written by a newer cuco-bench

NEWER = "was written by a newer cuco-bench (format 2); this one reads format 1"


def test_a_checkpoint_of_a_newer_format_says_so(tmp_path):
    import hashlib

    import torch

    from cuco_bench.store import RunDir

    rd = RunDir(tmp_path / "run")
    rd.ckpt_dir.mkdir(parents=True)
    path = rd.ckpt_dir / "ckpt-3.pt"
    torch.save({"format": "cuco-bench-checkpoint/2", "algo": {}}, path)
    path.with_suffix(".sha256").write_text(hashlib.sha256(path.read_bytes()).hexdigest())
    warned = []
    with pytest.raises(ValueError, match=r"ckpt-3\.pt " + re.escape(NEWER)):
        rd.load_latest_checkpoint(warn=warned.append, required=True)
    assert warned == [f"checkpoint {path} {NEWER}; no older checkpoint is left"]


@pytest.mark.parametrize("fmt", ["cuco-bench-controller/2", "cuco-bench-cuco/3"])
def test_a_controller_of_a_newer_format_says_so(tmp_path, capsys, fmt):
    import torch

    path = tmp_path / "c.pt"
    torch.save({"format": fmt}, path)
    rc, _, err = in_process(capsys, "rollout", "--task", "walker", "--controller", path)
    old = "2" if fmt.endswith("3") else "1"
    new = fmt.rsplit("/", 1)[1]
    assert (
        rc == 2
        and f"{str(path)!r}" in err
        and f"was written by a newer cuco-bench (format {new}); this one reads format {old}" in one_error_line(err)
    )


@pytest.mark.parametrize("name", ["config.json", "summary.json"])
def test_a_run_file_of_a_newer_format_says_so(tmp_path, capsys, name):
    d = _fake_run(tmp_path)
    kind = "config" if name == "config.json" else "summary"
    data = json.loads((d / "config.json").read_text()) if kind == "config" else dict(SUMMARY)
    (d / name).write_text(json.dumps({**data, "format": f"cuco-bench-{kind}/2"}))
    rc, _, err = in_process(capsys, "show", d, "--no-gif")
    assert rc == 2 and one_error_line(err).endswith(f"run {kind} {str(d / name)!r} {NEWER}")
    rc, _, err = in_process(
        capsys, "run", "--algo", "ga", "--task", "walker", "--scale", "smoke", "--results", tmp_path, "--resume"
    )
    assert rc == 2 and NEWER in one_error_line(err)


def test_a_queue_of_a_newer_format_says_so_and_format_1_reads(tmp_path, capsys):
    queue = _queue(tmp_path, "# cuco-bench-queue/2\nwalker ga 0\n")
    rc, _, err = in_process(capsys, "queue", "status", queue)
    assert rc == 2 and one_error_line(err).endswith(f"queue {str(queue)!r} {NEWER}")
    queue.write_text("# cuco-bench-queue/1\nwalker ga 0 scale=smoke\n")
    rc, out, _ = in_process(capsys, "queue", "status", queue)
    assert rc == 0 and "walker" in out


def test_the_files_a_run_writes_state_their_format(tmp_path):
    from cuco_bench.jobs import Job, job_config
    from cuco_bench.store import CONFIG_FORMAT

    assert (
        job_config(Job("walker", "ga", 0, scale="smoke", results=str(tmp_path)))["format"]
        == CONFIG_FORMAT
        == "cuco-bench-config/1"
    )
