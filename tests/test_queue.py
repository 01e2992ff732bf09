"""The campaign's run queue (cuco_bench/queue.py): the file format, the rules that pick what runs next,
the remaining-time estimate, and the scheduler (with stand-in children, and once end to end)."""

import io
import json
import os
import signal
import socket
import subprocess
import sys
import threading
from pathlib import Path

import pytest
from waiting import COMMAND, Waited, run_awaited, wait_for_event, wait_for_exit, work_bound

from cuco_bench import queue as q
from cuco_bench.queue.cpu import proc_times
from cuco_bench.queue.entries import Entry, parse_line, parse_queue, parse_queue_text
from cuco_bench.queue.estimates import remaining_core_hours
from cuco_bench.queue.runs import runnable
from cuco_bench.store import RunDir

CLI = [sys.executable, "-m", "cuco_bench"]
# the work the tests below await, in work units (waiting.work_unit_s; COMMAND, a command's, is there
# too): about 1.5 times the most it measured on a 2-core machine (in brackets: alone, numba's cache
# warm; in make test-under-load, beside two busy processes, the cache cold); a wait's bound is
# waiting.MARGIN times it
STAND_IN = 2  # a stand-in child's start (no import of the package) and the scheduler's poll (0.2; 0.1)
BURN_READY = 2  # a child's start and its grandchild's, and the grandchild's 0.3 s of CPU (0.6; 0.2)
QUEUE_END_TO_END = 70  # queue run of two smoke runs at once, one of them to its first step only (32.3; 47.7)
TWO_FIRST_STEPS = 35  # queue run's start up to a first step of its two Walker smoke runs (23.6; 11.8)
SAVED_STOP = 7  # those runs' and the scheduler's end once stopped, a checkpoint saved by each run (4.4; 1.0)


def write_rows(path, n, step_s=10.0, env_per_step=1000, extra=None):
    """A progress.csv of ``n`` rows at ``step_s`` wall seconds and ``env_per_step`` env steps per step."""
    path = Path(path)
    path.mkdir(parents=True, exist_ok=True)
    keys = ["step", "env_steps", "wall_time"] + list(extra or {})
    lines = [",".join(keys)]
    for i in range(1, n + 1):
        lines.append(
            ",".join([str(i), str(i * env_per_step), str(i * step_s)] + [str(v) for v in (extra or {}).values()])
        )
    (path / "progress.csv").write_text("\n".join(lines) + "\n")


def finish(path):
    Path(path).mkdir(parents=True, exist_ok=True)
    (Path(path) / "summary.json").write_text(json.dumps({"status": "finished"}))


# ---- the format --------------------------------------------------------------------------------------
def test_a_queue_is_one_run_a_line_with_comments_and_defaults():
    entries = parse_queue_text(
        "# a header\n\n"
        "pusher cuco 0 stop-after=300   # the departure study\n"
        "Walker-v0 CPPN-NEAT 1 scale=smoke pop_size=3 controller_updates=2\n"
        "   \n"
        "pusher ga+corrected 2\n"
    )
    assert [(e.line, e.task, e.algo, e.seed, e.scale, e.stop_after, e.sets) for e in entries] == [
        (3, "pusher", "cuco", 0, "paper", 300, ()),
        (4, "walker", "cppn_neat", 1, "smoke", 0, (("pop_size", "3"), ("controller_updates", "2"))),
        (6, "pusher", "ga+corrected", 2, "paper", 0, ()),
    ]
    assert entries[1].path("res") == Path("res/smoke/walker/cppn_neat/seed-1")
    cmd = entries[0].command("campaign", "campaign/campaign.log")
    assert cmd[:3] == CLI and cmd[3] == "run"
    text = " ".join(cmd[3:])
    assert text == (
        "run --algo cuco --task pusher --seeds 0 --scale paper --results campaign --resume "
        "--jobs 1 --workers 1 --no-progress --checkpoint-interval 600 --drop-checkpoints "
        "--log campaign/campaign.log --stop-after 300"
    )
    assert "--set pop_size=3 --set controller_updates=2" in " ".join(entries[1].command("r"))
    assert "--log" not in entries[1].command("r") and "--stop-after" not in entries[1].command("r")


def test_results_subdir_keeps_a_run_apart_from_the_main_one_of_its_name():
    main, apart = parse_queue_text("pusher cuco+corrected 0\npusher cuco+corrected 0 stop-after=300 results=study\n")
    assert main.path("rc") == Path("rc/paper/pusher/cuco+corrected/seed-0")
    assert apart.path("rc") == Path("rc/study/paper/pusher/cuco+corrected/seed-0")
    assert apart.command("rc")[apart.command("rc").index("--results") + 1] == str(Path("rc/study"))
    assert apart.ident != main.ident and apart.ident.startswith("study/paper/")
    for bad in ("../x", "/abs", "a;b"):
        with pytest.raises(ValueError, match="results="):
            parse_line(f"pusher cuco 0 results={bad}")


@pytest.mark.parametrize(
    "line, message",
    [
        ("pusher cuco", "a line is TASK ALGO SEED"),
        ("pusher cuco x", "bad seed 'x'"),
        ("pusher cuco -1", "bad seed '-1'"),
        ("pusher cuco 0 foo", "'foo' is not KEY=VALUE"),
        ("pusher cuco 0 =3", "'=3' is not KEY=VALUE"),
        ("pusher cuco 0 stop-after=0", "bad stop-after=0"),
        ("pusher cuco 0 stop-after=ten", "bad stop-after=ten"),
        ("pusher cuco 0 scale=huge", "unknown scale 'huge'; valid scales: smoke"),
        ("pusher cuco 0 bogus=1", "has no setting 'bogus'; valid settings:"),
        ("pusher cuco 0 seed=2", "seed= is not a setting"),
        ("pusher ga 0 pop_size=2 pop_size=3", "pop_size is set twice"),
        ("pusher nope 0", "unknown algorithm 'nope'; valid algorithms:"),
        ("pushr cuco 0", "unknown task 'pushr'; valid tasks:"),
    ],
)
def test_a_bad_line_is_a_one_line_error_naming_it(line, message):
    with pytest.raises(ValueError) as exc:
        parse_queue_text("# header\npusher cuco 0\n" + line + "\n", "the-queue")
    text = str(exc.value)
    assert "\n" not in text and text.startswith(f"queue 'the-queue', line 3 ({line!r}): ") and message in text, text


def test_a_missing_queue_is_a_one_line_error(tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        parse_queue(tmp_path / "queue")


def test_a_variant_the_registry_does_not_know_is_passed_through(monkeypatch):
    """Before variants were registered, ``cuco+corrected`` was left to the runner (whose failure the
    scheduler reports) rather than refusing the whole queue."""
    from cuco_bench import registry

    class Plain:  # an algorithm class of a registry without variants
        name = "ga"

        class Config:
            @classmethod
            def preset(cls, scale):
                return cls()

            def with_overrides(self, sets):
                return self

    def resolve(name):
        if "+" in name:
            raise ValueError(f"unknown algorithm {name!r}; valid algorithms: ga")
        return Plain

    monkeypatch.setattr(registry, "resolve_algorithm", resolve)
    (e,) = parse_queue_text("pusher GA+Corrected 1\n")
    assert e.algo == "ga+corrected" and e.key == "pusher/ga+corrected/seed-1"


# ---- the rules ---------------------------------------------------------------------------------------
def test_an_entry_is_done_when_finished_or_at_its_stop_after(tmp_path):
    a, b, c = parse_queue_text("walker ga 0 stop-after=5\nwalker ga 0\nwalker ga 1 stop-after=5\n")
    assert not q.is_done(a, tmp_path) and not q.is_done(b, tmp_path)
    write_rows(a.path(tmp_path), 4)
    assert not q.is_done(a, tmp_path)
    write_rows(a.path(tmp_path), 5)
    assert q.is_done(a, tmp_path) and not q.is_done(b, tmp_path)  # the same run, to its end: not yet
    finish(c.path(tmp_path))  # finished before its stop-after: done too
    assert q.is_done(c, tmp_path)
    finish(b.path(tmp_path))
    assert q.is_done(b, tmp_path)


def test_started_runs_go_first_then_file_order(tmp_path):
    entries = parse_queue_text("walker ga 0\nwalker ga 1\npusher ga 0\npusher cuco 0\npusher cuco 1\n")
    write_rows(entries[3].path(tmp_path), 3)
    write_rows(entries[2].path(tmp_path), 1)
    finish(entries[1].path(tmp_path))
    assert [e.line for e in runnable(entries, tmp_path)] == [3, 4, 1, 5]
    # an entry skipped (failed in this scheduler's life) is left out
    assert [e.line for e in runnable(entries, tmp_path, skip={entries[2].ident})] == [4, 1, 5]


def test_order_file_parks_a_started_run_behind_the_entries_above_it(tmp_path):
    entries = parse_queue_text("walker ga 0\npusher ga 0\npusher cuco 0 order=file\nwalker ga 1\n")
    assert [e.file_order for e in entries] == [False, False, True, False]
    write_rows(entries[2].path(tmp_path), 3)  # started, but parked: it keeps its place in the file
    write_rows(entries[3].path(tmp_path), 1)  # started: first
    assert [e.line for e in runnable(entries, tmp_path)] == [4, 1, 2, 3]
    rows = q.status_rows(entries, tmp_path)
    assert rows[2]["state"] == "started"
    with pytest.raises(ValueError, match="order=file"):
        parse_line("pusher cuco 0 order=last")


def test_two_entries_of_one_run_never_run_at_once(tmp_path):
    entries = parse_queue_text("pusher cuco 0 stop-after=3\nwalker ga 0\npusher cuco 0\n")
    first, other, rest = entries
    assert runnable(entries, tmp_path) == [first, other]  # the rest of pusher/cuco/seed-0 waits
    assert runnable(entries, tmp_path, busy=[first.path(tmp_path)]) == [other]  # running: neither entry
    write_rows(first.path(tmp_path), 3)  # the first part is done: the rest may start, and goes first
    assert runnable(entries, tmp_path) == [rest, other]


def test_a_run_locked_by_a_live_process_waits(tmp_path):
    a, b = entries = parse_queue_text("walker ga 0\nwalker ga 1\n")
    a.path(tmp_path).mkdir(parents=True)
    (a.path(tmp_path) / ".lock").write_text(f"{socket.gethostname()} {os.getpid()}")
    assert runnable(entries, tmp_path) == [b]
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    (a.path(tmp_path) / ".lock").write_text(f"{socket.gethostname()} {dead.pid}")  # a stale lock
    assert runnable(entries, tmp_path) == [a, b]


# ---- remaining time and status -----------------------------------------------------------------------
def _rows(n, slow_after=10):
    """``n`` rows: 10 s and 1000 env steps per step for the first ``slow_after``, 20 s per step after."""
    rows, wall = [], 0.0
    for i in range(1, n + 1):
        wall += 10.0 if i <= slow_after else 20.0
        rows.append({"step": str(i), "env_steps": str(1000 * i), "wall_time": str(wall)})
    return rows


def test_remaining_core_hours_are_measured_on_the_runs_last_20_rows():
    rows = _rows(30)  # the last 20 rows: 20 s and 1000 env steps per step (50 env steps per second)
    assert remaining_core_hours(rows, budget=100_000, stop_after=100) == pytest.approx(70 * 20 / 3600)
    assert remaining_core_hours(rows, budget=100_000) == pytest.approx(70_000 / 50 / 3600)
    assert remaining_core_hours(_rows(5), budget=10_000, stop_after=8) == pytest.approx(3 * 10 / 3600)
    assert remaining_core_hours(_rows(5), budget=10_000) == pytest.approx(5_000 / 100 / 3600)
    assert remaining_core_hours(rows, budget=100_000, stop_after=30) == 0.0
    assert remaining_core_hours(rows, budget=30_000) == 0.0
    assert remaining_core_hours([], budget=100_000) is None


def test_a_paused_row_does_not_count_as_the_runs_pace():
    rows = _rows(30)
    for r in rows[25:]:  # row 26 spans a 2-hour pause (make campaign-pause, a stop and resume)
        r["wall_time"] = str(float(r["wall_time"]) + 7200.0)
    assert remaining_core_hours(rows, budget=100_000, stop_after=100) == pytest.approx(70 * 20 / 3600)
    assert remaining_core_hours(rows, budget=100_000) == pytest.approx(70_000 / 50 / 3600)


def test_status_shows_each_entry_and_the_total(tmp_path):
    queue = tmp_path / "queue"
    queue.write_text("walker cuco 0 stop-after=100\nwalker cuco 0\nwalker ga 0\nwalker ga 1\npusher ga 0\n")
    entries = parse_queue(queue)
    run = entries[0].path(tmp_path)
    write_rows(run, 30, step_s=20.0, env_per_step=8192, extra={"stage": 1, "size": 3})
    (run / ".lock").write_text(f"{socket.gethostname()} {os.getpid()}")  # a live runner holds it
    write_rows(entries[2].path(tmp_path), 2, step_s=1800.0, env_per_step=1_000_000)
    finish(entries[4].path(tmp_path))
    rows = q.status_rows(entries, tmp_path, {"failed": {entries[3].ident: "exit 2: cuco-bench: error: boom"}})
    assert [r["state"] for r in rows] == ["running", "started", "started", "failed", "done"]
    assert rows[0]["left_h"] == pytest.approx(70 * 20 / 3600)
    budget = q.run_budget(entries[1], tmp_path)
    assert rows[1]["left_h"] == pytest.approx((budget - 30 * 8192) / (8192 / 20) / 3600)
    assert rows[2]["left_h"] == pytest.approx((budget - 2_000_000) / (1_000_000 / 1800) / 3600)
    t = q.totals(rows, tmp_path, slots=2)
    # walker/cuco/seed-0 counted once (its stop-after part is inside its whole), the failed and done not at all
    assert t["runs"] == 2 and t["core_h"] == pytest.approx(rows[1]["left_h"] + rows[2]["left_h"])
    assert t["wall_h"] == pytest.approx(max(rows[1]["left_h"], rows[2]["left_h"]))
    text = q.status_table(queue, slots=2)
    lines = text.splitlines()
    assert lines[0].split()[:6] == ["line", "task", "algo", "seed", "stop-after", "state"]
    assert "stage 1 (3x3)" in lines[1] and "running" in lines[1] and " 100 " in lines[1]
    assert "remaining: at least " in text and "at 2 slot(s)" in text and "scheduler: not running" in text
    # the whole CuCo run, measured in its 3x3 stage, has Walker's 5x5 and 7x7 ahead: a lower bound, marked; its
    # stop-after part ends at the pace measured, and GA has no stages
    assert [r["lower_bound"] for r in rows] == [False, True, False, False, False]
    assert lines[2].endswith(f"{rows[1]['left_h']:.1f}+") and lines[1].endswith(f"{rows[0]['left_h']:.1f}")
    assert "+: measured in a stage smaller than one still ahead" in text
    # a stop-after whose step falls in a later stage (paper Walker: 1000 iterations of 8192 steps a stage)
    rows3 = q.progress_rows(run)
    budget = q.run_budget(entries[0], tmp_path)
    assert not q.larger_stage_ahead("walker", rows3, budget, stop_after=1000)
    assert q.larger_stage_ahead("walker", rows3, budget, stop_after=1001)
    write_rows(run, 30, step_s=20.0, env_per_step=8192, extra={"stage": 3, "size": 7})  # in the largest
    assert not q.status_rows(entries, tmp_path)[1]["lower_bound"]
    mixed = rows3[:20] + q.progress_rows(run)[20:]  # the last 20 rows straddle a stage change: still low
    assert q.larger_stage_ahead("walker", mixed, budget)


def _config(path, algo, settings=None, scale="paper"):
    """A config.json as the runner writes it: the algorithm's preset at the scale, with ``settings``."""
    from cuco_bench.registry import resolve_algorithm

    cfg = resolve_algorithm(algo).Config.preset(scale).to_dict()
    cfg.update(settings or {})
    Path(path).mkdir(parents=True, exist_ok=True)
    (Path(path) / "config.json").write_text(
        json.dumps({"task": "walker", "algo": algo, "seed": 0, "scale": scale, "algo_config": cfg})
    )


def _progress(path, walls, stages=None, env_per_step=1000):
    lines = ["step,env_steps,wall_time,stage"]
    for i, w in enumerate(walls, 1):
        lines.append(f"{i},{i * env_per_step},{w},{(stages or [''] * len(walls))[i - 1]}")
    (Path(path) / "progress.csv").write_text("\n".join(lines) + "\n")


def test_a_run_not_started_is_estimated_from_its_other_seeds(tmp_path):
    queue = tmp_path / "queue"
    queue.write_text(
        "walker ga 1\nwalker ga 2 pop_size=4\nwalker cuco 1 stop-after=3\nwalker cuco 2\nwalker ga 3 results=apart\n"
    )
    entries = parse_queue(queue)
    ga0 = entries[0].path(tmp_path).parent / "seed-0"
    _config(ga0, "ga")
    _progress(ga0, [10, 20, 5020, 5030, 5040])  # a pause of 5000 s in row 3: not the run's pace
    finish(ga0)
    cuco0 = entries[2].path(tmp_path).parent / "seed-0"
    _config(cuco0, "cuco")
    _progress(cuco0, [10, 20, 30, 60, 90, 120], stages=[1, 1, 1, 2, 2, 2])  # unfinished: 6 rows
    assert q.run_core_hours(q.progress_rows(ga0)) == pytest.approx(5 * 1000 * 0.01 / 3600)
    assert q.run_core_hours(q.progress_rows(cuco0)) == pytest.approx((3 * 10 + 3 * 30) / 3600)
    assert q.run_core_hours(q.progress_rows(cuco0), steps=4) == pytest.approx((3 * 10 + 30) / 3600)
    rows = q.status_rows(entries, tmp_path)
    assert rows[0]["from_sibling"] and rows[0]["left_h"] == pytest.approx(50 / 3600)
    assert rows[1]["left_h"] is None  # other settings than seed 0's
    assert rows[2]["from_sibling"] and rows[2]["left_h"] == pytest.approx(30 / 3600)  # 3 of seed 0's rows
    assert rows[3]["left_h"] is None  # the whole run: seed 0 has not finished it
    assert rows[4]["left_h"] is None  # another results folder
    text = q.status_table(queue)
    lines = text.splitlines()
    assert lines[1].endswith("~0.0") and lines[2].endswith("?")
    assert "2 of them not started, estimated from another seed (~); +3 not started, not estimated (?)" in text
    assert "~: a run not started, at the median core-hours of its other seeds' runs" in text
    # once started, a run is measured on its own rows, not its siblings'
    entries[0].path(tmp_path).mkdir(parents=True)
    _progress(entries[0].path(tmp_path), [100, 200])
    started = q.status_rows(entries, tmp_path)[0]
    assert not started["from_sibling"] and started["left_h"] == pytest.approx(
        (q.run_budget(entries[0], tmp_path) - 2000) * 0.1 / 3600
    )


# ---- the scheduler, with stand-in children -----------------------------------------------------------
FAKE = r'''
import json, os, socket, sys, time
run, rows, hold, rc, journal = sys.argv[1], int(sys.argv[2]), sys.argv[3], int(sys.argv[4]), sys.argv[5]
os.makedirs(run, exist_ok=True)
with open(journal, "a") as f:
    f.write(f"start {run} {time.time()}\n")
lock = os.path.join(run, ".lock")
open(lock, "w").write(f"{socket.gethostname()} {os.getpid()}")
if os.sep in hold:  # a file: the child runs until the test creates it
    while not os.path.exists(hold):
        time.sleep(0.01)
else:  # seconds
    time.sleep(float(hold))
if rows < 0:
    open(os.path.join(run, "summary.json"), "w").write(json.dumps({"status": "finished"}))
else:
    open(os.path.join(run, "progress.csv"), "w").write(
        "step,env_steps,wall_time\n" + "".join(f"{i},{i},{i}\n" for i in range(1, rows + 1)))
os.remove(lock)
with open(journal, "a") as f:
    f.write(f"end {run} {time.time()}\n")
print("cuco-bench: error: boom" if rc else f"{sys.argv[6]}: done", flush=True)
sys.exit(rc)
'''


@pytest.fixture
def fake(tmp_path, monkeypatch):
    """Queue entries run as a stand-in child: ``behaviour[(seed, stop_after)] = (rows, hold, rc)``
    (rows -1: the run finishes; hold: the seconds it runs, or a path: it runs until that file exists);
    the children's starts and ends go to ``journal``."""
    script = tmp_path / "fake.py"
    script.write_text(FAKE)
    journal = tmp_path / "journal"
    behaviour = {}

    def command(self, results, log=""):
        rows, hold, rc = behaviour[(self.seed, self.stop_after)]
        return [
            sys.executable,
            str(script),
            str(self.path(results)),
            str(rows),
            str(hold),
            str(rc),
            str(journal),
            self.key,
        ]

    monkeypatch.setattr(Entry, "command", command)
    return behaviour, journal


def _journal(journal):
    return [line.split() for line in journal.read_text().splitlines()] if journal.exists() else []


def _starts(journal, name):
    """How many stand-in children of the run ``name`` (seed-0, ...) have started."""
    return sum(1 for what, run, _ in _journal(journal) if what == "start" and Path(run).name == name)


def _in_turn(journal, steps, holds):
    """A thread that, for each ``(what, condition, action[, wait_s])`` of ``steps`` in turn, waits for
    ``condition()`` (``what`` it awaits, bounded by ``STAND_IN`` work units and the seconds ``wait_s`` the
    awaited code waits by design) and then calls ``action()``; at its end it creates every file of
    ``holds``, so that each stand-in child holding on one ends, and the scheduler with them. Its
    ``failures`` hold a wait that ran past its bound."""
    failures = []

    def run():
        try:
            for what, condition, action, *wait_s in steps:
                bound = work_bound(STAND_IN) + sum(wait_s)
                wait_for_event(condition, what, bound, seen=lambda: f"the journal: {_journal(journal)}", poll=0.02)
                action()
        except Waited as exc:
            failures.append(exc)
        finally:
            for hold in holds:
                hold.touch()

    thread = threading.Thread(target=run, daemon=True)
    thread.failures = failures
    thread.start()
    return thread


@pytest.mark.concurrency
def test_a_failed_run_is_logged_and_not_retried(tmp_path, fake):
    behaviour, journal = fake
    behaviour.update({(0, 0): (0, 0.0, 2), (1, 0): (-1, 0.0, 0), (2, 0): (0, 0.0, 0)})
    queue = tmp_path / "queue"
    queue.write_text("walker ga 0\nwalker ga 1\nwalker ga 2\n")
    out, log = io.StringIO(), tmp_path / "log"
    rc = q.Scheduler(queue, slots=1, log=str(log), poll=0.1, out=out).run()
    assert rc == 1
    starts = [j[1] for j in _journal(journal) if j[0] == "start"]
    assert [Path(s).name for s in starts] == ["seed-0", "seed-1", "seed-2"]  # each once: no retry loop
    text = log.read_text()
    assert "FAILED walker/ga/seed-0 (line 1)" in text and "exit 2: cuco-bench: error: boom" in text
    # seed 2 exited 0 without reaching its end: a failure too, not a loop
    assert "FAILED walker/ga/seed-2 (line 3)" in text and "its run is not done" in text
    assert "nothing left to run (2 failed)" in text
    state = q.read_state(queue)
    assert set(state["failed"]) == {"paper/walker/ga/seed-0", "paper/walker/ga/seed-2"} and not q.scheduler_alive(state)
    assert "line 1 failed: exit 2" in q.status_table(queue)


@pytest.mark.concurrency
def test_a_repeated_line_is_reported_by_status_and_run_and_runs_once(tmp_path, fake):
    behaviour, journal = fake
    # (0.1 s each: the verdict holds for any length, the entries being parts of one run)
    behaviour.update({(0, 2): (2, 0.1, 0), (0, 0): (-1, 0.1, 0)})
    queue = tmp_path / "queue"
    queue.write_text("walker ga 0 stop-after=2\nwalker ga 0\nwalker  ga 0   # again\n")
    note = "line 3 repeats line 2 (walker  ga 0): one run, run once"
    assert q.repeated_lines(parse_queue(queue)) == [note]  # another stop-after is a later part, no repeat
    assert note in q.status_table(queue).splitlines()
    log = tmp_path / "log"
    assert q.Scheduler(queue, slots=2, log=str(log), poll=0.1, out=io.StringIO()).run() == 0
    assert note in log.read_text()
    assert [Path(run).name for what, run, _ in _journal(journal) if what == "start"] == ["seed-0", "seed-0"]


@pytest.mark.concurrency
def test_slots_are_kept_full_and_one_run_never_runs_twice_at_once(tmp_path, fake):
    """Seed 0's first part runs until seed 1 has started, seed 1 until seed 0's second part has: when
    the first part's slot frees, seed 1 still runs, and seed 0's rest and seed 2 are both runnable."""
    behaviour, journal = fake
    first, seed1 = tmp_path / "first-part-may-end", tmp_path / "seed-1-may-end"
    behaviour.update({(0, 2): (2, first, 0), (0, 0): (-1, 0.0, 0), (1, 0): (-1, seed1, 0), (2, 0): (-1, 0.0, 0)})
    queue = tmp_path / "queue"
    queue.write_text("walker ga 0 stop-after=2\nwalker ga 0\nwalker ga 1\nwalker ga 2\n")
    turns = _in_turn(
        journal,
        [
            ("seed 1's start", lambda: _starts(journal, "seed-1") == 1, first.touch),
            ("the start of seed 0's second part", lambda: _starts(journal, "seed-0") == 2, seed1.touch),
        ],
        holds=[first, seed1],
    )
    assert q.Scheduler(queue, slots=2, poll=0.1, out=io.StringIO()).run() == 0
    turns.join()
    assert not turns.failures, turns.failures[0]
    events = _journal(journal)
    starts = [(Path(run).name, float(t)) for what, run, t in events if what == "start"]
    names = [s for s, _ in starts]  # (the two first children write their starts in either order)
    assert sorted(names[:2]) == ["seed-0", "seed-1"] and names[2:] == ["seed-0", "seed-2"]
    seed0 = [what for what, run, t in events if run.endswith("seed-0")]
    assert seed0 == ["start", "end", "start", "end"]  # never two at once
    # the second part of seed 0 (its run started) went before seed 2 when the first part's slot freed
    assert all(q.is_done(e, tmp_path) for e in parse_queue(queue))


@pytest.mark.concurrency
def test_an_edited_queue_takes_effect_without_a_restart(tmp_path, fake):
    behaviour, journal = fake
    edited = tmp_path / "edited"  # seed 0 runs until the queue has been edited
    behaviour.update({(0, 0): (-1, edited, 0), (1, 0): (-1, 0.0, 0)})
    queue = tmp_path / "queue"
    queue.write_text("walker ga 0\n")
    turns = _in_turn(
        journal,
        [
            (
                "seed 0's start",
                lambda: _starts(journal, "seed-0") == 1,
                lambda: queue.write_text("walker ga 0\nwalker ga 1\n"),
            )
        ],
        holds=[edited],
    )
    assert q.Scheduler(queue, slots=1, poll=0.1, out=io.StringIO()).run() == 0
    turns.join()
    assert not turns.failures, turns.failures[0]
    assert [Path(run).name for what, run, _ in _journal(journal) if what == "start"] == ["seed-0", "seed-1"]


@pytest.mark.concurrency
def test_a_stopped_scheduler_stops_its_children_and_starts_nothing(tmp_path, fake):
    behaviour, journal = fake
    never = tmp_path / "never"  # the children run until stopped (or, past a wait's bound, until this exists)
    behaviour.update({(s, 0): (-1, never, 0) for s in range(3)})
    queue = tmp_path / "queue"
    queue.write_text("walker ga 0\nwalker ga 1\nwalker ga 2\n")
    out = io.StringIO()
    sched = q.Scheduler(queue, slots=2, poll=0.1, out=out)
    returned = []
    turns = _in_turn(  # (the scheduler's handler is in place once it has started children)
        journal,
        [
            (
                "both children's starts",
                lambda: len(_journal(journal)) >= 2,
                lambda: os.kill(os.getpid(), signal.SIGTERM),
            ),
            ("the scheduler's end once stopped", lambda: returned, lambda: None, q.STOP_GRACE),
        ],
        holds=[never],
    )
    returned.append(sched.run())
    turns.join()
    assert not turns.failures, turns.failures[0]
    assert returned == [130]
    assert not [e for e in _journal(journal) if e[0] == "end"]  # the children were stopped, not waited out
    assert sorted(Path(run).name for what, run, _ in _journal(journal) if what == "start") == ["seed-0", "seed-1"]
    assert not sched.children and "stopped by signal" in out.getvalue()
    assert signal.getsignal(signal.SIGTERM) is not sched._on_signal  # its handler is gone again


# ---- CPU time ----------------------------------------------------------------------------------------
BURN = r"""
import os, signal, subprocess, sys, time
seconds, ready, spawn, hold = float(sys.argv[1]), sys.argv[2], sys.argv[3] == "1", sys.argv[4] == "hold"
if spawn:  # a grandchild burns, this one waits: its CPU time is the grandchild's
    kid = subprocess.Popen([sys.executable, __file__, sys.argv[1], ready, "0", sys.argv[4]])
    kid.wait()
    sys.exit(0)
while time.process_time() < seconds:
    pass
open(ready, "w").write("burnt")
if hold:  # alive (its CPU time counted as a live process's) until killed
    signal.pause()
"""

linux_proc = pytest.mark.skipif(not os.path.isdir("/proc/self"), reason="reads Linux's /proc")


@pytest.mark.concurrency
@linux_proc
def test_a_live_process_trees_cpu_time_counts_its_descendants(tmp_path):
    script, ready = tmp_path / "burn.py", tmp_path / "ready"
    script.write_text(BURN)
    child = subprocess.Popen([sys.executable, str(script), "0.3", str(ready), "1", "hold"], start_new_session=True)
    try:
        wait_for_event(
            ready.exists,
            "the grandchild's 0.3 s of CPU",
            work_bound(BURN_READY),
            seen=lambda: f"no {ready.name} file; the child {'runs' if child.poll() is None else 'has ended'}",
            alive=lambda: child.poll() is None,
            poll=0.05,
        )
        times = proc_times()
        assert times[child.pid][1] < 0.3  # the child itself only waits
        assert q.tree_cpu_s([child.pid], times) >= 0.29  # its live grandchild's 0.3 s (at the clock's ticks)
        assert q.tree_cpu_s([child.pid + 10**7]) == 0.0  # no such process
    finally:
        try:
            os.killpg(child.pid, signal.SIGKILL)  # the child and its grandchild
        except ProcessLookupError:  # (both had ended: the test failed)
            pass
        child.wait()


@pytest.mark.concurrency
@linux_proc
def test_the_scheduler_counts_its_runs_cpu_time_in_its_log_and_status(tmp_path, monkeypatch):
    """Two runs that burn 0.3 s of CPU each (one of them in a grandchild): the scheduler's final line and
    its state give at least their 0.6 s, and each run's end line its own core-hours."""
    script = tmp_path / "burn.py"
    script.write_text(BURN)

    def command(self, results, log=""):
        run = Path(self.path(results))
        run.mkdir(parents=True, exist_ok=True)
        (run / "summary.json").write_text(json.dumps({"status": "finished"}))  # done once it exits
        return [sys.executable, str(script), "0.3", str(run / "ready"), str(self.seed), "end"]

    monkeypatch.setattr(Entry, "command", command)
    queue = tmp_path / "queue"
    queue.write_text("walker ga 0\nwalker ga 1\n")
    out, log = io.StringIO(), tmp_path / "log"
    sched = q.Scheduler(queue, slots=2, log=str(log), poll=0.1, out=out)
    assert sched.run() == 0
    reading = sched.cpu()
    assert reading["core_h"] * 3600 >= 0.58 and reading["wall_h"] > 0 and reading["cores"] == os.cpu_count()
    text = log.read_text()
    assert text.count(" core-h): ") == 2  # "... ended after 0.00 h (0.00 core-h): ..."
    final = text.splitlines()[-1]
    assert "nothing left to run; since it started" in final and " core-hours in " in final and " % of " in final
    state = q.read_state(queue)
    assert state["cpu"]["core_h"] * 3600 >= 0.58
    state["pid"] = os.getpid()  # as while it runs: the status shows the figure
    q.state_path(queue).write_text(json.dumps(state))
    assert "its runs used" in q.status_table(queue).splitlines()[-1]


# ---- the command line --------------------------------------------------------------------------------
@pytest.mark.concurrency
def test_a_bad_queue_is_refused_before_anything_runs(tmp_path):
    queue = tmp_path / "queue"
    queue.write_text("walker ga 0\nwalker ga zero\n")
    r = run_awaited(CLI + ["queue", "run", str(queue)], "queue run's refusal", work_bound(COMMAND))
    assert r.returncode == 2 and r.stderr.strip().count("\n") == 0, r.stderr
    assert "line 2" in r.stderr and "bad seed 'zero'" in r.stderr
    assert not (tmp_path / "paper").exists() and not q.state_path(queue).exists()


@pytest.mark.concurrency
@pytest.mark.slow
def test_queue_run_end_to_end(tmp_path):
    """Two smoke-scale entries at once: one to its end, one paused after its first step."""
    queue = tmp_path / "queue"
    queue.write_text(
        "# two smoke runs (Up-Stepper: a budget of two stages, the shortest run)\n"
        "up_stepper random-search 0 scale=smoke pop_size=4\n"
        "walker random-search 1 scale=smoke pop_size=2 stop-after=1\n"
    )
    log = tmp_path / "campaign.log"
    r = run_awaited(
        CLI + ["queue", "run", str(queue), "--slots", "2", "--log", str(log), "--poll", "1"],
        "the end of queue run",
        work_bound(QUEUE_END_TO_END),
    )
    assert r.returncode == 0, r.stdout + r.stderr
    a, b = parse_queue(queue)
    assert RunDir(a.path(tmp_path)).is_finished()
    assert not RunDir(b.path(tmp_path)).is_finished() and q.rows_done(b.path(tmp_path)) == 1
    text = log.read_text()
    assert "walker/random-search/seed-1 (line 3) ended" in text and "paused at step 1" in text
    assert "up_stepper/random-search/seed-0 (line 2) ended" in text and "finished, final score" in text
    assert "up_stepper/random-search/seed-0 step 1 env_steps" in text  # the runs' own lines in the same log
    mine = [line for line in text.splitlines() if " queue: " in line]
    starts = [i for i, line in enumerate(mine) if " queue: start " in line]
    ends = [i for i, line in enumerate(mine) if ") ended " in line]
    assert len(starts) == 2 and len(ends) == 2 and starts[1] < ends[0]  # both at once
    s = run_awaited(CLI + ["queue", "status", str(queue)], "queue status's table", work_bound(COMMAND))
    assert s.returncode == 0 and all(" done " in line for line in s.stdout.splitlines()[1:3]), s.stdout


@pytest.mark.concurrency
@pytest.mark.slow
def test_a_sigterm_to_the_process_group_stops_the_runs_saved(tmp_path, wait_until):
    """As ``make campaign-stop`` does: SIGTERM to the scheduler's process group, children included; the
    runs save a checkpoint and exit, the scheduler waits for them and starts nothing new."""
    queue = tmp_path / "queue"
    queue.write_text("".join(f"walker random-search {s} scale=smoke pop_size=2\n" for s in range(3)))
    log, output = tmp_path / "campaign.log", tmp_path / "queue-run.out"
    with open(output, "w") as f:
        proc = subprocess.Popen(
            CLI + ["queue", "run", str(queue), "--log", str(log), "--poll", "1"],
            stdout=f,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
    runs = [e.path(tmp_path) for e in parse_queue(queue)]

    def said():
        return f"its output: {output.read_text()!r}; its log: {log.read_text() if log.exists() else ''!r}"

    try:
        wait_until(  # both runs have done a step, not yet checkpointed (every 600 s)
            lambda: all(q.rows_done(p) >= 1 for p in runs[:2]),
            "a first step of both runs",
            work_bound(TWO_FIRST_STEPS),
            seen=lambda: f"rows {[q.rows_done(p) for p in runs[:2]]}; {said()}",
            alive=lambda: proc.poll() is None,
        )
        os.killpg(proc.pid, signal.SIGTERM)
        rc = wait_for_exit(proc, "the end of the stopped scheduler and its runs", work_bound(SAVED_STOP), seen=said)
    finally:
        if proc.poll() is None:  # (only when the test failed: the processes this test started)
            os.killpg(proc.pid, signal.SIGKILL)
    out = output.read_text()
    assert rc == 130, out
    text = log.read_text()
    assert text.count(") stopped (exit") == 2 and "stopped by signal 15" in text, text
    assert not any((p / ".lock").exists() for p in runs)
    assert all(RunDir(p).checkpoints() for p in runs[:2]) and not runs[2].exists()
    with pytest.raises(ProcessLookupError):
        os.killpg(proc.pid, 0)  # nothing of the group outlives it


def test_status_names_what_sets_an_entrys_run_apart(tmp_path):
    """Two entries of one task, algorithm and seed kept apart by results= and settings are told apart
    in the status table's algo column, as is another scale."""
    queue = tmp_path / "queue"
    queue.write_text(
        "walker cuco 0 stop-after=300 results=study-tokens token_order=grid action_map=own_cell\n"
        "walker cuco 0 stop-after=300 results=study-time-limit time_limit=bootstrap\n"
        "walker ga 0 scale=small\n"
    )
    lines = q.status_table(queue).splitlines()
    assert "cuco [study-tokens] token_order=grid action_map=own_cell" in lines[1]
    assert "cuco [study-time-limit] time_limit=bootstrap" in lines[2] and "ga (small)" in lines[3]
