"""The runner: (task, algorithm, seed) jobs in parallel, each resumable, each audited against its budget.

``cuco-bench run --algo ga --task lifter --seeds 0-6 --scale small --jobs 2`` plans one job per
seed, skips finished runs, and runs the rest in worker processes (or as Ray tasks with
``--executor ray``), showing a progress bar per job and one overall. A job logs a progress row after
every algorithm step, checkpoints now and then, and at the end tests the best body and controller on
5 deterministic episodes. ``--resume`` continues killed runs from their last intact checkpoint.
"""

from __future__ import annotations

import copy
import os
import re
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .algorithm import Context
from .registry import resolve_algorithm, resolve_task, short_name
from .scales import budget as scale_budget, check_scale
from .store import LockedError, RunDir, atomic_write_json, run_dir

TEST_EPISODES = 5


@dataclass
class Job:
    task: str
    algo: str
    seed: int
    scale: str = "small"
    results: str = "results"
    overrides: dict = field(default_factory=dict)
    resume: bool = False
    workers: int = 1                 # processes for the population's controller trainings
    checkpoint_interval: float = 30.0  # seconds between checkpoints (0: after every step)
    executor: str = "local"
    log: str = ""                    # a file to append one line of progress per step to ("": none)
    device: str = "cpu"              # where the networks learn: auto, cpu, cuda (see cuco_bench.rl.device)

    @property
    def key(self) -> str:
        return f"{self.task}/{self.algo}/seed-{self.seed}"

    @property
    def path(self) -> Path:
        return run_dir(Path(self.results), self.scale, self.task, self.algo, self.seed)


def parse_seeds(text: str) -> list[int]:
    """``"0-6"``, ``"3"``, ``"0,2,5"`` or ``"0-2,7"`` -> a sorted list of distinct seeds."""
    seeds = set()
    for part in str(text).split(","):
        part = part.strip()
        m = re.fullmatch(r"(\d+)(?:-(\d+))?", part)
        if not m:
            raise ValueError(f"bad --seeds {text!r}: use a seed (3), a range (0-6) or a list (0,2,5)")
        a, b = int(m.group(1)), int(m.group(2) or m.group(1))
        if b < a:
            raise ValueError(f"bad --seeds {text!r}: the range {part} runs backwards")
        seeds.update(range(a, b + 1))
    return sorted(seeds)


def plan_jobs(algos, tasks, seeds, scale, results, overrides=None, resume=False, workers=1,
              checkpoint_interval=30.0, executor="local", log="", device="cpu") -> list[Job]:
    """Jobs for every (task, algorithm, seed), validating every name and setting before anything runs.

    Seed-major order: every (task, algorithm) cell gets its first seed before any gets its second, so
    a table drawn while a long batch runs has all its cells at the same number of seeds."""
    check_scale(scale)
    algos, tasks = [a for a in algos if str(a).strip()], [t for t in tasks if str(t).strip()]
    if not algos:
        raise ValueError("no algorithm given (--algo); see 'cuco-bench algorithms'")
    if not tasks:
        raise ValueError("no task given (--task); see 'cuco-bench tasks'")
    if not seeds:
        raise ValueError("no seed given (--seeds)")
    if int(workers) < 1:
        raise ValueError(f"--workers must be at least 1, got {workers}")
    from .rl.device import resolve_device
    device = str(resolve_device(device))  # "auto" decided here, once for every job; a bad name refused
    ci = float(checkpoint_interval)
    if not (ci >= 0 and ci != float("inf")):  # also rejects NaN
        raise ValueError(f"--checkpoint-interval must be a number of seconds >= 0, got {checkpoint_interval}")
    classes = []
    for algo in dict.fromkeys(algos):
        cls = resolve_algorithm(algo)
        cls.Config.preset(scale).with_overrides(overrides or {})  # raises on a bad --set
        if cls not in classes:
            classes.append(cls)
    names = list(dict.fromkeys(short_name(resolve_task(task).__name__) for task in tasks))  # walker,walker: once
    jobs = [Job(t, cls.name, int(seed), scale, str(results), dict(overrides or {}), resume, workers,
                ci, executor, str(log or ""), device) for seed in seeds for t in names for cls in classes]
    for job in jobs:  # a run directory holding other settings is refused before anything runs
        check_run_dir(job, job_config(job))
    return jobs


def job_config(job: Job) -> dict:
    """What a job runs, as its config.json records it (raises ValueError on a bad setting)."""
    cls = resolve_algorithm(job.algo)
    task = resolve_task(job.task)
    cfg = cls.Config.preset(job.scale).with_overrides(job.overrides)
    return {"task": job.task, "task_id": f"cuco_bench/{task.world}", "algo": cls.name, "seed": job.seed,
            "scale": job.scale, "budget": scale_budget(task, job.scale), "algo_config": _plain(cfg.to_dict()),
            "test_episodes": TEST_EPISODES}


def check_run_dir(job: Job, config: dict) -> str:
    """What to do with the job's run directory: "new" (absent, or started but with no step done: it may
    be replaced), "finished" (skip it), or "resume"; ValueError when it holds a run of other settings
    or an unfinished run without ``--resume``."""
    import json
    rd = RunDir(job.path)
    if not rd.config_path.exists():
        return "new"
    try:
        old = json.loads(rd.config_path.read_text())
    except (OSError, ValueError) as exc:
        raise ValueError(f"{rd.config_path} cannot be read ({exc.__class__.__name__}); delete the run directory "
                         f"{rd.path} to start it again") from None
    started = bool(rd.read_progress()) or bool(rd.checkpoints()) or rd.summary_path.exists()
    if not started:
        return "new"
    differs = [k for k in ("algo_config", "budget") if old.get(k) != config[k]]
    if differs:
        a, b = old.get("algo_config") or {}, config["algo_config"]
        keys = [k for k in sorted(set(a) | set(b)) if a.get(k) != b.get(k)] if "algo_config" in differs else []
        what = ", ".join(f"{k}={a.get(k)!r} there, {b.get(k)!r} now" for k in keys) or \
            f"budget {old.get('budget')} there, {config['budget']} now"
        raise ValueError(f"run {rd.path} was {'finished' if rd.is_finished() else 'started'} with other settings "
                         f"({what}); use the same --scale and --set, another --results, or delete that directory")
    if rd.is_finished():
        return "finished"
    if not job.resume:
        raise ValueError(f"run {rd.path} exists but is unfinished: resume it with --resume, or delete it")
    return "resume"


def log_line(job: Job, text: str) -> None:
    """Append one time-stamped line about ``job`` to its log file (if it has one)."""
    if not job.log:
        return
    Path(job.log).parent.mkdir(parents=True, exist_ok=True)
    with open(job.log, "a") as f:
        f.write(f"{time.strftime('%Y-%m-%dT%H:%M:%S')} {job.key} {text}\n")


def _progress_text(row: dict, budget: int) -> str:
    parts = [f"step {row['step']}", f"env_steps {row['env_steps']}/{budget} ({100 * row['env_steps'] / budget:.1f}%)",
             f"wall {row['wall_time'] / 3600:.2f}h"]
    for k in ("stage", "generation", "eval_score", "best_score", "design_success"):
        v = row.get(k)
        if v is not None and v == v:  # skip NaN
            parts.append(f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {v}")
    return " ".join(parts)


# ---------------------------------------------------------------------------------------- one job
def _mid_step_checkpoint(rd, ctx, interval, clock, at_start: dict, start: float):
    """``ctx.on_chunk`` for one step: when ``interval`` seconds have passed since the last checkpoint,
    save the state the step started from (``at_start``: the algorithm, the ledger, the step and row
    counts) with the trainings the step has finished (``ctx.partial_state()``); resumed, the step is
    replayed from there and gets those trainings back (Context.map)."""
    def save():
        now = time.perf_counter()
        if now - clock["last"] >= interval:
            rd.save_checkpoint(at_start["step"], {**at_start, "wall_time": now - start,
                                                  "partial": ctx.partial_state()})
            clock["last"] = time.perf_counter()
    return save


def _mapper(job: Job):
    """How a job trains its population's controllers: in-process, a process pool, or Ray tasks."""
    if job.workers <= 1:
        return None, None
    if job.executor == "ray":
        import ray

        @ray.remote(num_cpus=1)
        def remote(fn, kw):
            _worker_init()
            return fn(**kw)

        return (lambda fn, jobs: ray.get([remote.remote(fn, kw) for kw in jobs])), None
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    pool = ProcessPoolExecutor(job.workers, mp_context=mp.get_context("spawn"), initializer=_worker_init)
    return (lambda fn, jobs: list(pool.map(_call, [(fn, kw) for kw in jobs]))), pool


def _worker_init():
    """One core per worker process: the pool is the parallelism. Several processes each running
    numba's and torch's thread pools on the same cores slow each other down many times over.

    Signals: Ctrl-C reaches every process of the terminal's group, so a worker ignores SIGINT and
    leaves the stopping to its parent; SIGTERM (what the parent sends to stop it) unwinds the worker
    like an exception, so a job in it releases its run's lock on the way out."""
    import signal

    import numba
    import torch
    numba.set_num_threads(1)
    torch.set_num_threads(1)
    global _IN_WORKER
    _IN_WORKER = True
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _stop_on_signal)
    catch_stops_in_callbacks()


def catch_stops_in_callbacks():
    """A stop raised while Python code runs as a C callback (numba's compiler calls back into
    llvmlite while it compiles a kernel) cannot unwind: Python prints "Exception ignored" with a
    traceback and goes on. Such a stop is signalled again instead, silently, until it lands in
    ordinary code (as SIGTERM, which the runner and its workers both turn into :class:`Stopped`)."""
    import signal
    import sys
    import threading

    default = sys.unraisablehook
    if getattr(default, "resignals_stops", False):
        return

    def hook(u):
        if not isinstance(u.exc_value, (Stopped, KeyboardInterrupt)):
            return default(u)
        while True:  # from another thread, a moment later: a signal sent from here would be handled here
            try:
                threading.Timer(0.05, os.kill, (os.getpid(), signal.SIGTERM)).start()
                return
            except (Stopped, KeyboardInterrupt):  # one more stop came in meanwhile: still one re-signal
                continue

    hook.resignals_stops = True
    sys.unraisablehook = hook


class Stopped(BaseException):
    """A runner or worker told to stop (Ctrl-C, SIGTERM): not an ``Exception``, so it unwinds
    through the job's cleanup without being reported as the job's failure."""


_IN_WORK = False  # a worker process is inside a job or a training (its cleanup must run)


def _stop_on_signal(signum, frame):
    if _IN_WORKER and not _IN_WORK:  # an idle pool worker: nothing to clean up
        os._exit(128 + signum)
    raise Stopped(f"signal {signum}")


_IN_WORKER = False


def _in_worker(fn, *args, **kwargs):
    """Run ``fn`` in a pool worker so that a SIGTERM unwinds it (cleanup runs) and then ends the worker."""
    global _IN_WORK
    _IN_WORK = True
    try:
        return fn(*args, **kwargs)
    except Stopped:
        os._exit(143)
    finally:
        _IN_WORK = False


def stop_pool(pool) -> None:
    """Stop a process pool now: its workers are terminated (SIGTERM, then SIGKILL after 10 s), not
    waited for, and the pool is shut down without running what was queued."""
    procs = list(getattr(pool, "_processes", {}).values())
    for proc in procs:
        if proc.is_alive():
            proc.terminate()
    for proc in procs:
        proc.join(10)
        if proc.is_alive():
            proc.kill()
            proc.join(5)
    pool.shutdown(wait=False, cancel_futures=True)


def _call(item):
    fn, kw = item
    return _in_worker(fn, **kw)


def test_controller(task, body, controller, episodes: int = TEST_EPISODES) -> list[float]:
    """Returns of deterministic test episodes of ``controller`` on ``body`` (not counted in any budget)."""
    from .envs import play_episode
    return [play_episode(task, body, controller)[0] for _ in range(episodes)]


def run_job(job: Job, report=None) -> dict:
    """Run (or resume, or skip) one job; returns its outcome. ``report(key, spent, budget)`` gets progress."""
    rd = RunDir(job.path)
    try:
        config = job_config(job)
        state = check_run_dir(job, config)
    except ValueError as exc:
        return {"job": job.key, "status": "error", "message": str(exc), "run_dir": str(rd.path)}
    if state == "finished":
        return {"job": job.key, "status": "skipped (finished)", "run_dir": str(rd.path)}
    try:
        rd.lock()
    except LockedError as exc:
        return {"job": job.key, "status": "locked", "message": str(exc), "run_dir": str(rd.path)}
    pool = None
    try:
        cls = resolve_algorithm(job.algo)
        task = resolve_task(job.task)
        cfg = cls.Config.preset(job.scale).with_overrides(job.overrides)
        budget = config["budget"]
        mapper, pool = _mapper(job)
        ctx = Context(task, budget, job.scale, mapper=mapper, device=job.device)
        ctx.chunk = max(1, int(job.workers))
        algo = cls(task, cfg, job.seed, ctx)  # before any file is written: a late bad value leaves nothing
        if state == "new":
            for stale in (rd.progress_path, rd.summary_path):
                stale.unlink(missing_ok=True)
            atomic_write_json(rd.config_path, config)
        rows, step, wall0 = [], 0, 0.0
        if state == "resume":
            payload = rd.load_latest_checkpoint(warn=lambda m: _warn(report, job, m))
            if payload is not None:
                algo.load_state_dict(payload["algo"])
                ctx._spent_closed, ctx.units = payload["spent"], payload["units"]
                ctx.largest_unit = payload.get("largest_unit", 0)
                step, wall0 = payload["step"], payload["wall_time"]
                ctx.resume_partial(payload.get("partial") or {})  # a step checkpointed while it ran
                rows = rd.read_progress()[:payload["n_rows"]]
                found = [int(float(r.get("step") or 0)) for r in rows]
                if found != list(range(1, payload["n_rows"] + 1)):
                    raise ValueError(
                        f"{rd.progress_path} does not match the checkpoint of step {step}: the checkpoint needs "
                        f"rows for steps 1-{payload['n_rows']}, the file has {len(found)} row(s)"
                        f"{' (steps ' + _ranges(found) + ')' if found else ''}; restore the file (e.g. from git) "
                        f"or delete {rd.path} to start the run again")
                log_line(job, f"resumed at step {step} ({ctx.spent} env steps)")
            else:
                rows = []
        if not rows:
            log_line(job, f"started (scale {job.scale}, budget {budget} env steps)")
        rd.write_progress(rows)
        start = time.perf_counter() - wall0
        clock = {"last": time.perf_counter()}  # when the last checkpoint was written
        if report:
            report(job.key, ctx.spent, budget)
        idle = 0  # steps in a row that spent no env step: a run that can never finish
        while not ctx.exhausted and not algo.finished:
            t0, s0, u0 = time.perf_counter(), ctx.spent, ctx.units
            ctx.begin_step()
            if algo.partial_steps:  # checkpoints between the step's trainings: the state it started from
                ctx.on_chunk = _mid_step_checkpoint(rd, ctx, job.checkpoint_interval, clock, {
                    "algo": copy.deepcopy(algo.state_dict()), "spent": ctx.spent, "units": ctx.units,
                    "largest_unit": ctx.largest_unit, "step": step, "n_rows": len(rows)}, start)
            rec = algo.step()
            ctx.end_step()
            step += 1
            idle = idle + 1 if ctx.spent == s0 else 0
            if ctx.units == u0 and ctx.spent > s0:  # a step of its own envs (an iteration) is one unit
                ctx.unit_done(ctx.spent - s0)
            now = time.perf_counter()
            row = {"step": step, "env_steps": ctx.spent, "wall_time": round(now - start, 3),
                   "steps_per_s": (ctx.spent - s0) / max(now - t0, 1e-9), "units": ctx.units}
            row.update({k: v for k, v in rec.items() if k not in row})
            rows.append(row)
            rd.write_progress(rows)
            log_line(job, _progress_text(row, budget))
            if idle >= MAX_IDLE_STEPS:
                raise ValueError(f"{idle} steps in a row spent no env step, so the budget can never "
                                 f"be spent; check the settings (--set {_fmt_sets(job.overrides) or '...'})")
            if report:
                report(job.key, ctx.spent, budget)
            if now - clock["last"] >= job.checkpoint_interval or ctx.exhausted or algo.finished:
                rd.save_checkpoint(step, {"algo": algo.state_dict(), "spent": ctx.spent, "units": ctx.units,
                                          "largest_unit": ctx.largest_unit,
                                          "step": step, "wall_time": now - start, "n_rows": len(rows)})
                clock["last"] = time.perf_counter()
        body, controller = algo.best()
        from .bodies import save_body
        if body is None:  # no valid body found: every test episode ends at once with reward 0
            returns = [0.0] * TEST_EPISODES
        else:
            returns = test_controller(task, body, controller)
            save_body(body, rd.path / "best_body.json")
            controller.save(rd.path / "best_controller.pt")
        summary = {"status": "finished", "task": job.task, "algo": cls.name, "seed": job.seed, "scale": job.scale,
                   "final_score": float(np.mean(returns)), "test_returns": returns,
                   "best_train_score": rows[-1].get("best_score") if rows else None,
                   "env_steps": ctx.spent, "budget": budget, "overshoot": max(ctx.spent - budget, 0),
                   "units": ctx.units, "largest_unit": ctx.largest_unit, "steps": step,
                   "wall_time": time.perf_counter() - start,
                   "best_body": None if body is None else np.asarray(body).tolist()}
        summary.update(algo.summary())  # what an algorithm keeps beside its final score
        atomic_write_json(rd.summary_path, summary)
        log_line(job, f"finished: final score {summary['final_score']:.4f}")
        return {"job": job.key, "status": "finished", "final_score": summary["final_score"], "run_dir": str(rd.path)}
    except ValueError as exc:
        return {"job": job.key, "status": "error", "message": str(exc), "run_dir": str(rd.path)}
    except Exception as exc:  # keep the other jobs going; the traceback goes to the run directory
        (rd.path / "error.txt").write_text(traceback.format_exc())
        return {"job": job.key, "status": "failed", "message": f"{exc.__class__.__name__}: {exc} "
                f"(traceback in {rd.path / 'error.txt'})", "run_dir": str(rd.path)}
    except BaseException:  # stopped (Ctrl-C, SIGTERM): stop the job's own workers at once
        if pool is not None:
            stop_pool(pool)
            pool = None
        raise
    finally:
        if pool is not None:
            pool.shutdown()
        rd.unlock()


MAX_IDLE_STEPS = 20


def _fmt_sets(overrides: dict) -> str:
    return " ".join(f"{k}={v}" for k, v in overrides.items())


def _ranges(steps: list[int]) -> str:
    """[1, 2, 3, 5, 6] -> "1-3, 5-6"."""
    out, start = [], None
    for i, s in enumerate(steps):
        if start is None:
            start = s
        if i + 1 == len(steps) or steps[i + 1] != s + 1:
            out.append(f"{start}-{s}" if s != start else f"{s}")
            start = None
    return ", ".join(out)


def _plain(d):
    import json
    return json.loads(json.dumps(d))


def _warn(report, job, message):
    if report is not None:
        report(job.key, None, message)
    else:
        print(f"warning: {job.key}: {message}")


# ---------------------------------------------------------------------------------------- many jobs
def run_jobs(jobs: list[Job], n_parallel: int = 1, executor: str = "local", progress: bool = True) -> list[dict]:
    """Run jobs, ``n_parallel`` at a time, with progress bars; returns each job's outcome in order."""
    from tqdm import tqdm

    todo = [j for j in jobs if not RunDir(j.path).is_finished()]  # (plan_jobs checked their settings)
    outcomes = {j.key: {"job": j.key, "status": "skipped (finished)", "run_dir": str(j.path)}
                for j in jobs if j not in todo}
    if not todo:
        return [outcomes[j.key] for j in jobs]
    budgets = {j.key: scale_budget(j.task, j.scale) for j in todo}
    overall = tqdm(total=sum(budgets.values()), unit="step", unit_scale=True, desc="all jobs",
                   disable=not progress, position=0)
    bars, spent = {}, {k: 0 for k in budgets}

    def report(key, value, total_or_msg):
        if value is None:  # a warning
            tqdm.write(f"warning: {key}: {total_or_msg}")
            return
        if key not in bars:
            bars[key] = tqdm(total=total_or_msg, unit="step", unit_scale=True, desc=key, leave=False,
                             disable=not progress, position=len(bars) + 1)
        bars[key].n = min(value, bars[key].total)
        bars[key].refresh()
        overall.update(min(value, budgets[key]) - spent[key])
        spent[key] = min(value, budgets[key])

    try:
        if executor == "ray":
            results = _run_ray(todo, report)
        elif n_parallel <= 1:
            results = [run_job(j, report) for j in todo]
        else:
            results = _run_pool(todo, n_parallel, report)
    finally:
        for b in bars.values():
            b.close()
        overall.close()
    for j, r in zip(todo, results):
        outcomes[j.key] = r
    return [outcomes[j.key] for j in jobs]


def _run_pool(jobs, n_parallel, report):
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    ctx = mp.get_context("spawn")
    manager = ctx.Manager()
    queue = manager.Queue()
    pool = ProcessPoolExecutor(n_parallel, mp_context=ctx, initializer=_worker_init)
    try:
        futures = [pool.submit(_run_job_reporting, j, queue) for j in jobs]
        while not all(f.done() for f in futures):
            _drain(queue, report)
            time.sleep(0.2)
        _drain(queue, report)
        results = []
        for j, f in zip(jobs, futures):
            try:
                results.append(f.result())
            except Exception as exc:  # the worker process died
                results.append({"job": j.key, "status": "failed", "message": f"{exc.__class__.__name__}: {exc}",
                                "run_dir": str(j.path)})
        pool.shutdown()
    except BaseException:  # Ctrl-C or SIGTERM in the parent: no worker outlives it
        stop_pool(pool)
        raise
    finally:
        manager.shutdown()
    return results


def _run_job_reporting(job, queue):
    return _in_worker(run_job, job, report=lambda *a: queue.put(a))


def _drain(queue, report):
    while True:
        try:
            item = queue.get_nowait()
        except Exception:
            return
        report(*item)


def _run_ray(jobs, report):
    import ray
    from ray.util.queue import Queue

    if not ray.is_initialized():
        ray.init(address=os.environ.get("RAY_ADDRESS") or None, include_dashboard=False,
                 log_to_driver=False, ignore_reinit_error=True)
    queue = Queue()

    @ray.remote(num_cpus=1)
    def remote_job(job, queue):
        _worker_init()  # Ray gives each task one CPU: numba's threads must not oversubscribe it
        return run_job(job, report=lambda *a: queue.put(a))

    refs = [remote_job.remote(j, queue) for j in jobs]
    pending = list(refs)
    while pending:
        _, pending = ray.wait(pending, timeout=0.2)
        while not queue.empty():
            report(*queue.get())
    while not queue.empty():
        report(*queue.get())
    return ray.get(refs)


def default_workers(jobs: int) -> int:
    return max(1, (os.cpu_count() or 1) // max(jobs, 1))


__all__ = ["Job", "parse_seeds", "plan_jobs", "run_job", "run_jobs", "test_controller"]
