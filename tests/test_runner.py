"""The plugin interface, the runner and the results store."""

import json
import os
import shutil
import signal
import subprocess
import sys

import pytest
from small_runs import small_job_kw
from waiting import run_awaited, wait_for_event, wait_for_exit, work_bound

from cuco_bench.cli import parse_seeds
from cuco_bench.jobs import Job, RunOptions, plan_jobs
from cuco_bench.registry import algorithm_names, resolve_algorithm
from cuco_bench.results import load_progress, load_runs
from cuco_bench.runner import run_job
from cuco_bench.scales import budget
from cuco_bench.store import RunDir

CLI = [sys.executable, "-m", "cuco_bench"]


# CuCo's ablations and CuCo-NCU differ from CuCo in what a stage hands on and in their networks
# (tests/test_cuco.py tests each, NCU's 1.5x budget included); their run contract is CuCo's, so they run
# it at a tenth of the smoke budget: 8 iterations of 256 steps over Climber's two stages, evaluated
# every 2, a stage change included (3-16 s each instead of 40-60 s; CuCo runs the whole smoke budget,
# as a user's first run does)
TINY = {"cuco-ncu", "cuco-nat", "cuco-nim", "cuco-nid", "cuco-nic", "cuco-nidc", "cuco-cppn"}
TINY_BUDGET = 8 * 4 * 64
# the runner's mechanics (kills, resumes, checkpoints, executors) on the cheapest smoke run there is:
# random search, two robots at a time, on Climber (two stages' budget, 16 k env steps; 400-step episodes)
QUICK = ["--algo", "random-search", "--task", "climber", "--scale", "smoke", "--set", "pop_size=2"]
# the work the tests below await, in work units (waiting.work_unit_s): about 1.5 times the most it
# measured on a 2-core machine (in brackets: alone, numba's cache warm; in make test-under-load, beside
# two busy processes, the cache cold); a wait's bound is waiting.MARGIN times it
QUICK_TWO_CHECKPOINTS = 15  # QUICK's start and first two steps, each checkpointed (4.4; 10.5)
RAY_TWO_RUNS = 130  # two QUICK runs on a Ray started for them, one CPU each, at nice 0 (86; 24.1)
RUNNER_START = 15  # a runner's start up to its jobs' locks, the smoke jobs of Walker and Pusher (10.5; 9.9)
RUNNER_STOP = 3  # a runner's (or its workers') end once signalled, its checkpoints saved (1.9; 0.7)
GA_FIRST_CHECKPOINTS = 35  # a GA smoke run's start up to its first checkpoint, one or two at once (24; 17.1)
GA_RESUMED = 70  # the rest of those GA smoke runs, resumed (33.4; 46.3)
GROUP_GONE = 1  # the end of a killed runner's processes, killed with it (0.1; 0.0)
BENCH_START = 2  # bench load's start up to its competitor's (0.5; 0.7)
TWO_QUICK_RUNS_AT_ONCE = 80  # two QUICK runs side by side (54.5; 40.7)


def test_the_tiny_smoke_runs_are_cucos_variants():
    assert TINY <= set(algorithm_names())
    assert all(issubclass(resolve_algorithm(a), resolve_algorithm("cuco")) for a in TINY)


@pytest.mark.parametrize("algo", algorithm_names())
def test_every_algorithm_smoke_run(algo, tmp_path):
    # Climber: a two-stage task (3x3 -> 5x5), so the smallest smoke budget
    # the kit's smoke run: its budget spent, at most one unit over (docs/design.md, "Budgets and
    # scales"), no unit of work larger than the budget, rows 1..n, the run directory, the best controller; a finished run is skipped
    from cuco_bench.testing import check_smoke_run

    if algo in TINY:
        s = check_smoke_run(
            algo, "climber", overrides={"num_steps": "64", "eval_interval": "2"}, budget=TINY_BUDGET, results=tmp_path
        )
        assert s["budget"] == TINY_BUDGET and s["steps"] == 8
        return
    s = check_smoke_run(algo, "climber", results=tmp_path)
    assert s["budget"] == budget("climber", "smoke")  # the scale's


def test_the_example_plugin_is_installed_and_registered():
    """examples/hill_climber (docs/plugins.md's example), installed by tests/conftest.py with pip, is found
    through its entry point, so every contract test above and in test_resume.py runs it."""
    from cuco_bench.registry import resolve_algorithm

    assert "hill-climber" in algorithm_names()
    cls = resolve_algorithm("hill-climber")
    assert cls.__module__ == "hill_climber" and cls.Config.preset("small").controller_updates == 10


@pytest.mark.concurrency
def test_resume_after_sigkill_has_no_gap_and_no_duplicate(tmp_path, wait_until):
    args = CLI + [
        "run",
        *QUICK,
        "--results",
        str(tmp_path),
        "--workers",
        "1",
        "--checkpoint-interval",
        "0",
        "--no-progress",
    ]
    out = tmp_path / "first-run.out"
    with open(out, "w") as f:
        proc = subprocess.Popen(args, stdout=f, stderr=subprocess.STDOUT)
    rd = RunDir(tmp_path / "smoke" / "climber" / "random-search" / "seed-0")
    try:
        wait_until(
            lambda: len(rd.checkpoints()) >= 2,
            "the run's first two checkpoints",
            work_bound(QUICK_TWO_CHECKPOINTS),
            seen=lambda: f"{len(rd.checkpoints())} checkpoint(s); the run's output: {out.read_text()!r}",
            alive=lambda: proc.poll() is None,
            poll=0.05,
        )
    finally:
        proc.kill()  # SIGKILL
        proc.wait()
    assert len(rd.checkpoints()) >= 2 and not rd.summary_path.exists()
    r = subprocess.run(args, capture_output=True, text=True)
    assert r.returncode == 2 and "resume it with --resume" in r.stderr + r.stdout or r.returncode == 1
    r = subprocess.run(args + ["--resume"], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    rows = rd.read_progress()
    steps = [int(x["step"]) for x in rows]
    assert steps == list(range(1, len(steps) + 1))
    spent = [int(x["env_steps"]) for x in rows]
    assert spent == sorted(set(spent))
    assert json.loads(rd.summary_path.read_text())["env_steps"] == spent[-1]


def test_drop_checkpoints_deletes_a_finished_runs_checkpoints_only(tmp_path, monkeypatch):
    """--drop-checkpoints (the campaign's runs, committed to the repository): a finished run keeps its
    config, progress rows, summary, best body and controller and no checkpoint; a paused one keeps
    them (it resumes from them); without it a finished run keeps its last two (its final state)."""
    kw = small_job_kw(monkeypatch)  # random search on Climber at a tiny budget: two steps
    kept = Job(results=str(tmp_path / "kept"), **kw)
    assert run_job(kept).status == "finished" and len(RunDir(kept.path).checkpoints()) == 2
    paused = Job(results=str(tmp_path / "dropped"), stop_after=1, drop_checkpoints=True, **kw)
    assert run_job(paused).text == "paused at step 1" and RunDir(paused.path).checkpoints()
    done = Job(results=str(tmp_path / "dropped"), resume=True, drop_checkpoints=True, **kw)
    assert run_job(done).status == "finished"
    rd = RunDir(done.path)
    assert not rd.ckpt_dir.exists()
    assert {"config.json", "progress.csv", "summary.json", "best_body.json", "best_controller.pt"} <= {
        p.name for p in rd.path.iterdir()
    }
    # a run stopped between its summary and the removal: asked for again, it is skipped and cleaned
    again = Job(results=str(tmp_path / "kept"), drop_checkpoints=True, **kw)
    assert run_job(again).status == "skipped (finished)" and not RunDir(kept.path).checkpoints()


def test_damaged_checkpoint_falls_back_to_the_previous(tmp_path):
    rd = RunDir(tmp_path / "run")
    rd.save_checkpoint(1, {"step": 1}, run_id="run")
    rd.save_checkpoint(2, {"step": 2}, run_id="run")
    latest = rd.checkpoints()[-1]
    latest.write_bytes(latest.read_bytes()[:50])  # half-written
    msgs = []
    assert rd.load_latest_checkpoint(warn=msgs.append) == {"step": 1}
    assert "ckpt-000002.pt is damaged" in msgs[0] and "falling back" in msgs[0]
    rd.save_checkpoint(3, {"step": 3}, run_id="run")
    assert [p.name for p in rd.checkpoints()] == ["ckpt-000002.pt", "ckpt-000003.pt"]  # keeps the last two


def test_the_last_checkpoint_lies_alone_and_the_one_before_in_previous(tmp_path):
    """checkpoints/ holds the last checkpoint only (what a campaign commits), checkpoints/previous/ the
    one before it, each with its checksum; a copy without previous/ (a fresh clone) resumes from the last."""
    rd = RunDir(tmp_path / "run")
    for step in (1, 2, 3):
        rd.save_checkpoint(step, {"step": step}, run_id="run")
    assert sorted(p.name for p in rd.ckpt_dir.iterdir()) == ["ckpt-000003.pt", "ckpt-000003.sha256", "previous"]
    assert sorted(p.name for p in (rd.ckpt_dir / "previous").iterdir()) == ["ckpt-000002.pt", "ckpt-000002.sha256"]
    shutil.rmtree(rd.ckpt_dir / "previous")
    assert rd.load_latest_checkpoint() == {"step": 3}
    rd.clear_checkpoints()
    assert not rd.ckpt_dir.exists()


def test_a_second_runner_is_refused_clearly(tmp_path):
    job = Job("walker", "random-search", 0, scale="smoke", results=str(tmp_path))
    rd = RunDir(job.path)
    rd.lock()
    try:
        out = run_job(job)
        assert out.status == "locked" and "in use by another runner" in out.message
        r = subprocess.run(
            CLI
            + [
                "run",
                "--algo",
                "random-search",
                "--task",
                "walker",
                "--scale",
                "smoke",
                "--results",
                str(tmp_path),
                "--no-progress",
            ],
            capture_output=True,
            text=True,
        )
        assert r.returncode == 1 and "in use by another runner" in r.stdout
        assert not rd.config_path.exists()  # nothing was touched
    finally:
        rd.unlock()


@pytest.mark.parametrize(
    "args, message",
    [
        (["--algo", "ga2", "--task", "walker"], "unknown algorithm 'ga2'; valid algorithms: random-search"),
        (["--algo", "random-search", "--task", "swim"], "unknown task 'swim'; valid tasks: walker"),
        (["--algo", "random-search", "--task", "walker", "--seeds", "a-b"], "bad --seeds 'a-b'"),
        (
            ["--algo", "random-search", "--task", "walker", "--set", "nope=1"],
            "has no setting 'nope'; valid settings: controller_scale",
        ),
        (
            ["--algo", "random-search", "--task", "walker", "--set", "pop_size=1.5"],
            "setting 'pop_size' needs a value of type int",
        ),
        (
            ["--algo", "random-search", "--task", "walker", "--scale", "huge"],
            "unknown scale 'huge'; valid scales: smoke",
        ),
        (
            ["--algo", "random-search", "--task", "walker", "--set", "pop_size=0"],
            "setting 'pop_size' must be >= 1, got 0",
        ),
        (["--algo", "bo", "--task", "walker", "--set", "pop_size=-5"], "setting 'pop_size' must be >= 1, got -5"),
        (["--algo", "ga", "--task", "walker", "--set", "pop_size=2"], "setting 'pop_size' must be >= 3, got 2"),
        (["--algo", "ga", "--task", "walker", "--set", "controller_updates=0"], "'controller_updates' must be >= 1"),
        (["--algo", "ga", "--task", "walker", "--set", "mutation_rate=5"], "'mutation_rate' must be between"),
        (
            ["--algo", "bo", "--task", "walker", "--set", "controller_scale=huge"],
            "'controller_scale' must be one of smoke",
        ),
        (["--algo", "cuco", "--task", "walker", "--set", "lr=-1"], "setting 'lr' must be >= 0.0, got -1.0"),
        (["--algo", "cuco", "--task", "walker", "--set", "lr=inf"], "setting 'lr' needs a finite number, got 'inf'"),
        (["--algo", "ga", "--task", "walker", "--set", "mutation_rate=-inf"], "'mutation_rate' needs a finite number"),
    ],
)
def test_bad_run_input(args, message, tmp_path):
    r = subprocess.run(CLI + ["run", "--results", str(tmp_path)] + args, capture_output=True, text=True)
    assert r.returncode == 2
    assert not tmp_path.joinpath("small").exists()  # checked before the first file is written
    assert r.stderr.strip().splitlines() == [f"cuco-bench: error: {r.stderr.split('error: ', 1)[1].strip()}"]
    assert message in r.stderr


def test_seeds_and_planning():
    assert parse_seeds("0-3,7") == [0, 1, 2, 3, 7] and parse_seeds("2") == [2]
    jobs = plan_jobs(["random-search"], ["walker", "PlatformJumper"], [0, 1], RunOptions(scale="smoke", results="r"))
    assert [j.key for j in jobs] == [
        "walker/random-search/seed-0",
        "platform_jumper/random-search/seed-0",
        "walker/random-search/seed-1",
        "platform_jumper/random-search/seed-1",
    ]


def test_reader_and_show(tmp_path):
    job = Job("climber", "random-search", 3, scale="smoke", results=str(tmp_path), overrides={"pop_size": 6})
    assert run_job(job).status == "finished"
    runs = load_runs(tmp_path)
    assert len(runs) == 1 and runs.iloc[0]["status"] == "finished" and runs.iloc[0]["seed"] == 3
    prog = load_progress(tmp_path)
    assert len(prog) >= 1 and {"env_steps", "best_score", "algo", "task"} <= set(prog.columns)
    r = subprocess.run(CLI + ["show", str(job.path)], capture_output=True, text=True)
    assert r.returncode == 0 and "final score" in r.stdout
    assert (job.path / "best_body.png").exists() and (job.path / "best.gif").exists()
    assert json.loads((job.path / "summary.json").read_text())["format"] == "cuco-bench-summary/1"
    assert json.loads((job.path / "config.json").read_text())["format"] == "cuco-bench-config/1"


@pytest.mark.concurrency
def test_ray_executor_runs_two_smoke_jobs(tmp_path):
    pytest.importorskip("ray")
    r = run_awaited(
        CLI
        + [
            "run",
            *QUICK,
            "--seeds",
            "0-1",
            "--executor",
            "ray",
            "--workers",
            "1",
            "--results",
            str(tmp_path),
            "--no-progress",
        ],
        "two smoke runs on a Ray of their own",
        work_bound(RAY_TWO_RUNS),
        # (Ray's workers at nice 0, not Ray's 15: the work unit is measured at nice 0)
        env={**os.environ, "RAY_ADDRESS": "", "RAY_worker_niceness": "0"},
    )
    assert r.returncode == 0, r.stdout + r.stderr
    assert r.stdout.count("finished") == 2
    assert len(load_runs(tmp_path)) == 2


def test_the_ray_executor_starts_its_own_ray_unless_ray_address_names_one(monkeypatch):
    """ray.init() with no address attaches to the cluster started last on the machine (another run's,
    another user's): with RAY_ADDRESS unset the executor asks for a local Ray of its own."""
    import types

    from cuco_bench import executors

    calls = []
    fake = types.SimpleNamespace(
        is_initialized=lambda: False, init=lambda **kw: calls.append(kw), remote=lambda **kw: lambda fn: fn
    )
    monkeypatch.setitem(sys.modules, "ray", fake)
    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    executors.Ray()
    monkeypatch.setenv("RAY_ADDRESS", "")
    executors.Ray()
    monkeypatch.setenv("RAY_ADDRESS", "auto")
    executors.Ray()
    monkeypatch.setenv("RAY_ADDRESS", "10.0.0.1:6379")
    executors.Ray()
    assert [c["address"] for c in calls] == ["local", "local", "auto", "10.0.0.1:6379"]


def _descendants(pid):
    """Every live process below ``pid`` (read from /proc)."""
    kids = {}
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                ppid = int(open(f"/proc/{d}/stat").read().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
            kids.setdefault(ppid, []).append(int(d))
    out, todo = [], [pid]
    while todo:
        for k in kids.get(todo.pop(), []):
            out.append(k)
            todo.append(k)
    return out


def _alive(pid):
    try:
        state = open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.concurrency
@pytest.mark.slow
@pytest.mark.parametrize("how", ["sigterm", "ctrl-c"])
def test_a_stopped_runner_leaves_no_worker_and_no_lock(how, tmp_path, wait_until):
    args = CLI + [
        "run",
        "--algo",
        "random-search",
        "--task",
        "walker,pusher",
        "--scale",
        "smoke",
        "--jobs",
        "2",
        "--workers",
        "1",
        "--results",
        str(tmp_path),
        "--no-progress",
        "--set",
        "pop_size=2",
    ]
    # as from a terminal: SIGINT at its default (a shell's background job, as CI may be, inherits it ignored,
    # and Python then installs no KeyboardInterrupt handler)
    out, err = tmp_path / "runner.out", tmp_path / "runner.err"
    with open(out, "w") as o, open(err, "w") as e:
        proc = subprocess.Popen(
            args,
            stdout=o,
            stderr=e,
            start_new_session=True,
            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
        )
    locks = [tmp_path / "smoke" / t / "random-search" / "seed-0" / ".lock" for t in ("walker", "pusher")]

    def said():
        return f"the runner's output: {out.read_text()!r}, errors: {err.read_text()!r}"

    try:
        wait_until(
            lambda: all(p.exists() for p in locks),
            "both jobs' locks (both jobs started)",
            work_bound(RUNNER_START),
            seen=lambda: f"locks {[p.exists() for p in locks]}; {said()}",
            alive=lambda: proc.poll() is None,
        )
        workers = _descendants(proc.pid)
        assert len(workers) >= 2
        if how == "sigterm":
            proc.send_signal(signal.SIGTERM)
        else:  # a terminal's Ctrl-C reaches the whole foreground process group
            os.killpg(proc.pid, signal.SIGINT)
        rc = wait_for_exit(proc, f"the runner's exit after its {how}", work_bound(RUNNER_STOP), seen=said)
        assert rc == 130, said()
        assert "Traceback" not in err.read_text() and "--resume" in err.read_text(), said()
        wait_until(
            lambda: not any(_alive(w) for w in workers),
            "the end of the stopped runner's workers",
            work_bound(RUNNER_STOP),
            seen=lambda: f"workers {[w for w in workers if _alive(w)]} of {workers} still run",
            poll=0.2,
        )
        assert not [w for w in workers if _alive(w)]
        assert not any(p.exists() for p in locks)
    finally:
        for pid in _group(proc.pid):  # (only when the test failed: the processes this test started)
            os.kill(pid, signal.SIGKILL)


def _group(pgid):
    """The live (not zombie) processes of process group ``pgid`` (read from /proc)."""
    out = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                fields = open(f"/proc/{d}/stat").read().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[2]) == pgid and fields[0] != "Z":
                out.append(int(d))
    return out


def _cmdline(pid):
    try:
        return open(f"/proc/{pid}/cmdline").read().replace("\0", " ").strip()
    except OSError:
        return "(gone)"


def _gone(pgid, what):
    """Wait until process group ``pgid`` has no live process: ``what`` it awaits, with a bound of
    ``GROUP_GONE`` work units; the failure names the processes left."""

    def left():
        pids = _group(pgid)
        return f"{len(pids)} process(es) of the group still run: " + "; ".join(_cmdline(p) for p in pids)

    wait_for_event(lambda: not _group(pgid), what, work_bound(GROUP_GONE), seen=left)


@pytest.mark.concurrency
@pytest.mark.slow
@pytest.mark.parametrize("how", ["workers", "jobs"])
def test_a_runner_killed_with_sigkill_leaves_no_process_behind_and_resumes(how, tmp_path, wait_until):
    """``kill -9`` of the runner: its pool workers (a job's trainings with --workers 2, or the jobs
    themselves with --jobs 2) used to be re-parented to PID 1 and run on forever, an orphaned job
    holding its run's lock. Now every process of the runner's group is gone within seconds, and
    ``--resume`` finishes the runs; nothing but the runner's own lines reaches the user."""
    parallel = ["--workers", "2"] if how == "workers" else ["--jobs", "2", "--workers", "1", "--seeds", "0-1"]
    args = CLI + [
        "run",
        "--algo",
        "ga",
        "--task",
        "climber",
        "--scale",
        "smoke",
        "--results",
        str(tmp_path),
        "--checkpoint-interval",
        "0",
        "--no-progress",
        "--set",
        "pop_size=3",
        *parallel,
    ]
    runs = [RunDir(tmp_path / "smoke" / "climber" / "ga" / f"seed-{s}") for s in ((0,) if how == "workers" else (0, 1))]
    err = open(tmp_path / "stderr", "w+")
    proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=err, start_new_session=True)
    try:
        wait_until(
            lambda: all(rd.checkpoints() for rd in runs),
            f"a first checkpoint of each of the {len(runs)} run(s)",
            work_bound(GA_FIRST_CHECKPOINTS),
            seen=lambda: (
                f"checkpoints {[len(rd.checkpoints()) for rd in runs]}; errors: {(tmp_path / 'stderr').read_text()!r}"
            ),
            alive=lambda: proc.poll() is None,
            poll=0.05,
        )
        assert all(rd.checkpoints() for rd in runs) and len(_group(proc.pid)) >= 3
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        _gone(proc.pid, "the end of every process of the killed runner's group")
        # nothing from the dying processes reaches the user (multiprocessing's resource tracker, which
        # outlives the runner to remove its semaphores, used to warn of "leaked semaphore objects")
        err.seek(0)
        assert err.read() == ""
    finally:
        err.close()
        for pid in _group(proc.pid):  # (only when the test failed: the processes this test started)
            os.kill(pid, signal.SIGKILL)
    r = run_awaited(args + ["--resume"], "the resumed runs' end", work_bound(GA_RESUMED))
    assert r.returncode == 0 and r.stdout.count(": finished") == len(runs), r.stdout + r.stderr
    for rd in runs:
        rows = rd.read_progress()
        assert [int(x["step"]) for x in rows] == list(range(1, len(rows) + 1))
        assert json.loads(rd.summary_path.read_text())["env_steps"] == int(rows[-1]["env_steps"])
        assert not (rd.path / ".lock").exists() and not (rd.path / "error.txt").exists()


@pytest.mark.concurrency
def test_bench_load_killed_with_sigkill_leaves_no_competitor_running(wait_until):
    """``bench load`` starts a busy-loop competitor; a SIGKILL of the benchmark must not leave it running."""
    bound = work_bound(BENCH_START)
    proc = subprocess.Popen(  # (seconds per case as long as the wait's bound: it outlasts the wait)
        CLI + ["bench", "load", "--seconds", f"{bound:.0f}"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    try:
        wait_until(
            lambda: len(_group(proc.pid)) >= 2,
            "the benchmark's competitor",
            bound,
            seen=lambda: f"the benchmark's group: {[_cmdline(p) for p in _group(proc.pid)]}",
            alive=lambda: proc.poll() is None,
            poll=0.05,
        )
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        _gone(proc.pid, "the end of the busy-loop competitor with the benchmark")
    finally:
        for pid in _group(proc.pid):
            os.kill(pid, signal.SIGKILL)


def _run(tmp_path, *extra):
    return subprocess.run(
        CLI + ["run", *QUICK, "--results", str(tmp_path), "--no-progress", *extra], capture_output=True, text=True
    )


@pytest.mark.parametrize(
    "args, message",
    [
        (["--algo", "", "--task", "walker"], "no algorithm given"),
        (["--algo", "random-search", "--task", ","], "no task given"),
        (["--algo", "random-search", "--task", "walker", "--workers", "0"], "--workers must be at least 1, got 0"),
        (
            ["--algo", "random-search", "--task", "walker", "--checkpoint-interval", "-5"],
            "--checkpoint-interval must be",
        ),
        (
            ["--algo", "random-search", "--task", "walker", "--checkpoint-interval", "nan"],
            "--checkpoint-interval must be",
        ),
    ],
)
def test_run_input_that_would_do_nothing_or_nonsense_is_refused(args, message, tmp_path):
    r = subprocess.run(CLI + ["run", "--results", str(tmp_path)] + args, capture_output=True, text=True)
    assert r.returncode == 2 and message in r.stderr, r.stderr
    assert not (tmp_path / "smoke").exists()


def test_a_task_named_twice_is_one_job():
    jobs = plan_jobs(
        ["random-search", "random_search"], ["walker", "Walker-v0"], [0], RunOptions(scale="smoke", results="r")
    )
    assert [j.key for j in jobs] == ["walker/random-search/seed-0"]


def test_a_finished_run_asked_for_with_other_settings_is_refused(tmp_path):
    assert _run(tmp_path).returncode == 0
    r = _run(tmp_path, "--set", "controller_updates=2")
    assert r.returncode == 2 and "was finished with other settings (controller_updates=4 there, 2 now)" in r.stderr, (
        r.stderr
    )
    assert _run(tmp_path).stdout.strip().endswith("skipped (finished)")


def test_a_run_directory_without_a_completed_step_may_be_replaced(tmp_path):
    job = Job("climber", "random-search", 0, scale="smoke", results=str(tmp_path), overrides={"pop_size": 2})
    rd = RunDir(job.path)
    rd.path.mkdir(parents=True)
    rd.config_path.write_text(json.dumps({"algo_config": {"mutation_rate": 5}, "budget": 1}))  # a failed start
    assert _run(tmp_path).returncode == 0
    assert json.loads(rd.config_path.read_text())["algo_config"]["pop_size"] == 2


def test_resume_checks_the_progress_rows_against_the_checkpoint(tmp_path, monkeypatch):
    kw = {**small_job_kw(monkeypatch), "overrides": {"pop_size": 1, "controller_updates": 1}}  # 8 steps of one robot
    job = Job(results=str(tmp_path), **kw)
    assert run_job(job).status == "finished"
    rd = RunDir(job.path)
    rd.summary_path.unlink()  # as if killed after its last checkpoint
    rows = rd.read_progress()
    assert len(rows) >= 3
    rd.write_progress([rows[0]] + rows[3:])  # rows deleted behind the runner's back
    out = run_job(Job(results=str(tmp_path), resume=True, **kw))
    assert out.status == "error" and "does not match the checkpoint" in out.message, out
    assert f"the file has {len(rows) - 2} row(s) (steps 1, 4-{len(rows)})" in out.message, out.message


class IdleAlgorithm:
    """A plugin whose step spends nothing (what pop_size=0 did): the runner must stop it."""


def test_a_job_whose_steps_spend_nothing_is_stopped(tmp_path, monkeypatch):
    from cuco_bench.algorithm import AlgoConfig, Algorithm
    from cuco_bench.registry import algorithm_specs

    class Idle(Algorithm):
        Config = AlgoConfig

        def step(self):
            return {"best_score": float("nan"), "eval_score": float("nan"), "best_body": None}

        def state_dict(self):
            return {}

    import sys

    monkeypatch.setattr(sys.modules[__name__], "IdleAlgorithm", Idle)
    monkeypatch.setitem(algorithm_specs(), "idle", f"{__name__}:IdleAlgorithm")
    out = run_job(Job("walker", "idle", 0, scale="smoke", results=str(tmp_path)))
    assert out.status == "error" and "spent no env step" in out.message, out
    assert len(RunDir(Job("walker", "idle", 0, scale="smoke", results=str(tmp_path)).path).read_progress()) == 20


@pytest.mark.concurrency
def test_a_stop_that_lands_in_a_c_callback_is_signalled_again(monkeypatch, wait_until):
    """(numba's compiler calls back into Python; a stop raised there would only print a traceback)"""
    import sys
    import types

    from cuco_bench import executors

    monkeypatch.setattr(sys, "unraisablehook", sys.__unraisablehook__)
    sent = []
    monkeypatch.setattr(executors.os, "kill", lambda pid, sig: sent.append((pid, sig)))
    executors.catch_stops_in_callbacks()
    executors.catch_stops_in_callbacks()  # once is enough
    sys.unraisablehook(types.SimpleNamespace(exc_value=executors.Stopped("signal 15")))
    # (sent from a timer's thread after 0.05 s: far less work than one unit)
    wait_until(lambda: sent, "the stop signalled again", work_bound(1), seen=lambda: f"sent {sent}", poll=0.01)
    assert sent == [(os.getpid(), signal.SIGTERM)]


def test_a_ray_node_without_the_shared_results_directory_refuses_the_job(tmp_path):
    from cuco_bench.batch import check_shared_results, mark_shared_results

    job = Job("walker", "random-search", 0, scale="smoke", results=str(tmp_path / "shared"))
    token = mark_shared_results([job])
    check_shared_results(job, token)  # a node that shares the file system: fine
    elsewhere = Job("walker", "random-search", 0, scale="smoke", results=str(tmp_path / "not-shared"))
    with pytest.raises(ValueError, match="not shared with the Ray node .*shared file system"):
        check_shared_results(elsewhere, token)
    with pytest.raises(ValueError, match="not shared"):  # an old marker of another run
        check_shared_results(job, "another token")


@pytest.mark.concurrency
@pytest.mark.slow
def test_two_runners_on_one_results_folder_at_once_finish_as_each_alone(tmp_path):
    """Two ``cuco-bench run`` processes, each its own run (seeds 0 and 1) in one ``--results``, at the
    same time on both cores: each run's rows and summary are those of the run made alone."""
    from cuco_bench.testing import assert_same_run

    alone = _run(tmp_path / "alone", "--seeds", "0-1", "--jobs", "1")
    assert alone.returncode == 0, alone.stdout + alone.stderr
    logs = [tmp_path / f"seed-{seed}.out" for seed in (0, 1)]
    both = []
    for seed, log in zip((0, 1), logs):
        with open(log, "w") as f:
            both.append(
                subprocess.Popen(
                    CLI + ["run", *QUICK, "--results", str(tmp_path / "both"), "--no-progress", "--seeds", str(seed)],
                    stdout=f,
                    stderr=subprocess.STDOUT,
                )
            )
    try:
        for seed, p, log in zip((0, 1), both, logs):
            wait_for_exit(
                p,
                f"the end of seed {seed}'s runner beside the other",
                work_bound(TWO_QUICK_RUNS_AT_ONCE),
                seen=lambda log=log: f"its output: {log.read_text()!r}",
            )
    finally:
        for p in both:
            p.kill()
            p.wait()
    outs = [log.read_text() for log in logs]
    assert [p.returncode for p in both] == [0, 0], outs
    for seed in (0, 1):
        key = f"smoke/climber/random-search/seed-{seed}"
        assert_same_run(tmp_path / "alone" / key, tmp_path / "both" / key)


def test_run_into_a_pipe_writes_plain_lines(tmp_path):
    """Output that is not a terminal (a log, a pipe) gets the plain progress lines of --no-progress:
    no carriage returns, no cursor codes."""
    r = subprocess.run(CLI + ["run", *QUICK, "--results", str(tmp_path)], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    out = r.stdout + r.stderr
    assert "\r" not in out and "\x1b" not in out and "climber/random-search/seed-0: finished" in out
    assert "climber/random-search/seed-0 started: 0/" in out


def test_the_time_left_is_estimated_from_measured_work_only():
    """No estimate before two units of work are done; then the rate between the first (whose time
    holds the start-up) and the latest."""
    from cuco_bench.batch import Eta

    eta = Eta()
    assert eta.text(1000) == ""
    eta.update(100, 50.0)  # the first unit, after 50 s of start-up
    assert eta.text(1000) == ""
    eta.update(200, 60.0)  # 100 steps in 10 s: 800 steps left take 80 s
    assert eta.text(1000) == "ETA 01:20"
    eta.update(400, 80.0)  # 300 steps in 30 s since the first unit: 600 steps left take 60 s
    assert eta.text(1000) == "ETA 01:00"


def test_the_progress_bars_show_the_estimate_once_work_is_measured(tmp_path, monkeypatch, capsys):
    from cuco_bench.batch import run_jobs

    job = Job(results=str(tmp_path), **small_job_kw(monkeypatch))
    [outcome] = run_jobs([job], progress=True)
    err = capsys.readouterr().err
    assert outcome.status == "finished" and "all jobs: 100%" in err and "ETA" in err, err
