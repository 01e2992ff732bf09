"""A cluster that loses a node loses no run (issue 28): tested the way Ray tests itself, with a cluster of
two nodes on this machine (``ray.cluster_utils.Cluster``, one CPU each). A job runs on the second node,
which is removed mid-run; the job runs again on the node left, from its last checkpoint, and ends as
the uninterrupted run does, with no lock left behind and one line saying what happened."""

import os
import threading
import time
from pathlib import Path

import pytest
from small_runs import assert_same_run
from waiting import MARGIN

from cuco_bench.batch import run_jobs
from cuco_bench.jobs import Job
from cuco_bench.runner import run_job
from cuco_bench.store import RunDir

ray = pytest.importorskip("ray")

# a smoke job of 8 steps (2048 env steps each: about 5 s apiece on a loaded 2-core machine), a
# checkpoint after every step
JOB = dict(
    task="up_stepper", algo="random-search", seed=0, scale="smoke", overrides={"pop_size": 1}, checkpoint_interval=0
)


def _rows(path) -> int:
    try:
        return len(RunDir(path).read_progress())
    except ValueError:  # (read while it is replaced: the next look sees it whole)
        return 0


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except OSError:
        return False
    return True


def _state(job, rd) -> str:
    log = Path(job.log).read_text().splitlines() if Path(job.log).exists() else []
    return f"{_rows(job.path)} progress rows, {len(rd.checkpoints())} checkpoints; last log line: {log[-1] if log else '-'}"


@pytest.mark.concurrency
@pytest.mark.slow
def test_a_job_whose_ray_node_is_removed_resumes_on_the_other_node_and_ends_as_the_uninterrupted_one(
    tmp_path, capsys, monkeypatch, wait_until
):
    """Every wait is bounded by measured work: ``MARGIN`` times the job's run alone plus the cluster's
    start, both timed in this test (room for a retry's start-up and for a loaded machine), so a busy
    machine lengthens the bound with the work."""
    from ray.cluster_utils import Cluster
    from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    # Ray's workers at this process's niceness, not Ray's default of 15: beside busy processes a worker at
    # nice 15 gets a sliver of the CPU, and the job's time measured here would not measure its own
    monkeypatch.setenv("RAY_worker_niceness", "0")
    ref = Job(results=str(tmp_path / "ref"), **JOB)
    began = time.monotonic()
    assert run_job(ref).status == "finished"  # the uninterrupted run, in this process
    alone_s = time.monotonic() - began

    began = time.monotonic()
    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 1})
    try:
        second = cluster.add_node(num_cpus=1)
        ray.init(address=cluster.address, include_dashboard=False, log_to_driver=False)
        cluster.wait_for_nodes()
        head = ray.get_runtime_context().get_node_id()

        @ray.remote(num_cpus=1)
        class HoldsTheHeadsCPU:
            def ready(self):
                return True

        # the head's one CPU is taken, so the job can start on the second node only
        holder = HoldsTheHeadsCPU.options(scheduling_strategy=NodeAffinitySchedulingStrategy(head, soft=False)).remote()
        assert ray.get(holder.ready.remote(), timeout=MARGIN * (alone_s + time.monotonic() - began))
        bound = MARGIN * (alone_s + time.monotonic() - began)

        job = Job(results=str(tmp_path / "ray"), executor="ray", log=str(tmp_path / "run.log"), **JOB)
        rd = RunDir(job.path)
        outcome = {}
        runner = threading.Thread(
            target=lambda: outcome.update(result=run_jobs([job], executor="ray", progress=False)), daemon=True
        )
        runner.start()
        wait_until(
            lambda: _rows(job.path) >= 2 and len(rd.checkpoints()) >= 2,
            "the job's first two steps and checkpoints on the second node",
            bound,
            seen=lambda: _state(job, rd),
            alive=runner.is_alive,
            poll=0.2,
        )
        assert not rd.summary_path.exists(), "the job finished before its node could be removed"
        pid = int((job.path / ".lock").read_text().split()[1])  # the job's process, on the second node
        ray.kill(holder)  # the head's CPU is free for the retry
        cluster.remove_node(second)  # its raylet and workers are killed, as on a preempted node
        wait_until(
            lambda: not _alive(pid),
            "the end of the job's process as its node was removed",
            bound,
            seen=lambda: f"process {pid} still runs: was it on that node?",
        )
        wait_until(
            lambda: not runner.is_alive(), "the retried job's end on the head node", bound, seen=lambda: _state(job, rd)
        )
    finally:
        ray.shutdown()
        cluster.shutdown()

    [result] = outcome["result"]
    assert result.status == "finished", result
    assert_same_run(ref, job)
    assert not (job.path / ".lock").exists()
    log = (tmp_path / "run.log").read_text().splitlines()
    resumed = [line for line in log if "resumed at step" in line]
    assert len(resumed) == 1 and int(resumed[0].split("resumed at step ")[1].split()[0]) >= 2, log  # not from 0
    out = capsys.readouterr()
    said = [line for line in (out.out + out.err).splitlines() if "running it again" in line]
    assert len(said) == 1 and "NodeDiedError" in said[0] and job.key in said[0] and "retry 1 of 3" in said[0], said


@pytest.mark.concurrency
@pytest.mark.slow
def test_the_ray_executor_retries_a_lost_task_only(tmp_path, monkeypatch):
    """A task whose worker died runs again (with the arguments ``retry`` gives), at most RAY_RETRIES
    times; a task that raised is not run again."""
    from cuco_bench.executors import RAY_RETRIES, Ray

    def _crash_once(marker, value):  # (defined here: Ray's workers get it by value, not by module)
        """Kill this worker process the first time (as the OOM killer would), return ``value`` the next."""
        from pathlib import Path

        if not Path(marker).exists():
            Path(marker).touch()
            os._exit(1)
        return value

    def _crash(value):
        os._exit(1)

    def _raise(value):
        raise ValueError(f"the task's own error {value}")

    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    ray.init(address="local", num_cpus=1, include_dashboard=False, log_to_driver=False)
    try:
        ex = Ray()
        asked = []

        def retry(i, kw, exc, attempt):
            asked.append((i, type(exc).__name__, attempt))
            return {**kw, "value": kw["value"] + 1}

        assert ex.map(_crash_once, [{"marker": str(tmp_path / "m"), "value": 1}], retry=retry) == [2]
        assert asked == [(0, "WorkerCrashedError", 1)]
        asked.clear()
        out = ex.map(_crash, [{"value": 0}], retry=retry, on_error=lambda i, exc: type(exc).__name__)
        assert out == ["WorkerCrashedError"] and [a for _, _, a in asked] == list(range(1, RAY_RETRIES + 1))
        asked.clear()
        [own] = ex.map(_raise, [{"value": 0}], retry=retry, on_error=lambda i, exc: exc)
        assert isinstance(own, ValueError) and "the task's own error 0" in str(own) and not asked
    finally:
        ray.shutdown()
