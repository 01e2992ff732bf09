"""The runner: (task, algorithm, seed) jobs in parallel, each resumable, each audited against its budget.

``cuco-bench run --algo ga --task lifter --seeds 0-6 --scale small --jobs 2`` plans one job per
seed, skips finished runs, and runs the rest in worker processes (or as Ray tasks with
``--executor ray``), showing a progress bar per job and one overall. A job logs a progress row after
every algorithm step, checkpoints now and then, and at the end tests the best body and controller on
5 deterministic episodes. ``--resume`` continues killed runs from their last intact checkpoint of their
own (a checkpoint carries its run's identity); ``--restart`` starts unfinished runs over on purpose.
"""

from __future__ import annotations

import copy
import time
import traceback

import numpy as np
import torch

from . import provenance
from . import tensorboard as tb
from .algorithm import Context
from .atomic import atomic_write_bytes, atomic_write_json
from .bodies import save_body
from .envs import play_episode
from .errors import UserError
from .executors import Stopped, holding_stops, make_executor
from .jobs import TEST_EPISODES, Job, check_run_dir, format_sets, job_config
from .locks import LockedError
from .outcome import Outcome, Status
from .registry import resolve_algorithm, resolve_task
from .reporters import Checkpoints, LogFile, PrintWarnings, ProgressRows
from .store import SUMMARY_FORMAT, RunDir, run_identity


# ---------------------------------------------------------------------------------------- one job
def test_controller(task, body, controller, episodes: int = TEST_EPISODES) -> list[float]:
    """Returns of deterministic test episodes of ``controller`` on ``body`` (not counted in any budget)."""
    return [play_episode(task, body, controller)[0] for _ in range(episodes)]


class JobRun:
    """One job's run: :meth:`open` (settings, lock, algorithm, resume), :meth:`loop` (steps until the
    budget is spent), :meth:`finish` (the test of the best body and controller, summary.json),
    :meth:`close` (workers and lock released)."""

    def __init__(self, job: Job, reporters=()):
        self.job, self.rd = job, RunDir(job.path)
        self.reporters = list(reporters)
        self.executor, self.locked = None, False
        self.rows, self.step, self.resumed_at = [], 0, None
        self.running = 0  # the step under way (or the last one, between two)
        self.started = None  # perf_counter at the run's start (after open)
        self.threads = None  # torch's threads before the job, restored by close

    def emit(self, hook: str, *args) -> None:
        for r in self.reporters:
            getattr(r, hook)(self, *args)

    def wall_time(self) -> float:
        return time.perf_counter() - self.started

    @property
    def done(self) -> bool:
        return self.ctx.exhausted or self.algo.finished

    @property
    def paused(self) -> bool:
        """The run reached the job's ``stop_after`` step before its end: it stops there, unfinished."""
        return bool(self.job.stop_after) and self.step >= self.job.stop_after and not self.done

    def checkpoint(self) -> dict:
        """What a checkpoint after the current step holds."""
        return {
            "algo": self.algo.state_dict(),
            **self.ctx.ledger.state_dict(),
            "step": self.step,
            "wall_time": self.wall_time(),
            "n_rows": len(self.rows),
        }

    def step_start(self) -> dict | None:
        """What a checkpoint inside the step about to run holds besides the step's finished map jobs: the
        state it starts from (None: the algorithm is checkpointed between steps only)."""
        if not self.algo.partial_steps:
            return None
        return {
            "algo": copy.deepcopy(self.algo.state_dict()),
            **self.ctx.ledger.state_dict(),
            "step": self.step,
            "n_rows": len(self.rows),
        }

    def mid_step(self, at_start: dict) -> dict:
        """A checkpoint inside the running step: :meth:`step_start`'s, with the map jobs finished so far."""
        return {**at_start, "wall_time": self.wall_time(), "partial": self.ctx.replay.partial_state()}

    def between_chunks(self, fn) -> None:
        """Call ``fn()`` between two chunks of jobs of the step's map calls (a mid-step checkpoint)."""
        self.ctx.workers.on_chunk = fn

    # ---- open
    def open(self, state: str, config: dict) -> None:
        """Lock the run directory, build the algorithm, and restore the latest checkpoint (``state``
        "resume") or start afresh ("new")."""
        job, rd = self.job, self.rd
        rd.lock()
        self.locked = True
        # One torch thread, wherever the job runs (inline for --jobs 1, in a pool worker otherwise, on
        # any number of cores): a product's sums split over threads come out in a different order, and
        # one such difference changes every later update. Parallelism is across jobs and --workers.
        self.threads = torch.get_num_threads()
        torch.set_num_threads(1)
        self.cls, self.task = resolve_algorithm(job.algo), resolve_task(job.task)
        cfg = self.cls.Config.preset(job.scale).with_overrides(job.overrides)
        self.budget = config["budget"]
        self.run_id = run_identity(config)  # what its checkpoints carry, and what it resumes from
        # the population's trainings: in this process, or over the job's workers (processes or Ray tasks)
        self.executor = make_executor(job.executor if job.workers > 1 else "local", job.workers)
        self.ctx = Context(self.task, self.budget, job.scale, mapper=self.executor, device=job.device)
        self.ctx.workers.chunk = max(1, int(job.workers))
        self.algo = self.cls(self.task, cfg, job.seed, self.ctx)  # before any file is written
        if state == "new":  # (a run started over with --restart: what it had done goes)
            for stale in (rd.progress_path, rd.summary_path):
                stale.unlink(missing_ok=True)
            rd.clear_checkpoints()
            atomic_write_json(rd.config_path, config)
        wall0 = 0.0
        if state == "resume":
            payload = rd.load_latest_checkpoint(
                warn=lambda m: self.emit("warning", m), run_id=self.run_id, required=True
            )
            if payload is not None:
                self.algo.load_state_dict(payload["algo"])
                self.ctx.ledger.load_state_dict(payload)
                self.ctx.replay.resume(payload.get("partial") or {})
                self.step, wall0 = payload["step"], payload["wall_time"]
                self.rows = self._rows_of(payload)
                self.resumed_at = self.step
        self.started = time.perf_counter() - wall0
        self.ctx.ledger.on_unit = lambda: self.emit("unit", self.unit_info())
        self.emit(
            "start",
            {
                "job": job.key,
                "scale": job.scale,
                "budget": self.budget,
                "spent": self.ctx.spent,
                "units": self.ctx.ledger.units,
                "resumed_at": self.resumed_at,
                "kept": self.ctx.replay.kept,
            },
        )
        moved = provenance.record(rd.path, self.step, "start" if self.resumed_at is None else "resume")
        if moved:
            self.emit("warning", moved)

    def unit_info(self) -> dict:
        """What the ``unit`` hook of the reporters gets (see :meth:`Reporter.unit`)."""
        return {"step": self.running, "units": self.ctx.ledger.units, "spent": self.ctx.spent, "budget": self.budget}

    def _rows_of(self, payload) -> list:
        rows = self.rd.read_progress()[: payload["n_rows"]]
        found = [int(float(r.get("step") or 0)) for r in rows]
        if found != list(range(1, payload["n_rows"] + 1)):
            raise UserError(
                f"{self.rd.progress_path} does not match the checkpoint of step {payload['step']}: the checkpoint "
                f"needs rows for steps 1-{payload['n_rows']}, the file has {len(found)} row(s)"
                f"{' (steps ' + _ranges(found) + ')' if found else ''}; restore the file (e.g. from git) "
                f"or delete {self.rd.path} to start the run again"
            )
        return rows

    # ---- loop
    def loop(self) -> None:
        ctx, algo, ledger = self.ctx, self.algo, self.ctx.ledger
        idle = 0  # steps in a row that spent no env step: a run that can never finish
        while not self.done and not self.paused:
            s0, u0 = ledger.spent, ledger.units
            ctx.replay.begin_step()
            self.running = self.step + 1
            self.emit("before_step")
            rec = algo.step()
            ctx.replay.end_step()
            self.step += 1
            idle = idle + 1 if ctx.spent == s0 else 0
            if ledger.units == u0 and ledger.spent > s0:  # a step of its own envs (an iteration) is one unit
                ledger.unit_done(ledger.spent - s0)
            wall = time.perf_counter() - self.started
            # the step's rate over its whole wall time: a step resumed from a checkpoint inside it
            # began before the resumption (the checkpoint's wall time holds its earlier part)
            step_wall = wall - (float(self.rows[-1]["wall_time"]) if self.rows else 0.0)
            row = {
                "step": self.step,
                "env_steps": ctx.spent,
                "wall_time": round(wall, 3),
                "steps_per_s": (ctx.spent - s0) / max(step_wall, 1e-9),
                "units": ledger.units,
            }
            row.update({k: v for k, v in rec.items() if k not in row})
            self.rows.append(row)
            self.emit("step", row)
            if idle >= MAX_IDLE_STEPS:
                raise UserError(
                    f"{idle} steps in a row spent no env step, so the budget can never "
                    f"be spent; check the settings (--set {format_sets(self.job.overrides) or '...'})"
                )

    # ---- finish
    def finish(self) -> dict:
        job, rd, ctx = self.job, self.rd, self.ctx
        body, controller = self.algo.best()
        if body is None:  # no valid body found: every test episode ends at once with reward 0
            returns = [0.0] * TEST_EPISODES
        else:
            returns = test_controller(self.task, body, controller)
            save_body(body, rd.path / "best_body.json")
            controller.save(rd.path / "best_controller.pt")
        summary = {
            "format": SUMMARY_FORMAT,
            "status": "finished",
            "task": job.task,
            "algo": job.algo,
            "seed": job.seed,
            "scale": job.scale,
            "final_score": float(np.mean(returns)),
            "test_returns": returns,
            "best_train_score": _number(self.rows[-1].get("best_score")) if self.rows else None,
            "env_steps": ctx.spent,
            "budget": self.budget,
            "overshoot": max(ctx.spent - self.budget, 0),
            "units": ctx.ledger.units,
            "largest_unit": ctx.ledger.largest_unit,
            "steps": self.step,
            "wall_time": self.wall_time(),
            "best_body": None if body is None else np.asarray(body).tolist(),
        }
        summary.update(self.algo.summary())  # what an algorithm keeps beside its final score
        atomic_write_json(rd.summary_path, summary)
        if job.drop_checkpoints:  # after the summary: a run killed before it resumes from them
            drop_checkpoints(rd, lambda m: self.emit("warning", m))
        self.emit("finish", summary)
        return summary

    # ---- close
    def close(self, stopped: bool = False) -> None:
        if self.executor is not None:
            self.executor.stop() if stopped else self.executor.close()
            self.executor = None
        if self.locked:
            self.rd.unlock()
            self.locked = False
        if self.threads is not None:
            torch.set_num_threads(self.threads)
            self.threads = None


def drop_checkpoints(rd: RunDir, warn) -> None:
    """``--drop-checkpoints``: a finished run's checkpoints go (its config, progress rows, summary, best
    body and controller stay), as for runs committed to a repository (the campaign); one that cannot be
    deleted is a warning, not a failed run."""
    try:
        rd.clear_checkpoints()
    except OSError as exc:
        warn(f"the finished run's checkpoints in {rd.ckpt_dir} could not be deleted: {exc}")


def run_job(job: Job, reporters=None) -> Outcome:
    """Run (or resume, or skip) one job; returns its :class:`~cuco_bench.outcome.Outcome`, which a run
    that got as far as its lock also records as its ``outcome.json``. ``reporters``: observers of the
    run besides its progress rows, log file and checkpoints (default: warnings printed)."""
    rd = RunDir(job.path)
    run_dir = str(rd.path)
    try:
        config = job_config(job)
        state = check_run_dir(job, config)
    except UserError as exc:
        return Outcome(job.key, Status.ERROR, run_dir, message=str(exc))
    if state == "finished":
        if job.drop_checkpoints and rd.checkpoints():  # a run stopped between its summary and their removal
            drop_checkpoints(rd, lambda m: print(f"warning: {job.key}: {m}"))
        return Outcome(job.key, Status.SKIPPED, run_dir)
    extra = [PrintWarnings()] if reporters is None else list(reporters)
    events = [tb.TensorBoardEvents()] if job.tensorboard and tb.available() else []
    run = JobRun(
        job,
        [
            ProgressRows(),
            *events,
            *([LogFile(job.log)] if job.log else []),
            *extra,
            Checkpoints(job.checkpoint_interval),
        ],
    )
    try:
        run.open(state, config)
        run.loop()
        if run.paused:  # --stop-after: saved where it stands, resumed by a later --resume without it
            run.emit("stop")
            return recorded(Outcome(job.key, Status.PAUSED, run_dir, step=run.step), run)
        summary = run.finish()
        return recorded(Outcome(job.key, Status.FINISHED, run_dir, final_score=summary["final_score"]), run)
    except LockedError as exc:  # (another runner's directory: nothing is written there)
        return Outcome(job.key, Status.LOCKED, run_dir, message=str(exc))
    except UserError as exc:  # the user's mistake: one line
        return recorded(Outcome(job.key, Status.ERROR, run_dir, message=str(exc)), run)
    except Exception as exc:  # a bug (cuco-bench's or a plugin's): the other jobs go on, the traceback is kept
        trace = traceback.format_exc()
        where = f"traceback in {rd.path / 'error.txt'}"
        try:
            atomic_write_bytes(rd.path / "error.txt", trace.encode())
        except OSError as write_exc:  # (a full disk: the job's own error comes first)
            where = f"its traceback could not be written: {write_exc}"
        message = f"{exc.__class__.__name__}: {exc} ({where})"
        return recorded(Outcome(job.key, Status.FAILED, run_dir, message=message, traceback=trace), run)
    except (Stopped, KeyboardInterrupt):  # Ctrl-C, SIGTERM: save what is unsaved, stop the workers at once
        try:
            if run.started is not None:
                with holding_stops():  # the stopping parent's own SIGTERM to its workers follows at once
                    run.emit("stop")
        finally:
            run.close(stopped=True)
        raise
    except BaseException:
        run.close(stopped=True)
        raise
    finally:
        run.close()


def recorded(outcome: Outcome, run: JobRun) -> Outcome:
    """``outcome``, recorded in the run directory if the run holds its lock (one that cannot be written
    is a warning: the outcome itself still reaches the caller)."""
    if run.locked:
        try:
            outcome.write()
        except OSError as exc:
            run.emit("warning", f"its outcome could not be recorded: {exc}")
    return outcome


MAX_IDLE_STEPS = 20


def _number(v):
    """A progress row's value as a number (rows read back from progress.csv on resume hold strings)."""
    if isinstance(v, str):
        try:
            return float(v) if v.strip() else None
        except ValueError:
            return v
    return v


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


# ---------------------------------------------------------------------------------------- many jobs


__all__ = ["JobRun", "Outcome", "Status", "drop_checkpoints", "run_job", "test_controller"]
