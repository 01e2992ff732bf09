"""The paper-scale campaign (reports/campaign/), read while its runs are still going.

``python -m reports.campaign`` (``make campaign-report``) writes ``reports/out/paper/``:

- ``pusher.md``: the Pusher row of Table 1, a row per (method, variant, seed) beside the paper's
  number, each unfinished run marked with how far it got (iterations or generations, env steps,
  hours), a (method, variant)'s mean ± standard error once two of its seeds finished; then the wall
  time of each CuCo stage and GA generation, the official CuCo runs' evaluation at the end of each
  stage, and the departure study's own runs (``<results>/study/paper/``);
- ``pusher_best_so_far.png``: every run's best score so far against env steps (CuCo: its best
  deterministic evaluation so far, GA, CPPN-NEAT and BO: the best fitness per generation), and at the
  budget the paper's final mean ± standard error of each method;
- ``cuco_pusher_stages.png``: CuCo's deterministic evaluation against the iteration of each curriculum
  stage, beside the four official runs' curves of the same stage (``reports/data/official_cuco_pusher.csv``)
  and our first run's, whose control tokens were normalised with statistics pooled over cells
  (``reports/data/cuco_pusher_seed0_pooled_tokens.csv``, superseded);
- ``ga_pusher_generations.png``: GA's best fitness so far per generation against env steps, each
  robot the generation trained as a dot, and the paper's GA result as a band;
- ``pusher_bodies.png``: the bodies behind those numbers: CuCo's design at the last evaluation of each
  stage reached (a finished stage's is the one it hands on) and each other method's best body so far;
- ``departures.md`` and ``departures.png``: the departure study (issue 26): CuCo's deterministic
  evaluation over the first 300 iterations of the 3x3 stage on Walker and Pusher, seeds 0 and 1, ours
  (``cuco+corrected``) against all-official (``cuco``), beside the official runs' range from their logs
  (``reports/data/official_cuco_<task>.csv``).

A run's folder is ``<method>[+<variant>]`` (``cuco``: the official code's behaviour; ``cuco+corrected``:
our corrections; reports/paper.py): every such folder under ``<results>/paper/pusher/`` is read
(``--variant`` picks one variant, ``--seeds`` some seeds), and every row, line and panel names its
variant; a plain seed and a corrected seed are never averaged together. Our numbers come from
paper-scale runs only; a run still going (or paused by the queue's ``stop-after``) shows its latest
evaluation and best score, never a final score.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import statistics
from pathlib import Path

from .paper import (METHOD_NAMES, METHODS, TABLE1, TASK_NAMES, method_order,
                    normal_variant, split_method, variant_caption, variant_label, variant_note)

DATA = Path(__file__).with_name("data")
# the official CuCo runs' logs per task (ModularEvoGym's saved_data, one row per evaluation)
OFFICIAL_LOGS = {"pusher": DATA / "official_cuco_pusher.csv", "walker": DATA / "official_cuco_walker.csv"}
OFFICIAL = OFFICIAL_LOGS["pusher"]
# our first run, before the control tokens were normalised per cell as the official's are (superseded)
POOLED = DATA / "cuco_pusher_seed0_pooled_tokens.csv"
OUR_COLOURS = ["C0", "C2", "C3", "C4", "C5", "C6", "C8", "C9"]  # C1 is the paper's band and our superseded run
METHOD_COLOURS = {"cuco": "C0", "cuco-ncu": "C4", "ga": "C2", "cppn_neat": "C3", "bo": "C5"}
VARIANT_STYLES = {"": "--", "corrected": "-", "corrected-v0": ":"}  # the plain (official) names dashed
SEED_MARKERS = ["o", "s", "^", "D", "v", "P", "X"]
WORLDS = {"pusher": "Pusher-v0", "walker": "Walker-v0"}
SOURCES = {t: f"ModularEvoGym, examples/saved_data/{w}/CuCo_{w}_seed_*/stage_*/fitness_log*.csv"
           for t, w in WORLDS.items()}
SOURCE = SOURCES["pusher"]
BUDGET = 24_576_000  # env steps of a paper-scale Pusher run (Table 2: 3 stages x 1000 iterations x 8192)

# The departure study (issue 26): ours against all-official over the 3x3 stage's first iterations
STUDY = "study"  # its own results folder under the campaign's (the queue's results=study)
DEPARTURE_TASKS = ("walker", "pusher")
DEPARTURE_SEEDS = (0, 1)
DEPARTURE_ITERATIONS = 300
DEPARTURE_EVERY = 50  # the table's rows
OFFICIAL_LOG_EVERY = 10  # the official fitness logs keep every 10th iteration (evaluation and training score)
OURS, ALL_OFFICIAL = "cuco+corrected", "cuco"
# (task, seed) whose "ours" is the study's own run: Pusher seed 0's main run began under an older code,
# so the study runs its first 300 iterations anew; the others are the main runs' first 300 iterations
STUDY_OURS = {("pusher", 0)}
# the training score's window for the study's table: the mean over these iterations of each run's training
# score (ours: the last 20 training episodes' mean return at each iteration; the official logs': the last 10)
TRAIN_WINDOW = (251, 300)
# one setting at a time (all-official with one correction), each in its own results folder under the
# campaign's: label -> (folder, the settings it changes)
SINGLE_SETTINGS = {"time limit only": ("study-time-limit", "time_limit=bootstrap"),
                   "tokens and map only": ("study-tokens", "token_order=grid action_map=own_cell")}


def official_runs(path=OFFICIAL) -> dict:
    """seed -> stage size -> list of (iteration, eval_score, training episodes so far) from the official logs."""
    out: dict = {}
    with open(path) as f:
        for row in csv.DictReader(line for line in f if not line.startswith("#")):
            out.setdefault(int(row["seed"]), {}).setdefault(int(row["stage_size"]), []).append(
                (int(row["iteration"]), float(row["eval_score"]), int(row["episodes"])))
    return out


def _official_train_scores(path, size: int = 3):
    """(seed, iteration, training score) of each row of stage ``size`` in an official log."""
    with open(path) as f:
        for row in csv.DictReader(line for line in f if not line.startswith("#")):
            if int(row["stage_size"]) == size:
                yield int(row["seed"]), int(row["iteration"]), float(row["train_score"])


def official_train_window(path, window=TRAIN_WINDOW, size: int = 3) -> dict:
    """seed -> the mean of the official log's training score over ``window`` (inclusive) of stage ``size``."""
    at: dict = {}
    for seed, it, score in _official_train_scores(path, size):
        if window[0] <= it <= window[1]:
            at.setdefault(seed, []).append(score)
    return {seed: statistics.mean(v) for seed, v in sorted(at.items())}


def official_train_range(path, limit: int = DEPARTURE_ITERATIONS, size: int = 3) -> dict:
    """iteration -> (min, max, mean) over the official seeds of the logged training score (every 10
    iterations), iterations <= ``limit`` of stage ``size``."""
    at: dict = {}
    for _, it, score in _official_train_scores(path, size):
        if it <= limit:
            at.setdefault(it, []).append(score)
    return {it: (min(v), max(v), statistics.mean(v)) for it, v in sorted(at.items())}


def train_curve(run: dict | None, limit: int = DEPARTURE_ITERATIONS, every: int = OFFICIAL_LOG_EVERY,
                size: int = 3) -> dict:
    """iteration -> a CuCo run's training score at every ``every``-th iteration of stage ``size`` up to
    ``limit``: the iterations the official logs keep."""
    if run is None:
        return {}
    return {it: v for s, it, r in _stage_rows(run) if s == size and it <= limit and it % every == 0
            and not math.isnan(v := _num(r.get("train_score")))}


def train_window(run: dict | None, window=TRAIN_WINDOW, size: int = 3) -> float | None:
    """The mean training score of a CuCo run over ``window`` of its stage ``size`` (None until it has
    reached the window's end)."""
    if run is None:
        return None
    scores = [_num(r.get("train_score")) for s, it, r in _stage_rows(run)
              if s == size and window[0] <= it <= window[1] and not math.isnan(_num(r.get("train_score")))]
    return statistics.mean(scores) if len(scores) == window[1] - window[0] + 1 else None


def _num(v):
    try:
        x = float(v)
    except (TypeError, ValueError):
        return math.nan
    return x


def read_run(path: Path, stop_after: int = 0) -> dict | None:
    """A run directory's config, progress rows and summary (None if it has not started); ``live``: a
    live process holds its lock; ``stop_after``: the queue pauses it after that many steps (0: none)."""
    from cuco_bench.queue import lock_holder
    path = Path(path)
    if not (path / "progress.csv").exists():
        return None
    with open(path / "progress.csv") as f:
        rows = list(csv.DictReader(f))
    summary = json.loads((path / "summary.json").read_text()) if (path / "summary.json").exists() else None
    config = json.loads((path / "config.json").read_text()) if (path / "config.json").exists() else {}
    from cuco_bench.store import changed_settings, settings_text
    return {"rows": rows, "summary": summary, "config": config, "path": path,
            "live": lock_holder(path) is not None, "stop_after": stop_after,
            "settings": settings_text(changed_settings(config))}


def stop_afters(results) -> dict:
    """run directory -> N of each queue entry with ``stop-after=N`` in ``<results>/queue`` (none if no queue)."""
    from cuco_bench.queue import parse_queue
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
            seed = d.name[len("seed-"):]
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


def _seeds(runs: dict) -> str:
    seeds = sorted({seed for _, seed, _ in each_run(runs)})
    return ("seed " if len(seeds) == 1 else "seeds ") + ", ".join(map(str, seeds))


def _variants(runs: dict) -> list[str]:
    """The variants (labels) of the runs, in the reports' order."""
    return list(dict.fromkeys(variant_label(split_method(n)[1]) for n in sorted(runs, key=method_order)))


def _label(name: str, seed: int) -> str:
    """A run's label: "CuCo (corrected), seed 0"; the plain name's: "CuCo (official), seed 0"."""
    base, v = split_method(name)
    return f"{METHOD_NAMES.get(base, base)} ({variant_label(v)}), seed {seed}"


def _state(run: dict) -> str:
    """An unfinished run's state: running (a live process holds it), paused (by the queue's stop-after,
    at its step count), or unfinished."""
    if run.get("live"):
        return "running"
    if run.get("stop_after"):
        return f"paused at stop-after={run['stop_after']}"
    return "unfinished"


def _running(runs: dict) -> list:
    """"label: state, how far" of each unfinished run, for a figure's title."""
    return [f"{_label(name, seed)}: {_state(run)}, {progress_text(run)}" for name, seed, run in each_run(runs)
            if not run["summary"]]


def progress_text(run: dict) -> str:
    """How far a run got: its steps, env steps of its budget, and hours of wall time."""
    if not run["rows"]:
        return "started; its first step has not finished yet"
    last = run["rows"][-1]
    budget = run["config"].get("budget") or 1
    spent = int(_num(last.get("env_steps")) or 0)
    if "generation" in last:
        unit, n = "generations", int(_num(last["generation"])) + 1  # generations are counted from 0
    elif "iteration" in last:
        unit, n = "iterations", int(_num(last["iteration"]))
    else:
        unit, n = "steps", int(_num(last.get("step", 0)))
    unit = unit if n != 1 else unit[:-1]
    hours = _num(last.get("wall_time")) / 3600
    return f"{n} {unit}, {spent / 1e6:.2f} M of {budget / 1e6:.1f} M env steps ({100 * spent / budget:.0f} %), {hours:.1f} h"


def running_text(run: dict) -> str:
    """An unfinished run's cell: its state and best score so far; for CuCo, whose best score is its
    stage's, also the stage it is in and the last evaluation of each stage before it."""
    last = run["rows"][-1]
    best = _num(last.get("best_score"))
    text = f"best so far {best:.2f}" if not math.isnan(best) else ""
    if "size" in last:
        size = int(_num(last["size"]))
        ended = [f"{s}x{s} stage ended at {pts[-1][1]:.2f}" for s, pts in cuco_stages(run).items()
                 if s != size and pts]
        text = "; ".join([f"{size}x{size} stage" + (f", {text}" if text else "")] + ended)
    return f"{_state(run)} ({text})" if text else _state(run)


def _stage_rows(run: dict):
    """(stage size, iteration within the stage, row) of each progress row of a CuCo run."""
    first: dict = {}
    for r in run["rows"]:
        size, it = int(_num(r["size"])), int(_num(r["iteration"]))
        first.setdefault(size, it - 1)
        yield size, it - first[size], r


def _evaluations(run: dict):
    """(stage size, iteration within the stage, eval score, row) of each evaluation of a CuCo run."""
    for size, it, r in _stage_rows(run):
        score = _num(r.get("eval_score"))
        if not math.isnan(score):
            yield size, it, score, r


def cuco_stages(run: dict) -> dict:
    """stage size -> list of (iteration within the stage, eval score) of a CuCo run's evaluations."""
    out: dict = {}
    for size, it, score, _ in _evaluations(run):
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
        value, t = int(_num(r[key])), _num(r["wall_time"])
        if out and out[-1][0] == value:
            out[-1][1] += 1
            out[-1][2] += (t - before) / 3600
        else:
            out.append([value, 1, (t - before) / 3600])
        before = t
    return out


def ga_generations(run: dict) -> list:
    """(env steps, best fitness so far, generation) per GA generation."""
    return [(int(_num(r["env_steps"])), _num(r["best_score"]), int(_num(r["generation"]))) for r in run["rows"]]


def best_so_far(run: dict) -> list:
    """(env steps, best score so far) per progress row that has one: CuCo's best deterministic
    evaluation so far (its stage's), a population method's best fitness per generation."""
    pts = [(int(_num(r.get("env_steps"))), _num(r.get("best_score"))) for r in run["rows"]]
    return [p for p in pts if not math.isnan(p[1])]


def _json_list(cell) -> list:
    """A progress row's list cell (JSON text, or already a list) as a list; [] if it is not one."""
    if isinstance(cell, str):
        try:
            cell = json.loads(cell)
        except ValueError:
            return []
    return cell if isinstance(cell, list) else []


def _matrix(cell):
    """A body matrix from a progress row's cell (``design``, ``best_body``), or None."""
    rows = _json_list(cell)
    return rows if rows and all(isinstance(r, list) and len(r) == len(rows[0]) for r in rows) else None


def _numbers(cell) -> list:
    """The numbers of a progress row's list cell (GA's ``scores``); [] if none."""
    return [float(v) for v in _json_list(cell)]


def bodies(runs: dict) -> list:
    """(title, body, caption) per panel of ``pusher_bodies.png``, in :func:`each_run`'s order: for a
    curriculum run (rows with a ``size``), the design of the last evaluation of each stage reached; for
    the others, the best body so far (the summary's once finished)."""
    out = []
    for m, seed, run in each_run(runs):
        if not run["rows"]:
            continue
        name, rows = _label(m, seed), run["rows"]
        if "size" in rows[-1]:
            last = {}
            for size, it, score, r in _evaluations(run):
                design = _matrix(r.get("design"))
                if design is not None:
                    last[size] = (it, score, design)
            current = int(_num(rows[-1]["size"]))
            for size, (it, score, design) in sorted(last.items()):
                going = size == current and not run["summary"]
                out.append((f"{name}, {size}x{size} stage" + (f" ({_state(run)})" if going else ""), design,
                            f"{score:.2f} at iteration {it}"))
        else:
            done = run["summary"]
            body = _matrix(done.get("best_body")) if done else _matrix(rows[-1].get("best_body"))
            score = done["final_score"] if done else _num(rows[-1].get("best_score"))
            if body is not None:
                out.append((f"{name}, best body" + ("" if done else " so far"), body,
                            f"{score:.2f}" + (" (final test)" if done else "")))
    return out


def _variant_footer(fig, runs: dict, y: float = 0.005):
    """The notes of the variants shown, at the foot of a figure."""
    notes = [variant_note(v) for v in _variants(runs)]
    changed = [f"{_label(name, seed)} ({run['settings']})" for name, seed, run in each_run(runs) if run.get("settings")]
    if changed:
        notes.append("settings other than the scale's defaults: " + ", ".join(changed))
    if notes:
        fig.text(0.5, y, "; ".join(notes), ha="center", va="bottom", fontsize=7, wrap=True)


def draw_bodies(runs, out, per_row: int = 6):
    """The panels of :func:`bodies`, one voxel the same size in each (smaller bodies centred), at most
    ``per_row`` panels a row."""
    import matplotlib.pyplot as plt
    import numpy as np

    from cuco_bench.sim.render import body_image

    from .figures import save_figure
    panels = bodies(runs)
    if not panels:
        return []
    n = max(max(len(b), len(b[0])) for _, b, _ in panels)
    cols = min(per_row, len(panels))
    nrows = -(-len(panels) // cols)
    fig, axes = plt.subplots(nrows, cols, figsize=(2.8 * cols, 3.1 * nrows + 0.4), squeeze=False)
    for ax in axes.ravel()[len(panels):]:
        ax.axis("off")
    for ax, (title, body, caption) in zip(axes.ravel(), panels):
        h, w = len(body), len(body[0])
        grid = np.zeros((n, n), dtype=int)  # empty voxels around a smaller body
        top, left = (n - h) // 2, (n - w) // 2
        grid[top:top + h, left:left + w] = body
        ax.imshow(body_image(grid.tolist(), cell=16))
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_title(title.replace(", seed", "\nseed", 1), fontsize=8)
        ax.set_xlabel(caption, fontsize=8)
    fig.suptitle(f"Pusher at paper scale: the bodies behind the numbers ({_seeds(runs)})", fontsize=10)
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    _variant_footer(fig, runs)
    return save_figure(fig, out, "pusher_bodies")


def _colour(i: int) -> str:
    return OUR_COLOURS[i % len(OUR_COLOURS)]


def draw_cuco(runs, official, out):
    """``runs``: algorithm name -> seed -> CuCo run (:func:`of_method`), each (variant, seed) a curve of
    its own colour, the plain (official) names dashed."""
    import matplotlib.pyplot as plt

    from .figures import save_figure
    sizes = [3, 5, 7]
    fig, axes = plt.subplots(1, 3, figsize=(13, 4.2), sharey=True)
    ours = [(name, seed, cuco_stages(run)) for name, seed, run in each_run(runs)]
    pooled = []
    if POOLED.exists():
        with open(POOLED) as f:
            pooled = list(csv.DictReader(f))
    for ax, size in zip(axes, sizes):
        for seed, stages in sorted(official.items()):
            pts = stages.get(size, [])
            ax.plot([p[0] for p in pts], [p[1] for p in pts], color="0.6", lw=0.9,
                    label=f"the official runs' logs ({len(official)} seeds)" if seed == min(official) else None)
        old = cuco_stages({"rows": pooled}).get(size, []) if pooled else []
        if old:
            ax.plot([p[0] for p in old], [p[1] for p in old], color="C1", lw=1.0, ls="-.",
                    label="ours before the per-cell token statistics (seed 0, superseded)")
        reached = False
        for i, (name, seed, stages) in enumerate(ours):
            pts = stages.get(size, [])
            if pts:
                reached = True
                v = split_method(name)[1]
                ax.plot([p[0] for p in pts], [p[1] for p in pts], color=_colour(i), lw=1.6,
                        ls=VARIANT_STYLES.get(v, "-."), label=f"ours, variant {variant_label(v)} (seed {seed})")
        ax.set_title(f"{size}x{size} stage" + ("" if reached else " (not reached yet)"))
        ax.set_xlabel("iteration in the stage")
        ax.set_xlim(0, 1000)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("deterministic evaluation")
    axes[0].legend(loc="upper left", fontsize=7)
    going = _running(runs)
    fig.suptitle("CuCo on Pusher, paper scale: ours beside the official runs" +
                 "".join(f"\n{g}" for g in going), fontsize=9)
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    _variant_footer(fig, runs)
    return save_figure(fig, out, "cuco_pusher_stages")


def draw_ga(runs, out):
    """``runs``: algorithm name -> seed -> GA run; each (variant, seed)'s best so far a line (the plain
    names dashed), every robot it trained a dot."""
    import matplotlib.pyplot as plt

    from .figures import save_figure
    fig, ax = plt.subplots(figsize=(7, 4.4))
    mean, se = TABLE1["pusher"]["ga"]
    ax.axhspan(mean - se, mean + se, color="C1", alpha=0.15, label=f"paper: GA {mean:.2f} ± {se:.2f}")
    ax.axhline(mean, color="C1", lw=1)
    robots = [(_num(r["env_steps"]) / 1e6, v) for _, _, run in each_run(runs) for r in run["rows"]
              for v in _numbers(r.get("scores"))]
    if robots:
        ax.plot(*zip(*robots), ".", color="0.55", ms=4, label="ours: each robot trained in the generation")
    for i, (name, seed, run) in enumerate(each_run(runs)):
        g = ga_generations(run)
        if g:
            v = split_method(name)[1]
            ax.plot([x[0] / 1e6 for x in g], [x[1] for x in g], "o", ls=VARIANT_STYLES.get(v, "-."),
                    color=_colour(i), ms=3, label=f"ours, variant {variant_label(v)} (seed {seed}): best so far")
    ax.set_xlabel("env steps (M)")
    ax.set_ylabel("fitness")
    ax.set_xlim(0, 24.6)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="upper left")
    going = _running(runs)
    ax.set_title("GA on Pusher, paper scale" + "".join(f"\n{g}" for g in going), fontsize=9)
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    _variant_footer(fig, runs)
    return save_figure(fig, out, "ga_pusher_generations")


def draw_best_so_far(runs, out, budget: float = BUDGET):
    """Every run's best score so far against env steps, a line per (method, variant, seed): the method's
    colour, the variant's line style (the plain, official names dashed), the seed's marker; a finished
    run's final test score a star at its end; at the budget, the paper's final mean ± standard error
    of each method in its colour."""
    import matplotlib.pyplot as plt

    from .figures import save_figure
    fig, ax = plt.subplots(figsize=(11, 5.2))
    for name, seed, run in each_run(runs):
        base, v = split_method(name)
        pts = best_so_far(run)
        if not pts:
            continue
        colour = METHOD_COLOURS.get(base, "0.3")
        marker = SEED_MARKERS[seed % len(SEED_MARKERS)]
        ax.plot([p[0] / 1e6 for p in pts], [p[1] for p in pts], color=colour, ls=VARIANT_STYLES.get(v, "-."),
                lw=1.4, marker=marker, ms=4, markevery=max(1, len(pts) // 8),
                label=_label(name, seed) + ("" if run["summary"] else f" ({_state(run)})"))
        if run["summary"]:
            ax.plot([pts[-1][0] / 1e6], [run["summary"]["final_score"]], "*", color=colour, ms=11, mec="k", mew=0.5)
    x0 = budget / 1e6
    for i, m in enumerate(METHODS):
        mean, se = TABLE1["pusher"][m]
        x = x0 + 0.3 * i  # side by side at the budget's edge
        ax.errorbar([x], [mean], yerr=[se], fmt="_", color=METHOD_COLOURS[m], ms=12, mew=2, elinewidth=3,
                    capsize=3, label=f"paper: {METHOD_NAMES[m]} {mean:.2f} ± {se:.2f}")
    ax.axvline(x0, color="0.7", lw=0.8, ls=":")
    ax.set_xlim(0, x0 + 0.3 * len(METHODS) + 0.3)
    ax.set_xlabel("env steps (M)")
    ax.set_ylabel("best score so far")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.set_title("Pusher at paper scale: each run's best score so far against env steps; at the budget, the "
                 "paper's final mean ± s.e. (Table 1, 7 runs)\nCuCo: its best deterministic evaluation so far, of "
                 "the stage it is in (each stage starts anew); GA, CPPN-NEAT, BO: the best fitness per "
                 "generation\n★: a finished run's final test score", fontsize=8)
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    _variant_footer(fig, runs)
    return save_figure(fig, out, "pusher_best_so_far")


def _cell(run: dict) -> tuple:
    """(ours, how far) of one run's row in pusher.md."""
    if run["summary"]:
        return f"{run['summary']['final_score']:.2f}", f"finished: {progress_text(run)}"
    if not run["rows"]:  # started, its first step (a GA generation: 12 robots) still under way
        return _state(run), progress_text(run)
    return running_text(run), progress_text(run)


def pusher_table(runs: dict, official: dict, study: dict | None = None, official_log=OFFICIAL) -> str:
    """``runs``: :func:`read_runs`' algorithm name -> seed -> run; ``official``: :func:`official_runs` of
    ``official_log``, whose training scores the stage table reads; ``study``: task -> the same as
    ``runs``, of the departure study's own results folder."""
    lines = ["# Pusher at paper scale: our campaign beside the paper", "",
             "Scale: `paper` (Table 2's settings; 24.6 M env steps per run). Ours: each (method, variant, seed) "
             f"run so far ({_seeds(runs) if runs else 'none'}); the paper: mean ± standard error over 7 runs "
             "(Table 1), which ran the official code.", "",
             "Variants (reports/paper.py): " + "; ".join(variant_note(v) for v in ["official", "corrected"] +
                                                          [v for v in _variants(runs) if v not in ("official", "corrected")]) + ".", "",
             "| method | variant | seed | ours | how far | paper (Table 1) |", "|---|---|---|---|---|---|"]
    for m in METHODS:
        mean, se = TABLE1["pusher"][m]
        paper = f"{mean:.2f} ± {se:.2f}"
        mine = of_method(runs, m)
        if not mine:
            lines.append(f"| {METHOD_NAMES[m]} | — | — | — | not started | {paper} |")
        for name in sorted(mine, key=method_order):
            v = variant_label(split_method(name)[1])
            by_seed = mine[name]
            for seed, run in sorted(by_seed.items()):
                ours, far = _cell(run)
                if run.get("settings"):  # not the scale's defaults: marked, and listed under the table
                    ours += " ⁵"
                lines.append(f"| {METHOD_NAMES[m]} | {v} | {seed} | {ours} | {far} | {paper} |")
            done = [run["summary"]["final_score"] for run in by_seed.values() if run["summary"]]
            if len(done) > 1:
                s = statistics.stdev(done) / math.sqrt(len(done))  # as Table 1's cells
                lines.append(f"| {METHOD_NAMES[m]} | {v} | mean of {len(done)} finished | "
                             f"{statistics.mean(done):.2f} ± {s:.2f} | | {paper} |")
    changed = [f"{_label(name, seed)}: {run['settings']}" for name, seed, run in each_run(runs) if run.get("settings")]
    if changed:
        lines += ["", "⁵ a run made with settings other than the scale's defaults (--set), in its mean too: " +
                  "; ".join(changed) + ". --defaults-only leaves them out."]
    lines += ["", "A (method, variant)'s mean is over that variant's finished seeds only. \"paused at stop-after=N\": "
              "the campaign's queue (reports/campaign/queue) stopped the run, checkpointed, after N steps; "
              "\"unfinished\": no process is running it now.", "",
              "The official CuCo runs' deterministic evaluation at the end of each stage (iteration 1000; "
              f"source: {SOURCE}), the best one of the stage, the mean training score at the logged iterations "
              f"{1000 - STAGE_TAIL}–1000, and their training episodes per stage (their logs hold no times):", "",
              "| seed | 3x3 | 5x5 | 7x7 | best in stage | training score, "
              f"iterations {1000 - STAGE_TAIL}–1000 | training episodes per stage |", "|---|---|---|---|---|---|---|"]
    windows = {s: official_train_window(official_log, (1000 - STAGE_TAIL, 1000), size=s) for s in (3, 5, 7)} \
        if official else {}
    for seed, stages in sorted(official.items()):
        ends = [stages[s][-1] for s in (3, 5, 7)]
        lines.append(f"| {seed} | " + " | ".join(f"{e[1]:.2f}" for e in ends) + " | " +
                     " / ".join(f"{max(r[1] for r in stages[s]):.2f}" for s in (3, 5, 7)) + " | " +
                     " / ".join(_f(windows[s].get(seed)) for s in (3, 5, 7)) + " | " +
                     " / ".join(f"{e[2]:,}" for e in ends) + " |")
    keys = {"cuco": ("size", "stage"), "ga": ("generation", "generation"), "cppn_neat": ("generation", "generation")}
    timed = [(name, seed, run) for name, seed, run in each_run(runs)
             if split_method(name)[0] in keys and run["rows"] and keys[split_method(name)[0]][0] in run["rows"][0]]
    if timed:
        lines += ["", "Wall time per stage and per generation, from our progress rows (the time the run was "
                  "running, on 2-core machines it shared with other work; unfinished ones so far):", ""]
        for name, seed, run in timed:
            key, unit = keys[split_method(name)[0]]
            for value, steps, hours in hours_per(run, key):
                what = f"{value}x{value} stage" if unit == "stage" else f"generation {value}"
                lines.append(f"- {_label(name, seed)}, {what}: {steps} step{'s' if steps != 1 else ''}, "
                             f"{hours:.2f} h")
    for name, by_seed in sorted(of_method(runs, "cuco").items(), key=lambda kv: method_order(kv[0])):
        for seed, run in sorted(by_seed.items()):
            stages = stage_summary(run)
            lines += ["", f"Ours, {_label(name, seed)}: the latest evaluation of each stage reached, the best "
                      f"of the stage, and the mean training score at the logged iterations of its last {STAGE_TAIL}:", ""]
            for size in sorted(stages):
                it, score, best, train = stages[size]
                lines.append(f"- {size}x{size}: {score:.2f} at iteration {it} (best {best:.2f}; training score "
                             f"{_f(train)}, iterations {max(0, it - STAGE_TAIL)}–{it})")
            if not stages:
                lines.append("- no evaluation yet")
    if study:
        lines += ["", f"The departure study's own runs (`<results>/{STUDY}/paper/`; departures.md compares them):", "",
                  "| task | method | variant | seed | state | how far |", "|---|---|---|---|---|---|"]
        for task, task_runs in sorted(study.items()):
            for name, seed, run in each_run(task_runs):
                state = "finished" if run["summary"] else _state(run)
                lines.append(f"| {TASK_NAMES.get(task, task)} | {METHOD_NAMES[split_method(name)[0]]} | "
                             f"{variant_label(split_method(name)[1])} | {seed} | {state} | {progress_text(run)} |")
    return "\n".join(lines) + "\n"


# ---- the departure study --------------------------------------------------------------------------
def departure_sources(results, task: str, seed: int) -> dict:
    """"ours" and "all-official": the run directory each comes from (ours from the study's own folder
    for :data:`STUDY_OURS`, from the main run otherwise)."""
    results = Path(results)
    ours_root = results / STUDY if (task, seed) in STUDY_OURS else results
    return {"ours": ours_root / "paper" / task / OURS / f"seed-{seed}",
            "all-official": results / "paper" / task / ALL_OFFICIAL / f"seed-{seed}"}


def first_stage_evaluations(run: dict | None, limit: int = DEPARTURE_ITERATIONS) -> dict:
    """iteration -> deterministic evaluation of a CuCo run's 3x3 stage, iterations <= ``limit``."""
    if run is None:
        return {}
    return {it: score for size, it, score, _ in _evaluations(run) if size == 3 and it <= limit}


def official_range(logs: dict, limit: int = DEPARTURE_ITERATIONS) -> dict:
    """iteration -> (min, max, mean, number of seeds) of the official runs' 3x3 evaluations (``logs``:
    :func:`official_runs`), iterations <= ``limit``."""
    at: dict = {}
    for stages in logs.values():
        for it, score, _ in stages.get(3, []):
            if it <= limit:
                at.setdefault(it, []).append(score)
    return {it: (min(v), max(v), statistics.mean(v), len(v)) for it, v in sorted(at.items())}


def departures(results, tasks=DEPARTURE_TASKS, seeds=DEPARTURE_SEEDS, logs=None) -> dict:
    """task -> {"official": :func:`official_range`, "official_seeds": [...], "official_bests": each
    official seed's best 3x3 evaluation up to the study's last iteration, "source": ...,
    "seeds": {seed: {"ours"/"all-official": {"path", "run", "evals"}}}}; ``logs``: task -> the
    official log file (default :data:`OFFICIAL_LOGS`)."""
    logs = OFFICIAL_LOGS if logs is None else logs
    out = {}
    for task in tasks:
        official = official_runs(logs[task]) if task in logs and Path(logs[task]).exists() else {}
        per_seed = {}
        for seed in seeds:
            per_seed[seed] = {}
            sources = departure_sources(results, task, seed)
            sources.update({label: Path(results) / folder / "paper" / task / ALL_OFFICIAL / f"seed-{seed}"
                            for label, (folder, _) in SINGLE_SETTINGS.items()})
            for who, path in sources.items():
                run = read_run(path) if path.is_dir() else None
                per_seed[seed][who] = {"path": path, "run": run, "evals": first_stage_evaluations(run),
                                       "train": train_window(run), "train_curve": train_curve(run)}
        bests = [max(v for it, v, _ in st[3] if it <= DEPARTURE_ITERATIONS) for st in official.values()
                 if any(it <= DEPARTURE_ITERATIONS for it, _, _ in st.get(3, []))]
        have = task in logs and Path(logs[task]).exists()
        train = official_train_window(logs[task]) if have else {}
        out[task] = {"official": official_range(official), "official_seeds": sorted(official),
                     "official_train": train, "official_train_curve": official_train_range(logs[task]) if have else {},
                     "official_bests": bests, "source": SOURCES.get(task, ""), "seeds": per_seed}
    return out


def _f(x) -> str:
    return "—" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.2f}"


def empty_cell_shares(run: dict | None, thirds: int = 3, size: int = 3) -> tuple[list, int]:
    """The mean of a CuCo run's ``empty_cell_designs`` (the share of an iteration's built designs with an
    empty cell: the bodies where the official token order and action map differ from ours) over each
    third of the study's iterations of stage ``size`` (None where no row records it: the column dates
    from 2026-12-18), and the number of iterations that record it."""
    span = DEPARTURE_ITERATIONS // thirds
    parts: list = [[] for _ in range(thirds)]
    for s, it, r in _stage_rows(run) if run else ():
        v = _num(r.get("empty_cell_designs"))
        if s == size and 1 <= it <= DEPARTURE_ITERATIONS and not math.isnan(v):
            parts[(it - 1) // span].append(v)
    return [statistics.mean(p) if p else None for p in parts], sum(map(len, parts))


def _far(entry: dict) -> str:
    run = entry["run"]
    if run is None:
        return "not started"
    evals = entry["evals"]
    last = max(evals) if evals else None
    n = len([r for r in run["rows"] if int(_num(r.get("size"))) == 3])
    shares, recorded = empty_cell_shares(run)
    span = DEPARTURE_ITERATIONS // len(shares)
    empty = ("" if not recorded else
             "; built designs with an empty cell: " + " / ".join(_f(v) for v in shares) + " over iterations "
             + " / ".join(f"{i * span + 1}–{(i + 1) * span}" for i in range(len(shares)))
             + f" (recorded at {recorded} iterations)")
    return (f"{min(n, DEPARTURE_ITERATIONS)} of its 3x3 stage's first {DEPARTURE_ITERATIONS} iterations"
            + (f", last evaluation at {last}" if last else ", no evaluation yet")
            + ("" if run["summary"] or n >= DEPARTURE_ITERATIONS else f" ({_state(run)})") + empty)


def departures_table(study: dict, results="<results>") -> str:
    """``study``: :func:`departures`. A row every :data:`DEPARTURE_EVERY` iterations per task and seed,
    and each one's best evaluation over the iterations so far."""
    results = str(results)
    lines = ["# The departure study: CuCo's 3x3 stage, ours against all-official", "",
             f"CuCo's deterministic evaluation (every 10 iterations) over the first {DEPARTURE_ITERATIONS} iterations "
             "of the 3x3 stage at paper scale (Table 2's settings): **ours** "
             f"(`{OURS}`, {variant_caption('corrected')}) against **all-official** (`{ALL_OFFICIAL}`, "
             f"{variant_caption('official')}), beside the official runs' logs: their min–max and mean over "
             "the official seeds at each iteration (the official logs' iteration i is their evaluation after update "
             "i + 1, their row 0 having 8,192 env steps, ours after update i: a one-update offset left as it is). "
             "The same seed gives both of ours the same random draws.", "",
             "Where each comes from: "
             + "; ".join(f"{TASK_NAMES[t]} seed {s}: ours {departure_sources(results, t, s)['ours']}"
                         for t in study for s in study[t]["seeds"])
             + f"; all-official: {results}/paper/<task>/{ALL_OFFICIAL}/seed-<n> (each limited to iterations "
             f"<= {DEPARTURE_ITERATIONS}). Pusher seed 0's ours is the study's own run: the main run's first "
             "iterations were made by an older code.", ""]
    for task, d in study.items():
        seeds = ", ".join(map(str, d["official_seeds"])) or "none"
        lines.append(f"- {TASK_NAMES[task]}: the official runs' logs: seeds {seeds} ({d['source']}; "
                     f"reports/data/official_cuco_{task}.csv)")
    lines += ["", "| task | seed | iteration | ours (corrected) | all-official | official runs: min–max | official runs: mean |",
              "|---|---|---|---|---|---|---|"]
    for task, d in study.items():
        off = d["official"]
        for seed, who in d["seeds"].items():
            ours, plain = who["ours"]["evals"], who["all-official"]["evals"]
            for it in range(DEPARTURE_EVERY, DEPARTURE_ITERATIONS + 1, DEPARTURE_EVERY):
                lo, hi, mean, _ = off.get(it, (None, None, None, 0))
                span = "—" if lo is None else f"{lo:.2f} – {hi:.2f}"
                lines.append(f"| {TASK_NAMES[task]} | {seed} | {it} | {_f(ours.get(it))} | {_f(plain.get(it))} | "
                             f"{span} | {_f(mean)} |")
            # a best so far only once the run has reached the window's end: a running one's would read as final
            bests = [max(v.values()) if v and max(v) >= DEPARTURE_ITERATIONS else None for v in (ours, plain)]
            per_official = d["official_bests"]
            span = f"{min(per_official):.2f} – {max(per_official):.2f}" if per_official else "—"
            mean = statistics.mean(per_official) if per_official else None
            lines.append(f"| {TASK_NAMES[task]} | {seed} | best so far (≤ {DEPARTURE_ITERATIONS}) | {_f(bests[0])} | "
                         f"{_f(bests[1])} | {span} | {_f(mean)} |")
            tr = list(d["official_train"].values())
            span = f"{min(tr):.2f} – {max(tr):.2f}" if tr else "—"
            lines.append(f"| {TASK_NAMES[task]} | {seed} | training score, iterations {TRAIN_WINDOW[0]}–{TRAIN_WINDOW[1]} | "
                         f"{_f(who['ours']['train'])} | {_f(who['all-official']['train'])} | {span} | "
                         f"{_f(statistics.mean(tr) if tr else None)} |")
    lines += pair_summary(study)
    lines += ["", "How far each of ours got:", ""]
    for task, d in study.items():
        for seed, who in d["seeds"].items():
            lines.append(f"- {TASK_NAMES[task]} seed {seed}: ours {_far(who['ours'])}; "
                         f"all-official {_far(who['all-official'])}")
    lines += ["", "— : no evaluation there (not reached yet, or the run has not started). Training score: the mean "
              "over those iterations of each iteration's training score (ours: the mean return of the last 20 "
              "training episodes; the official logs': of the last 10), steadier than one deterministic evaluation."]
    return "\n".join(lines) + "\n" + single_settings_table(study, results)


def _paired(diffs: list, higher: str) -> str:
    """Paired differences' mean ± standard error and in how many ``higher`` is above, as the reports say it."""
    n = len(diffs)
    se = statistics.stdev(diffs) / math.sqrt(n) if n > 1 else math.nan
    return (f"{statistics.mean(diffs):+.2f} ± {_f(se)} (mean ± standard error), {higher} higher in "
            f"{sum(d > 0 for d in diffs)} of {n}")


def pair_summary(study: dict) -> list[str]:
    """Ours − all-official over the (task, seed) pairs where both have reached iteration
    :data:`DEPARTURE_ITERATIONS`: at that evaluation, best so far, and training score."""
    done = [who for d in study.values() for who in d["seeds"].values()
            if all(who[k]["evals"] and max(who[k]["evals"]) >= DEPARTURE_ITERATIONS for k in ("ours", "all-official"))]
    if not done:
        return []
    it = DEPARTURE_ITERATIONS
    measures = {f"evaluation at {it}": lambda e: e["evals"][it], f"best so far (≤ {it})": lambda e: max(e["evals"].values()),
                f"training score, iterations {TRAIN_WINDOW[0]}–{TRAIN_WINDOW[1]}": lambda e: e["train"]}
    lines = ["", f"Ours − all-official over the {len(done)} (task, seed) pairs that have both reached iteration {it} "
             "(the standard error over the pairs):", ""]
    for name, get in measures.items():
        diffs = [get(w["ours"]) - get(w["all-official"]) for w in done
                 if get(w["ours"]) is not None and get(w["all-official"]) is not None]
        if diffs:
            lines.append(f"- {name}: {_paired(diffs, 'ours')}")
    return lines


def single_settings_table(study: dict, results="<results>") -> str:
    """All-official with one correction at a time (:data:`SINGLE_SETTINGS`) beside all-official and
    ours, for the (task, seed) pairs that have such a run; "" when none has."""
    labels = list(SINGLE_SETTINGS)
    pairs = [(t, s, who) for t, d in study.items() for s, who in d["seeds"].items()
             if any(who[label]["run"] is not None for label in labels)]
    if not pairs:
        return ""
    lines = ["", "## One setting at a time", "",
             "All-official with one of our corrections: " + "; ".join(
                 f"**{label}** (`{ALL_OFFICIAL}` with `{sets}`, {results}/{folder}/paper/<task>/{ALL_OFFICIAL}/seed-<n>)"
                 for label, (folder, sets) in SINGLE_SETTINGS.items()) + ".", "",
             "| task | seed | iteration | all-official | " + " | ".join(labels) + " | ours (corrected) |",
             "|---|---|---|---|" + "---|" * len(labels) + "---|"]
    for task, seed, who in pairs:
        order = ["all-official", *labels, "ours"]
        for it in range(DEPARTURE_EVERY, DEPARTURE_ITERATIONS + 1, DEPARTURE_EVERY):
            lines.append(f"| {TASK_NAMES[task]} | {seed} | {it} | " + " | ".join(_f(who[k]["evals"].get(it)) for k in order) + " |")
        lines.append(f"| {TASK_NAMES[task]} | {seed} | training score, iterations {TRAIN_WINDOW[0]}–{TRAIN_WINDOW[1]} | "
                     + " | ".join(_f(who[k]["train"]) for k in order) + " |")
    lines += ["", "How far each got: " + "; ".join(f"{TASK_NAMES[t]} seed {s} {label}: {_far(who[label])}"
                                                for t, s, who in pairs for label in labels) + "."]
    return "\n".join(lines) + "\n"


def ga_first_generation(path) -> tuple[list, bool]:
    """A GA run's first generation, each robot's fitness in the order they were drawn, and whether the
    generation is complete: its first progress row's ``scores``, or, while that generation still runs,
    the trainings its latest mid-step checkpoint holds (read with ``weights_only=True``)."""
    from cuco_bench.store import RunDir
    rd = RunDir(path)
    rows = rd.read_progress()
    if rows:
        return _numbers(rows[0].get("scores")), True
    if not rd.path.is_dir():
        return [], False
    payload = rd.load_latest_checkpoint(warn=lambda m: None)
    maps = ((payload or {}).get("partial") or {}).get("maps") or []
    return ([float(r["fitness"]) for r in maps[0][1]] if maps else []), False


def ga_pairs(results, seed: int = 0, task: str = "pusher") -> dict:
    """GA's first generation under both time-limit rules: the same seed draws the same robots and PPO
    seeds, so robot i of ``ga`` (a cut is a terminal, the official) pairs with robot i of
    ``ga+corrected`` (bootstrapped). {"official", "corrected": fitness lists, "complete": {...}}."""
    root = Path(results) / "paper" / task
    out = {"official": [], "corrected": [], "complete": {}}
    for who, name in (("official", "ga"), ("corrected", "ga+corrected")):
        out[who], out["complete"][who] = ga_first_generation(root / name / f"seed-{seed}")
    return out


def ga_pairs_table(pairs: dict, seed: int = 0) -> str:
    """The pairs of :func:`ga_pairs` as a table, with the mean difference and its standard error."""
    off, cor = pairs["official"], pairs["corrected"]
    n = min(len(off), len(cor))
    lines = ["", f"## GA's time-limit rule, robot by robot (Pusher seed {seed}, first generation)", "",
             "The same seed draws the same 12 first robots and their PPO seeds in `ga` and `ga+corrected`, so "
             "each robot is trained twice by EvoGym's PPO at paper scale (1001 updates), once with a time-limit "
             "cut as a terminal (the official, `ga`) and once bootstrapped (`ga+corrected`). The two may have "
             "run on different machines (`machines.jsonl` says where each part of a run ran)"
             + (": `ga+corrected` seed 0 ran before the file existed, and its robot 0, retrained by the same "
                "code on another machine, reached 8.635 against the 8.526 it had recorded, a measure of what a "
                "machine alone moves a robot's fitness." if seed == 0 else "."), ""]
    if not n:
        state = "not started" if not off else f"{len(off)} trained"
        return "\n".join(lines + [f"No pair yet (official: {state}; corrected: {len(cor)} trained)."]) + "\n"
    lines += ["| robot | terminal (official) | bootstrap (corrected) | bootstrap − terminal |", "|---|---|---|---|"]
    diffs = [cor[i] - off[i] for i in range(n)]
    lines += [f"| {i} | {off[i]:.2f} | {cor[i]:.2f} | {diffs[i]:+.2f} |" for i in range(n)]
    lines += ["", f"{n} pairs{'' if pairs['complete'].get('official') else ' (the official generation still trains)'}: "
              f"bootstrap − terminal {_paired(diffs, 'bootstrap')}; best robot: terminal "
              f"{max(off[:n]):.2f}, bootstrap {max(cor[:n]):.2f}."]
    return "\n".join(lines) + "\n"


def draw_departures(study: dict, out):
    """A column per task: the deterministic evaluation (top) and the training score (bottom, at the
    iterations the official logs keep it), our lines per seed (ours solid, all-official dashed), the
    official runs' range as a shaded band and their mean as a grey line."""
    import matplotlib.pyplot as plt

    from .figures import save_figure
    fig, axes = plt.subplots(2, len(study), figsize=(6.2 * len(study), 8.0), squeeze=False, sharex=True)
    for col, (task, d) in enumerate(study.items()):
        for ax, band, key in ((axes[0][col], d["official"], "evals"), (axes[1][col], d["official_train_curve"], "train_curve")):
            if band:
                its = list(band)
                ax.fill_between(its, [band[i][0] for i in its], [band[i][1] for i in its], color="0.8", alpha=0.7,
                                label=f"official runs' logs: min–max ({len(d['official_seeds'])} seeds)")
                ax.plot(its, [band[i][2] for i in its], color="0.45", lw=1.0, label="official runs' logs: mean")
            drawn = False
            for i, (seed, who) in enumerate(d["seeds"].items()):
                for name, ls, what in (("ours", "-", f"ours ({OURS})"), ("all-official", "--", f"all-official ({ALL_OFFICIAL})")):
                    curve = who[name][key]
                    if curve:
                        drawn = True
                        ax.plot(list(curve), list(curve.values()), color=_colour(i), ls=ls, lw=1.5, label=f"{what}, seed {seed}")
            if not drawn:
                ax.text(0.5, 0.5, "no run of ours yet", ha="center", va="center", transform=ax.transAxes)
            ax.set_xlim(0, DEPARTURE_ITERATIONS)
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7, loc="upper left")
        axes[0][col].set_title(f"{TASK_NAMES[task]}, 3x3 stage")
        axes[1][col].set_xlabel("iteration")
    axes[0][0].set_ylabel("deterministic evaluation")
    axes[1][0].set_ylabel(f"training score (every {OFFICIAL_LOG_EVERY} iterations)")
    fig.suptitle(f"The departure study: CuCo's first {DEPARTURE_ITERATIONS} iterations, ours (corrected) against "
                 "all-official, beside the official runs", fontsize=10)
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    fig.text(0.5, 0.005, f"{variant_note('corrected')}; {variant_note('official')}\ntraining score: ours the mean "
             "return of the last 20 training episodes, the official logs' of the last 10", ha="center", va="bottom",
             fontsize=7)
    return save_figure(fig, out, "departures")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description="Report the paper-scale campaign's runs (finished or not).")
    p.add_argument("--results", default="reports/campaign", help="the campaign's results directory")
    p.add_argument("--out", default="reports/out/paper", help="where to write the figures and the table")
    p.add_argument("--seeds", type=int, nargs="+", default=None, metavar="SEED",
                   help="only these seeds (default: every seed-N directory that has started)")
    p.add_argument("--variant", default=None, metavar="NAME",
                   help="only this variant's runs (the <method>+NAME folders; official: the plain names); "
                        "default: every variant, each its own rows and lines")
    from .figures import DEFAULTS_ONLY_HELP
    p.add_argument("--defaults-only", action="store_true", help=DEFAULTS_ONLY_HELP)
    a = p.parse_args(argv)
    results = Path(a.results)
    if not results.is_dir():  # a typo: one line, not empty tables over the committed ones
        from cuco_bench.errors import UserError
        raise UserError(f"no results folder {str(results)!r}")
    stops = stop_afters(results)
    runs = read_runs(results / "paper" / "pusher", a.seeds, a.variant, stops, a.defaults_only)
    study_root = results / STUDY / "paper"
    study_runs = {t.name: r for t in sorted(study_root.iterdir()) if t.is_dir()
                  and (r := read_runs(t, a.seeds, a.variant, stops, a.defaults_only))} if study_root.is_dir() else {}
    official = official_runs()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    from cuco_bench.store import atomic_write_bytes
    atomic_write_bytes(out / "pusher.md", pusher_table(runs, official, study_runs).encode())
    draw_best_so_far(runs, out)
    draw_cuco(of_method(runs, "cuco"), official, out)
    draw_ga(of_method(runs, "ga"), out)
    study = departures(results)
    atomic_write_bytes(out / "departures.md", (departures_table(study, results) + ga_pairs_table(ga_pairs(results))).encode())
    draw_departures(study, out)
    wrote = [out / "pusher.md", out / "pusher_best_so_far.png", out / "cuco_pusher_stages.png",
             out / "ga_pusher_generations.png", out / "departures.md", out / "departures.png"]
    if draw_bodies(runs, out):
        wrote.append(out / "pusher_bodies.png")
    print("wrote " + ", ".join(map(str, wrote)))
    return 0


if __name__ == "__main__":
    from cuco_bench.reports.figures import run_main
    raise SystemExit(run_main(main))
