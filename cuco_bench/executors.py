"""Where work runs: in this process, in a pool of worker processes, or as Ray tasks, behind one
interface (:class:`Executor`) that the runner uses at both of its levels: for the jobs of a
``cuco-bench run`` and for the controller trainings of a population method's generation.

``executor.map(fn, kwargs_list)`` returns ``[fn(**kw) for kw in kwargs_list]`` in order, calling
``poll()`` while it waits. ``executor.sink(handler)`` gives the tasks a picklable callable whose
calls reach ``handler`` in this process (directly for the inline executor, through a queue that
``map`` drains for the others): how a job in a worker reports progress to the bars of its parent.

Workers run one thread each (:func:`worker_init`): the pool is the parallelism. Stopping: Ctrl-C
and SIGTERM become :class:`Stopped`, which unwinds a job's cleanup (its lock is released), and a pool
is stopped at once (:meth:`ProcessPool.stop`), no worker outliving its parent. A parent that dies
without stopping its pool (``kill -9``, the OOM killer) takes its workers with it too: each worker
(and the pool's queue manager) notices its parent's death (:func:`die_with_parent`) and stops as on
SIGTERM, a job in it saving what it has and releasing its lock.
"""

from __future__ import annotations

import contextlib
import ctypes
import multiprocessing as mp
import os
import signal
import sys
import threading
import time
from concurrent.futures import ProcessPoolExecutor, wait
from multiprocessing.managers import SyncManager

import numba

from .errors import UserError


class Stopped(BaseException):
    """A runner or worker told to stop (Ctrl-C, SIGTERM): not an ``Exception``, so it unwinds
    through the job's cleanup without being reported as the job's failure."""


_IN_WORKER = False  # this process is a pool worker
_IN_WORK = False  # a worker process is inside a task (its cleanup must run)
_HOLDING = False  # a stop's own cleanup is saving work: a later SIGTERM must not cut it short


def stop_on_signal(signum, frame):
    """The SIGTERM handler of the command line and its workers: raise :class:`Stopped` (an idle
    worker just exits: it has nothing to clean up). While a stop saves its work
    (:func:`holding_stops`) a further SIGTERM, such as the one a stopping parent sends its workers
    after the terminal's, is ignored: the stop under way ends the process anyway."""
    if _IN_WORKER and not _IN_WORK:
        os._exit(128 + signum)
    if _HOLDING:
        return
    raise Stopped(f"signal {signum}")


@contextlib.contextmanager
def holding_stops():
    """Inside this block, SIGTERM does not interrupt (the runner saves a stopped run's checkpoint in one)."""
    global _HOLDING
    before, _HOLDING = _HOLDING, True
    try:
        yield
    finally:
        _HOLDING = before


def catch_stops_in_callbacks():
    """A stop raised while Python code runs as a C callback (numba's compiler calls back into
    llvmlite while it compiles a kernel) cannot unwind: Python prints "Exception ignored" with a
    traceback and goes on. Such a stop is signalled again instead, silently, until it lands in
    ordinary code (as SIGTERM, which the runner and its workers both turn into :class:`Stopped`)."""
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


def worker_init():
    """One core per worker process: the pool is the parallelism. Several processes each running
    numba's and torch's thread pools on the same cores slow each other down many times over.

    Signals: Ctrl-C reaches every process of the terminal's group, so a worker ignores SIGINT and
    leaves the stopping to its parent; SIGTERM (what the parent sends to stop it) unwinds the worker
    like an exception, so a job in it releases its run's lock on the way out."""
    import torch  # (import cost: the command line loads this module; only a worker needs torch)

    numba.set_num_threads(1)
    torch.set_num_threads(1)
    global _IN_WORKER
    _IN_WORKER = True
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, stop_on_signal)
    catch_stops_in_callbacks()


PR_SET_PDEATHSIG = 1  # linux/prctl.h
PARENT_POLL_S = 0.5  # how often a worker looks whether its parent still runs
PARENT_GONE_GRACE_S = 60  # then how long its stop may take (saving a job's checkpoint) before it just exits


def die_with_parent(parent: int) -> None:
    """End this process when process ``parent`` (the one that started it) dies, however it dies.

    On Linux the kernel sends SIGTERM at the parent's death (``prctl(PR_SET_PDEATHSIG)``: the death of
    the thread that started this process, for a pool the thread that calls ``map``, the runner's
    main thread); everywhere, a thread looks every :data:`PARENT_POLL_S` seconds whether the parent
    pid is still this process's parent, and sends the SIGTERM itself where no kernel did. SIGTERM
    stops a worker as a stopping parent's would (:func:`stop_on_signal`); one still running
    :data:`PARENT_GONE_GRACE_S` seconds later is ended."""
    armed = False
    if sys.platform.startswith("linux"):
        try:
            armed = ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0) == 0
        except (OSError, AttributeError):
            armed = False

    def watch():
        while os.getppid() == parent:
            time.sleep(PARENT_POLL_S)
        if not armed or os.getppid() != parent:  # (the parent died before the kernel was told)
            os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(PARENT_GONE_GRACE_S)
        os._exit(128 + int(signal.SIGTERM))

    if os.getppid() != parent:  # died already
        armed = False
    threading.Thread(target=watch, name="cuco-bench-parent-watch", daemon=True).start()


def pool_worker_init(parent: int) -> None:
    """A :class:`ProcessPool` worker's start: :func:`worker_init`, then :func:`die_with_parent`."""
    worker_init()
    die_with_parent(parent)


def _in_worker(fn, kw):
    """Run ``fn(**kw)`` in a pool worker so that a SIGTERM unwinds it (cleanup runs) and then ends the worker."""
    global _IN_WORK
    _IN_WORK = True
    try:
        return fn(**kw)
    except Stopped:
        os._exit(143)
    finally:
        _IN_WORK = False


def _results(items, get, on_error):
    """``[get(item) for item in items]``; ``on_error(i, exc)`` stands in for an item whose ``get`` raised."""
    out = []
    for i, f in enumerate(items):
        try:
            out.append(get(f))
        except Exception as exc:
            if on_error is None:
                raise
            out.append(on_error(i, exc))
    return out


class Executor:
    """Runs tasks ``fn(**kw)``; see the module docstring."""

    def map(self, fn, kwargs_list, poll=None, on_error=None, retry=None) -> list:
        """``[fn(**kw) for kw in kwargs_list]``, in order. ``poll()`` is called while waiting;
        ``on_error(i, exc)`` gives the result of a task that raised (None: the error propagates);
        ``retry(i, kw, exc, attempt)``: the arguments to run task ``i`` with again when the machine under
        it was lost (:class:`Ray` only: a local task's machine is this one)."""
        raise NotImplementedError

    def sink(self, handler):
        """A picklable callable for the tasks: ``sink(*item)`` calls ``handler(*item)`` here."""
        return handler

    def close(self) -> None:
        """Release the workers, letting what runs finish."""

    def stop(self) -> None:
        """Stop now: running tasks are ended, queued ones dropped."""
        self.close()

    def __call__(self, fn, kwargs_list):  # the mapper a Context takes
        return self.map(fn, kwargs_list)


class Inline(Executor):
    """In this process, one task after the other."""

    def map(self, fn, kwargs_list, poll=None, on_error=None, retry=None) -> list:
        return _results(kwargs_list, lambda kw: fn(**kw), on_error)


class _QueueSink:
    def __init__(self, queue):
        self.queue = queue

    def __call__(self, *item):
        try:
            self.queue.put(item)
        except (OSError, EOFError):  # the parent (and its queue) is gone: no one to show it to
            pass


# multiprocessing's resource tracker (a process of its own, started with this interpreter's -W options)
# warns of "leaked semaphore objects" when the runner is killed (SIGKILL) before it could release the
# pool's semaphores; it removes them all the same, so the warning would be the user's only noise
QUIET_RESOURCE_TRACKER = "ignore::UserWarning:multiprocessing.resource_tracker"


class ProcessPool(Executor):
    """``workers`` spawned processes of one thread each."""

    def __init__(self, workers: int):
        if QUIET_RESOURCE_TRACKER not in sys.warnoptions:
            sys.warnoptions.append(QUIET_RESOURCE_TRACKER)  # (read when the tracker starts, with the pool)
        self._mp = mp.get_context("spawn")
        self.pool = ProcessPoolExecutor(
            int(workers), mp_context=self._mp, initializer=pool_worker_init, initargs=(os.getpid(),)
        )
        self._manager = self._queue = self._handler = None

    def sink(self, handler):
        if self._manager is None:
            self._manager = SyncManager(ctx=self._mp)
            self._manager.start(die_with_parent, (os.getpid(),))  # (its server too ends with this process)
            self._queue = self._manager.Queue()
        self._handler = handler
        return _QueueSink(self._queue)

    def _drain(self):
        while self._queue is not None:
            try:
                item = self._queue.get_nowait()
            except Exception:
                return
            self._handler(*item)

    def map(self, fn, kwargs_list, poll=None, on_error=None, retry=None) -> list:
        futures = [self.pool.submit(_in_worker, fn, kw) for kw in kwargs_list]
        pending = set(futures)
        while pending:
            _, pending = wait(pending, timeout=0.2)
            self._drain()
            if poll is not None:
                poll()
        self._drain()
        return _results(futures, lambda f: f.result(), on_error)

    def close(self) -> None:
        self.pool.shutdown()
        if self._manager is not None:
            self._manager.shutdown()
            self._manager = None

    def stop(self) -> None:
        """Its workers are terminated (SIGTERM, then SIGKILL after 10 s), not waited for, and the pool
        is shut down without running what was queued."""
        procs = list(getattr(self.pool, "_processes", {}).values())
        for proc in procs:
            if proc.is_alive():
                proc.terminate()
        for proc in procs:
            proc.join(10)
            if proc.is_alive():
                proc.kill()
                proc.join(5)
        self.pool.shutdown(wait=False, cancel_futures=True)
        if self._manager is not None:
            self._manager.shutdown()
            self._manager = None


def _ray_task(fn, kw):
    worker_init()  # Ray gives each task one CPU: numba's and torch's threads must not oversubscribe it
    return fn(**kw)


RAY_RETRIES = 3  # how many times a Ray task whose node or worker died is run again, each time


def ray_lost_errors() -> tuple:
    """The errors of a Ray task that did not fail itself but lost the machine under it: its node died
    (a preempted or removed node, a crashed raylet) or its worker process was killed (the OOM killer).
    Only these are retried: a task that raised is not run again."""
    from ray import exceptions as e  # (optional dependency: ray)

    return tuple(
        getattr(e, name)
        for name in ("NodeDiedError", "WorkerCrashedError", "LocalRayletDiedError", "ObjectLostError")
        if hasattr(e, name)
    )


def lost_reason(exc) -> str:
    """What a :func:`ray_lost_errors` error says happened, in a few words."""
    name = type(exc).__name__
    if name in ("NodeDiedError", "LocalRayletDiedError"):
        return f"the Ray node running it died ({name})"
    if name == "WorkerCrashedError":
        return f"the Ray worker process running it died ({name})"
    return f"Ray lost it ({name})"


def ray_address() -> str:
    """Where :class:`Ray` runs: ``RAY_ADDRESS`` if set (an address, or ``auto``), else ``"local"``."""
    return os.environ.get("RAY_ADDRESS") or "local"


class Ray(Executor):
    """Ray tasks of one CPU each, on the cluster at ``RAY_ADDRESS`` (``auto``: the one this machine
    belongs to), or, with ``RAY_ADDRESS`` unset, on a local Ray started here for the run. (Ray's own
    default, ``ray.init()`` with no address, attaches to whichever cluster was started last on the
    machine, e.g. another user's or another run's: a run would land on a stranger's cluster unasked.)

    Nodes come and go (preemptible ones are the norm): a task whose node or worker dies under it
    (:func:`ray_lost_errors`) is submitted again, up to ``retries`` times, on whatever node is free;
    ``map``'s ``retry(i, kw, exc, attempt)`` gives the new task's arguments (None: do not retry), e.g. a
    job resumed from its checkpoint. Ray's own retries are off, so these are the only ones. The queue
    of :meth:`sink` lives on this process's node, so losing another node does not lose it."""

    def __init__(self, retries: int = RAY_RETRIES):
        import ray  # (optional dependency: ray)

        if not ray.is_initialized():
            ray.init(address=ray_address(), include_dashboard=False, log_to_driver=False, ignore_reinit_error=True)
        self._ray = ray
        self.retries = int(retries)
        self._remote = ray.remote(num_cpus=1, max_retries=0, retry_exceptions=False)(_ray_task)
        self._queue = self._handler = None

    def sink(self, handler):
        # (optional dependency: ray)
        from ray.util.queue import Queue
        from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy  # (the same)

        if self._queue is None:
            # on this process's node, needing no CPU (a soft affinity let Ray place it elsewhere)
            here = self._ray.get_runtime_context().get_node_id()
            self._queue = Queue(
                actor_options={"num_cpus": 0, "scheduling_strategy": NodeAffinitySchedulingStrategy(here, soft=False)}
            )
        self._handler = handler
        return _QueueSink(self._queue)

    def _drain(self):
        while self._queue is not None and not self._queue.empty():
            self._handler(*self._queue.get())

    def map(self, fn, kwargs_list, poll=None, on_error=None, retry=None) -> list:
        kwargs_list = list(kwargs_list)
        refs = [self._remote.remote(fn, kw) for kw in kwargs_list]
        index = {ref: i for i, ref in enumerate(refs)}
        tries = [0] * len(refs)
        lost = ray_lost_errors()
        pending = list(refs)
        while pending:
            ready, pending = self._ray.wait(pending, timeout=0.2)
            for ref in ready:
                i = index[ref]
                try:
                    self._ray.get(ref)
                except lost as exc:
                    if tries[i] >= self.retries:
                        continue
                    kw = kwargs_list[i] if retry is None else retry(i, kwargs_list[i], exc, tries[i] + 1)
                    if kw is None:
                        continue
                    tries[i] += 1
                    kwargs_list[i] = kw
                    refs[i] = self._remote.remote(fn, kw)
                    index[refs[i]] = i
                    pending.append(refs[i])
                except Exception:  # the task's own error: given by _results below
                    pass
            self._drain()
            if poll is not None:
                poll()
        self._drain()
        return _results(refs, self._ray.get, on_error)


def make_executor(kind: str = "local", workers: int = 1) -> Executor:
    """``local`` with one worker: :class:`Inline`; ``local``: a :class:`ProcessPool`; ``ray``: :class:`Ray`."""
    if kind == "ray":
        return Ray()
    if kind != "local":
        raise UserError(f"unknown executor {kind!r}; valid executors: local, ray")
    return Inline() if int(workers) <= 1 else ProcessPool(workers)
