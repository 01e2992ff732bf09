"""The paper-scale campaign's run folders and the official CuCo logs, read for the campaign's reports
(:mod:`reports.campaign`: the Pusher row and its figures; :mod:`reports.departures`: the departure study).

A run's folder is ``<results>/paper/<task>/<method>[+<variant>]/seed-<n>/`` (``cuco``: the official
code's behaviour; ``cuco+corrected``: our corrections; reports/paper.py). :func:`read_run` reads one
(config, progress rows, summary, whether a process holds it, its settings against its scale's and the
queue's stop-after), :func:`read_runs` every seed of every method under a task's folder; the helpers
below it say how far a run got (:func:`progress_text`), what a CuCo run's stages hold
(:func:`cuco_stages`, :func:`stage_summary`) and what a population run's generations hold. The official
logs (``reports/data/official_cuco_<task>.csv``, from ModularEvoGym's saved_data) give the official runs'
evaluations and training scores.
"""

from __future__ import annotations

import csv
import json
import math
import statistics
from pathlib import Path

from cuco_bench.queue.entries import parse_queue
from cuco_bench.queue.runs import lock_holder
from cuco_bench.results import changed_settings, settings_text

from .paper import METHOD_NAMES, METHODS, method_order, normal_variant, split_method, variant_label

DATA = Path(__file__).with_name("data")
# the official CuCo runs' logs per task (ModularEvoGym's saved_data, one row per evaluation)
OFFICIAL_LOGS = {"pusher": DATA / "official_cuco_pusher.csv", "walker": DATA / "official_cuco_walker.csv"}
OFFICIAL = OFFICIAL_LOGS["pusher"]
WORLDS = {"pusher": "Pusher-v0", "walker": "Walker-v0"}
SOURCES = {
    t: f"ModularEvoGym, examples/saved_data/{w}/CuCo_{w}_seed_*/stage_*/fitness_log*.csv" for t, w in WORLDS.items()
}
SOURCE = SOURCES["pusher"]
OFFICIAL_LOG_EVERY = 10  # the official fitness logs keep every 10th iteration (evaluation and training score)
# the departure study's own results folder under the campaign's (the queue's results=study)
STUDY = "study"
# our runs' colours, one per run in each_run's order (C1 is the paper's band and our superseded run)
OUR_COLOURS = ["C0", "C2", "C3", "C4", "C5", "C6", "C8", "C9"]


def official_runs(path=OFFICIAL) -> dict:
    """seed -> stage size -> list of (iteration, eval_score, training episodes so far) from the official logs."""
    out: dict = {}
    with open(path) as f:
        for row in csv.DictReader(line for line in f if not line.startswith("#")):
            out.setdefault(int(row["seed"]), {}).setdefault(int(row["stage_size"]), []).append(
                (int(row["iteration"]), float(row["eval_score"]), int(row["episodes"]))
            )
    return out


def _official_train_scores(path, size: int = 3):
    """(seed, iteration, training score) of each row of stage ``size`` in an official log."""
    with open(path) as f:
        for row in csv.DictReader(line for line in f if not line.startswith("#")):
            if int(row["stage_size"]) == size:
                yield int(row["seed"]), int(row["iteration"]), float(row["train_score"])


def official_train_window(path, window: tuple, size: int = 3) -> dict:
    """seed -> the mean of the official log's training score over ``window`` (inclusive) of stage ``size``."""
    at: dict = {}
    for seed, it, score in _official_train_scores(path, size):
        if window[0] <= it <= window[1]:
            at.setdefault(seed, []).append(score)
    return {seed: statistics.mean(v) for seed, v in sorted(at.items())}


def official_train_range(path, limit: int, size: int = 3) -> dict:
    """iteration -> (min, max, mean) over the official seeds of the logged training score (every 10
    iterations), iterations <= ``limit`` of stage ``size``."""
    at: dict = {}
    for _, it, score in _official_train_scores(path, size):
        if it <= limit:
            at.setdefault(it, []).append(score)
    return {it: (min(v), max(v), statistics.mean(v)) for it, v in sorted(at.items())}


def train_curve(run: dict | None, limit: int, every: int = OFFICIAL_LOG_EVERY, size: int = 3) -> dict:
    """iteration -> a CuCo run's training score at every ``every``-th iteration of stage ``size`` up to
    ``limit``: the iterations the official logs keep."""
    if run is None:
        return {}
    return {
        it: v
        for s, it, r in stage_rows(run)
        if s == size and it <= limit and it % every == 0 and not math.isnan(v := as_number(r.get("train_score")))
    }


def train_window(run: dict | None, window: tuple, size: int = 3) -> float | None:
    """The mean training score of a CuCo run over ``window`` of its stage ``size`` (None until it has
    reached the window's end)."""
    if run is None:
        return None
    scores = [
        as_number(r.get("train_score"))
        for s, it, r in stage_rows(run)
        if s == size and window[0] <= it <= window[1] and not math.isnan(as_number(r.get("train_score")))
    ]
    return statistics.mean(scores) if len(scores) == window[1] - window[0] + 1 else None


def as_number(v):
    try:
        x = float(v)
    except (TypeError, ValueError):
        return math.nan
    return x


def read_run(path: Path, stop_after: int = 0) -> dict | None:
    """A run directory's config, progress rows and summary (None if it has not started); ``live``: a
    live process holds its lock; ``stop_after``: the queue pauses it after that many steps (0: none)."""
    path = Path(path)
    if not (path / "progress.csv").exists():
        return None
    with open(path / "progress.csv") as f:
        rows = list(csv.DictReader(f))
    summary = json.loads((path / "summary.json").read_text()) if (path / "summary.json").exists() else None
    config = json.loads((path / "config.json").read_text()) if (path / "config.json").exists() else {}

    return {
        "rows": rows,
        "summary": summary,
        "config": config,
        "path": path,
        "live": lock_holder(path) is not None,
        "stop_after": stop_after,
        "settings": settings_text(changed_settings(config)),
    }


def stop_afters(results) -> dict:
    """run directory -> N of each queue entry with ``stop-after=N`` in ``<results>/queue`` (none if no queue)."""
    queue = Path(results) / "queue"
    if not queue.exists():
        return {}
    try:
        entries = parse_queue(queue)
    except ValueError:
        return {}
    out: dict = {}
    for e in entries:
        if e.stop_after:
            out.setdefault(e.path(results).resolve(), []).append(e.stop_after)
    return out


def read_runs(root: Path, seeds=None, variant=None, stops=None, defaults_only=False) -> dict:
    """algorithm name (``cuco``, ``cuco+corrected``, ...) -> seed -> run, for every started
    ``<method>[+<variant>]/seed-<n>`` of Table 1's methods under ``root`` (or the given seeds; only
    ``variant``'s folders if given: "official" for the plain names); ``stops``: :func:`stop_afters`;
    ``defaults_only``: without the runs of settings other than their scale's defaults (``settings``)."""
    root = Path(root)
    out: dict = {}
    if not root.is_dir():
        return out
    for folder in sorted((d for d in root.iterdir() if d.is_dir()), key=lambda d: method_order(d.name)):
        base, v = split_method(folder.name)
        if base not in METHODS or (variant is not None and v != normal_variant(variant)):
            continue
        for d in sorted(folder.glob("seed-*")):
            seed = d.name[len("seed-") :]
            if not seed.isdigit() or (seeds is not None and int(seed) not in seeds):
                continue
            rows = _rows_done(d)
            stop = next((n for n in sorted((stops or {}).get(d.resolve(), [])) if rows >= n), 0)
            if (run := read_run(d, stop)) is not None and not (defaults_only and run["settings"]):
                out.setdefault(folder.name, {})[int(seed)] = run
    return out


def _rows_done(path) -> int:
    try:
        with open(Path(path) / "progress.csv", newline="") as f:
            return max(0, sum(1 for _ in csv.reader(f)) - 1)
    except OSError:
        return 0


def each_run(runs: dict):
    """(algorithm name, seed, run) of :func:`read_runs`' result: Table 1's method order, then the
    official variant, corrected, the others; then by seed."""
    for name in sorted(runs, key=method_order):
        for seed, run in sorted(runs[name].items()):
            yield name, seed, run


def of_method(runs: dict, method: str) -> dict:
    """The part of :func:`read_runs`' result whose runs are of ``method``, any variant."""
    return {name: by_seed for name, by_seed in runs.items() if split_method(name)[0] == method}


def seeds_of(runs: dict) -> str:
    seeds = sorted({seed for _, seed, _ in each_run(runs)})
    return ("seed " if len(seeds) == 1 else "seeds ") + ", ".join(map(str, seeds))


def variants_of(runs: dict) -> list[str]:
    """The variants (labels) of the runs, in the reports' order."""
    return list(dict.fromkeys(variant_label(split_method(n)[1]) for n in sorted(runs, key=method_order)))


def run_label(name: str, seed: int) -> str:
    """A run's label: "CuCo (corrected), seed 0"; the plain name's: "CuCo (official), seed 0"."""
    base, v = split_method(name)
    return f"{METHOD_NAMES.get(base, base)} ({variant_label(v)}), seed {seed}"


def run_state(run: dict) -> str:
    """An unfinished run's state: running (a live process holds it), paused (by the queue's stop-after,
    at its step count), or unfinished."""
    if run.get("live"):
        return "running"
    if run.get("stop_after"):
        return f"paused at stop-after={run['stop_after']}"
    return "unfinished"


def is_running(runs: dict) -> list:
    """ "label: state, how far" of each unfinished run, for a figure's title."""
    return [
        f"{run_label(name, seed)}: {run_state(run)}, {progress_text(run)}"
        for name, seed, run in each_run(runs)
        if not run["summary"]
    ]


def progress_text(run: dict) -> str:
    """How far a run got: its steps, env steps of its budget, and hours of wall time."""
    if not run["rows"]:
        return "started; its first step has not finished yet"
    last = run["rows"][-1]
    budget = run["config"].get("budget") or 1
    spent = int(as_number(last.get("env_steps")) or 0)
    if "generation" in last:
        unit, n = "generations", int(as_number(last["generation"])) + 1  # generations are counted from 0
    elif "iteration" in last:
        unit, n = "iterations", int(as_number(last["iteration"]))
    else:
        unit, n = "steps", int(as_number(last.get("step", 0)))
    unit = unit if n != 1 else unit[:-1]
    hours = as_number(last.get("wall_time")) / 3600
    return f"{n} {unit}, {spent / 1e6:.2f} M of {budget / 1e6:.1f} M env steps ({100 * spent / budget:.0f} %), {hours:.1f} h"


def running_text(run: dict) -> str:
    """An unfinished run's cell: its state and best score so far; for CuCo, whose best score is its
    stage's, also the stage it is in and the last evaluation of each stage before it."""
    last = run["rows"][-1]
    best = as_number(last.get("best_score"))
    text = f"best so far {best:.2f}" if not math.isnan(best) else ""
    if "size" in last:
        size = int(as_number(last["size"]))
        ended = [f"{s}x{s} stage ended at {pts[-1][1]:.2f}" for s, pts in cuco_stages(run).items() if s != size and pts]
        text = "; ".join([f"{size}x{size} stage" + (f", {text}" if text else "")] + ended)
    return f"{run_state(run)} ({text})" if text else run_state(run)


def stage_rows(run: dict):
    """(stage size, iteration within the stage, row) of each progress row of a CuCo run."""
    first: dict = {}
    for r in run["rows"]:
        size, it = int(as_number(r["size"])), int(as_number(r["iteration"]))
        first.setdefault(size, it - 1)
        yield size, it - first[size], r


def evaluations_of(run: dict):
    """(stage size, iteration within the stage, eval score, row) of each evaluation of a CuCo run."""
    for size, it, r in stage_rows(run):
        score = as_number(r.get("eval_score"))
        if not math.isnan(score):
            yield size, it, score, r


def cuco_stages(run: dict) -> dict:
    """stage size -> list of (iteration within the stage, eval score) of a CuCo run's evaluations."""
    out: dict = {}
    for size, it, score, _ in evaluations_of(run):
        out.setdefault(size, []).append((it, score))
    return out


STAGE_TAIL = 50  # a stage's last iterations whose logged training scores (every 10th) the stage tables average


def stage_summary(run: dict) -> dict:
    """stage size -> (its latest evaluation's iteration within the stage, that evaluation, the stage's
    best evaluation, the mean training score at the logged iterations (every 10th, as the official logs
    keep them) of the :data:`STAGE_TAIL` iterations up to that evaluation, None if none): one deterministic
    evaluation can land on a body training never builds (docs/validation.md), the training score not."""
    out = {}
    for size, evals in cuco_stages(run).items():
        it, score = evals[-1]
        tail = [v for i, v in train_curve(run, limit=it, size=size).items() if i >= it - STAGE_TAIL]
        out[size] = (it, score, max(v for _, v in evals), statistics.mean(tail) if tail else None)
    return out


def hours_per(run: dict, key: str) -> list:
    """[value, steps, hours] per run of equal ``key`` in the progress rows (CuCo's stage ``size``, GA's
    ``generation``): the wall time its steps took (a resumed run's clock continues from its
    checkpoint, so the time between sessions is not counted)."""
    out, before = [], 0.0
    for r in run["rows"]:
        value, t = int(as_number(r[key])), as_number(r["wall_time"])
        if out and out[-1][0] == value:
            out[-1][1] += 1
            out[-1][2] += (t - before) / 3600
        else:
            out.append([value, 1, (t - before) / 3600])
        before = t
    return out


def ga_generations(run: dict) -> list:
    """(env steps, best fitness so far, generation) per GA generation."""
    return [
        (int(as_number(r["env_steps"])), as_number(r["best_score"]), int(as_number(r["generation"])))
        for r in run["rows"]
    ]


def best_so_far(run: dict) -> list:
    """(env steps, best score so far) per progress row that has one: CuCo's best deterministic
    evaluation so far (its stage's), a population method's best fitness per generation."""
    pts = [(int(as_number(r.get("env_steps"))), as_number(r.get("best_score"))) for r in run["rows"]]
    return [p for p in pts if not math.isnan(p[1])]


def _json_list(cell) -> list:
    """A progress row's list cell (JSON text, or already a list) as a list; [] if it is not one."""
    if isinstance(cell, str):
        try:
            cell = json.loads(cell)
        except ValueError:
            return []
    return cell if isinstance(cell, list) else []


def as_matrix(cell):
    """A body matrix from a progress row's cell (``design``, ``best_body``), or None."""
    rows = _json_list(cell)
    return rows if rows and all(isinstance(r, list) and len(r) == len(rows[0]) for r in rows) else None


def as_numbers(cell) -> list:
    """The numbers of a progress row's list cell (GA's ``scores``); [] if none."""
    return [float(v) for v in _json_list(cell)]


def run_colour(i: int) -> str:
    return OUR_COLOURS[i % len(OUR_COLOURS)]


def fmt_number(x) -> str:
    return "—" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.2f}"
