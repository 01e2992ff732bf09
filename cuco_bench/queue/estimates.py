"""What is left of the queue, in core-hours, measured on the runs' own progress rows."""

from __future__ import annotations

import json
from pathlib import Path
from statistics import median

from ..registry import resolve_task
from ..results import changed_settings, settings_text
from ..scales import budget
from ..store import RunDir
from .entries import Entry

RATE_ROWS = 20  # the progress rows a remaining-time estimate is measured over


def remaining_core_hours(rows: list[dict], budget: float, stop_after: int = 0) -> float | None:
    """What is left of a run, in core-hours, measured on its own last :data:`RATE_ROWS` progress rows:
    with ``stop_after`` N, (N - steps done) x their median wall time per step; otherwise (budget - env
    steps done) x their median wall time per env step. The median, not the mean: a row that spans a
    pause (``make campaign-pause``, a stop and resume, a machine busy with a test) would otherwise count
    its hours of waiting as the run's pace. None for a run with no rows (or no time measured)."""
    if not rows:
        return None
    deltas = _row_deltas(rows)[-RATE_ROWS:]
    if stop_after:
        left = max(0, stop_after - len(rows))
        per_step = [t for t, _ in deltas if t > 0]
        return 0.0 if left == 0 else (left * median(per_step) / 3600 if per_step else None)
    left = max(0.0, float(budget) - float(rows[-1].get("env_steps") or 0.0))
    if left == 0:
        return 0.0
    per_env = [t / e for t, e in deltas if t > 0 and e > 0]
    return left * median(per_env) / 3600 if per_env else None


def _row_deltas(rows: list[dict]) -> list[tuple[float, float]]:
    """Each progress row's (wall seconds, env steps) since the row before it (the first: since 0)."""
    wall = [0.0] + [float(r.get("wall_time") or 0.0) for r in rows]
    env = [0.0] + [float(r.get("env_steps") or 0.0) for r in rows]
    return [(wall[i] - wall[i - 1], env[i] - env[i - 1]) for i in range(1, len(wall))]


def run_core_hours(rows: list[dict], steps: int = 0) -> float | None:
    """A run's core-hours over its first ``steps`` progress rows (0: all), robust to pauses: each row's
    env steps at the median wall time per env step of the rows of its CuCo stage (of all rows where
    there are no stages), as :func:`remaining_core_hours` measures a pace. None without a measured pace."""
    rows = rows[:steps] if steps else rows
    deltas = _row_deltas(rows)
    group = [str(r.get("stage") or "") for r in rows]
    paces: dict[str, list[float]] = {}
    for g, (dt, de) in zip(group, deltas):
        if dt > 0 and de > 0:
            paces.setdefault(g, []).append(dt / de)
    if not paces:
        return None
    overall = median([x for v in paces.values() for x in v])
    return sum(de * median(paces.get(g) or [overall]) for g, (_, de) in zip(group, deltas)) / 3600


def sibling_core_hours(entry: Entry, results) -> float | None:
    """For an entry whose run has not started: the median core-hours (:func:`run_core_hours`) of the
    other seeds' runs of its task, algorithm, scale, results folder and settings that have done what it
    asks (finished; with ``stop-after=N``, N rows or more), over what it asks. None where there is none."""
    own, found = Path(entry.path(results)), []
    want = settings_text(dict(entry.sets))
    for sib in sorted(own.parent.glob("seed-*")):
        if sib == own or not sib.is_dir():
            continue
        run = RunDir(sib)
        try:
            config = json.loads(run.config_path.read_text())
            rows = run.read_progress()
        except (OSError, ValueError):
            continue
        changed = changed_settings(config) if isinstance(config, dict) else None
        if changed is None or settings_text(changed) != want:
            continue
        if entry.stop_after:
            if len(rows) < entry.stop_after:
                continue
        elif not run.is_finished():
            continue
        hours = run_core_hours(rows, entry.stop_after)
        if hours is not None:
            found.append(hours)
    return median(found) if found else None


def run_budget(entry: Entry, results) -> int:
    """The run's budget of env steps: its config.json's, else the scale's."""
    cfg = RunDir(entry.path(results)).config_path
    try:
        return int(json.loads(cfg.read_text())["budget"])
    except (OSError, ValueError, KeyError, TypeError):
        return budget(entry.task, entry.scale)


def larger_stage_ahead(task: str, rows: list[dict], budget: float, stop_after: int = 0) -> bool:
    """Whether a curriculum run (its progress rows' ``size`` column: CuCo's stage grid) still has, before
    its end or its ``stop_after`` step, a stage larger than any its last :data:`RATE_ROWS` rows were
    measured in: larger stages run slower per step (more voxels to simulate and observe; CuCo's Pusher
    5x5 iterations took about 1.8 times its 3x3 ones), so an estimate at the measured pace is low. The
    stages are taken as equal shares of the budget along the task's curriculum, as CuCo's are."""
    try:
        sizes = [int(float(r["size"])) for r in rows[-RATE_ROWS:] if r.get("size") not in (None, "")]
    except (TypeError, ValueError):
        return False
    if not sizes:
        return False
    try:
        curriculum = [s[0] for s in resolve_task(task).curriculum]
    except Exception:  # (a task that cannot be loaded here: its run's own error says why)
        return False
    end = float(budget)
    if stop_after:  # where the stop falls, at the run's env steps per step so far
        end = min(end, stop_after * float(rows[-1].get("env_steps") or 0) / len(rows))
    share = float(budget) / len(curriculum)
    last_stage = min(len(curriculum) - 1, max(0, int((end - 1) // share))) if share > 0 else len(curriculum) - 1
    return max(curriculum[: last_stage + 1]) > min(sizes)
