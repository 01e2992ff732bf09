"""The paper-scale campaign (reports/campaign/), read while its runs are still going.

``python -m reports.campaign`` (``make campaign-report``) writes ``reports/out/paper/``:

- ``cuco_pusher_stages.png``: CuCo's deterministic evaluation against the iteration of each curriculum
  stage, beside the four official runs' curves of the same stage (``reports/data/official_cuco_pusher.csv``)
  and our first run's, whose control tokens were normalised with statistics pooled over cells
  (``reports/data/cuco_pusher_seed0_pooled_tokens.csv``, superseded);
- ``ga_pusher_generations.png``: GA's best fitness so far per generation against env steps, each
  robot the generation trained as a dot, and the paper's GA result as a band;
- ``pusher_bodies.png``: the bodies behind those numbers: CuCo's design at the last evaluation of each
  stage reached (a finished stage's is the one it hands on) and each other method's best body so far;
- ``pusher.md``: the Pusher row of Table 1, ours beside the paper's, each unfinished run marked with
  how far it got (iterations or generations, env steps, hours), the wall time of each CuCo stage and
  GA generation, and the official CuCo runs' evaluation at the end of each stage.

Every seed under ``reports/campaign/paper/pusher/<method>/`` is read (``--seeds`` picks some): a curve,
a body panel and a table row per seed, and in the table the mean ± standard error of a method's
finished seeds once it has two. Our numbers come from paper-scale runs only (``--scale paper``); a
run still going shows its latest evaluation and best score, never a final score.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import statistics
from pathlib import Path

from .paper import METHOD_NAMES, METHODS, TABLE1

OFFICIAL = Path(__file__).with_name("data") / "official_cuco_pusher.csv"
# our first run, before the control tokens were normalised per cell as the official's are (superseded)
POOLED = Path(__file__).with_name("data") / "cuco_pusher_seed0_pooled_tokens.csv"
OUR_COLOURS = ["C0", "C2", "C3", "C4", "C5"]  # C1 is the paper's band and our superseded run
SOURCE = "ModularEvoGym, examples/saved_data/Pusher-v0/CuCo_Pusher-v0_seed_*/stage_*/fitness_log*.csv"


def official_runs(path=OFFICIAL) -> dict:
    """seed -> stage size -> list of (iteration, eval_score, training episodes so far) from the official logs."""
    out: dict = {}
    with open(path) as f:
        for row in csv.DictReader(line for line in f if not line.startswith("#")):
            out.setdefault(int(row["seed"]), {}).setdefault(int(row["stage_size"]), []).append(
                (int(row["iteration"]), float(row["eval_score"]), int(row["episodes"])))
    return out


def _num(v):
    try:
        x = float(v)
    except (TypeError, ValueError):
        return math.nan
    return x


def read_run(path: Path) -> dict | None:
    """A run directory's config, progress rows and summary (None if it has not started)."""
    path = Path(path)
    if not (path / "progress.csv").exists():
        return None
    with open(path / "progress.csv") as f:
        rows = list(csv.DictReader(f))
    summary = json.loads((path / "summary.json").read_text()) if (path / "summary.json").exists() else None
    config = json.loads((path / "config.json").read_text()) if (path / "config.json").exists() else {}
    return {"rows": rows, "summary": summary, "config": config, "path": path}


def read_runs(root: Path, seeds=None) -> dict:
    """method -> seed -> run, for every started ``<method>/seed-<n>`` under ``root`` (or the given seeds)."""
    out: dict = {}
    for m in METHODS:
        for d in (root / m).glob("seed-*"):
            seed = d.name[len("seed-"):]
            if seed.isdigit() and (seeds is None or int(seed) in seeds) and (run := read_run(d)) is not None:
                out.setdefault(m, {})[int(seed)] = run
    return out


def each_run(runs: dict):
    """(method, seed, run) of :func:`read_runs`' result, in METHODS order, then by seed."""
    for m in METHODS:
        for seed, run in sorted(runs.get(m, {}).items()):
            yield m, seed, run


def _seeds(runs: dict) -> str:
    seeds = sorted({seed for _, seed, _ in each_run(runs)})
    return ("seed " if len(seeds) == 1 else "seeds ") + ", ".join(map(str, seeds))


def _running(by_seed: dict) -> list:
    """"seed N: how far" of each unfinished run of one method, for a figure's title."""
    return [f"seed {seed}: {progress_text(run)}" for seed, run in sorted(by_seed.items()) if not run["summary"]]


def _label(name: str, seed: int) -> str:
    return f"{name} (seed {seed})"


def progress_text(run: dict) -> str:
    """How far a run got: its steps, env steps of its budget, and hours of wall time."""
    if not run["rows"]:
        return "started; its first step has not finished yet"
    last = run["rows"][-1]
    budget = run["config"].get("budget") or 1
    spent = int(_num(last.get("env_steps")) or 0)
    unit = "iterations" if "iteration" in last else "generations"
    n = int(_num(last.get("iteration", last.get("generation", last.get("step", 0)))) or 0)
    if unit == "generations":
        n += 1  # generations are counted from 0
    unit = unit if n != 1 else unit[:-1]
    hours = _num(last.get("wall_time")) / 3600
    return f"{n} {unit}, {spent / 1e6:.2f} M of {budget / 1e6:.1f} M env steps ({100 * spent / budget:.0f} %), {hours:.1f} h"


def running_text(run: dict) -> str:
    """An unfinished run's cell: its best score so far; for CuCo, whose best score is its stage's, also
    the stage it is in and the last evaluation of each stage before it."""
    last = run["rows"][-1]
    best = _num(last.get("best_score"))
    text = f"best so far {best:.2f}" if not math.isnan(best) else ""
    if "size" in last:
        size = int(_num(last["size"]))
        ended = [f"{s}x{s} stage ended at {pts[-1][1]:.2f}" for s, pts in cuco_stages(run).items()
                 if s != size and pts]
        text = "; ".join([f"{size}x{size} stage" + (f", {text}" if text else "")] + ended)
    return f"running ({text})" if text else "running"


def _evaluations(run: dict):
    """(stage size, iteration within the stage, eval score, row) of each evaluation of a CuCo run."""
    first: dict = {}
    for r in run["rows"]:
        size, it, score = int(_num(r["size"])), int(_num(r["iteration"])), _num(r.get("eval_score"))
        first.setdefault(size, it - 1)
        if not math.isnan(score):
            yield size, it - first[size], score, r


def cuco_stages(run: dict) -> dict:
    """stage size -> list of (iteration within the stage, eval score) of a CuCo run's evaluations."""
    out: dict = {}
    for size, it, score, _ in _evaluations(run):
        out.setdefault(size, []).append((it, score))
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
    """(title, body, caption) per panel of ``pusher_bodies.png``, in METHODS order: for a curriculum
    run (rows with a ``size``), the design of the last evaluation of each stage reached; for the
    others, the best body so far (the summary's once finished)."""
    out = []
    for m, seed, run in each_run(runs):
        if not run["rows"]:
            continue
        name, rows = _label(METHOD_NAMES[m], seed), run["rows"]
        if "size" in rows[-1]:
            last = {}
            for size, it, score, r in _evaluations(run):
                design = _matrix(r.get("design"))
                if design is not None:
                    last[size] = (it, score, design)
            current = int(_num(rows[-1]["size"]))
            for size, (it, score, design) in sorted(last.items()):
                going = size == current and not run["summary"]
                out.append((f"{name}, {size}x{size} stage" + (" (running)" if going else ""), design,
                            f"{score:.2f} at iteration {it}"))
        else:
            done = run["summary"]
            body = _matrix(done.get("best_body")) if done else _matrix(rows[-1].get("best_body"))
            score = done["final_score"] if done else _num(rows[-1].get("best_score"))
            if body is not None:
                out.append((f"{name}, best body" + ("" if done else " so far"), body,
                            f"{score:.2f}" + (" (final test)" if done else "")))
    return out


def draw_bodies(runs, out):
    """The panels of :func:`bodies`, one voxel the same size in each (smaller bodies centred)."""
    import matplotlib.pyplot as plt
    import numpy as np

    from cuco_bench.sim.render import body_image

    from .figures import save_figure
    panels = bodies(runs)
    if not panels:
        return []
    n = max(max(len(b), len(b[0])) for _, b, _ in panels)
    fig, axes = plt.subplots(1, len(panels), figsize=(2.6 * len(panels), 3.0), squeeze=False)
    for ax, (title, body, caption) in zip(axes[0], panels):
        h, w = len(body), len(body[0])
        grid = np.zeros((n, n), dtype=int)  # empty voxels around a smaller body
        top, left = (n - h) // 2, (n - w) // 2
        grid[top:top + h, left:left + w] = body
        ax.imshow(body_image(grid.tolist(), cell=16))
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_title(title, fontsize=9)
        ax.set_xlabel(caption, fontsize=9)
    fig.suptitle(f"Pusher at paper scale: the bodies behind the numbers ({_seeds(runs)})", fontsize=10)
    fig.tight_layout()
    return save_figure(fig, out, "pusher_bodies")


def draw_cuco(by_seed, official, out):
    """``by_seed``: seed -> CuCo run (read_runs(...)["cuco"]), each seed a curve of its own colour."""
    import matplotlib.pyplot as plt

    from .figures import save_figure
    sizes = [3, 5, 7]
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8), sharey=True)
    ours = {seed: cuco_stages(run) for seed, run in sorted(by_seed.items())}
    pooled = []
    if POOLED.exists():
        with open(POOLED) as f:
            pooled = list(csv.DictReader(f))
    for ax, size in zip(axes, sizes):
        for seed, stages in sorted(official.items()):
            pts = stages.get(size, [])
            ax.plot([p[0] for p in pts], [p[1] for p in pts], color="0.6", lw=0.9,
                    label="official (4 seeds)" if seed == min(official) else None)
        old = cuco_stages({"rows": pooled}).get(size, []) if pooled else []
        if old:
            ax.plot([p[0] for p in old], [p[1] for p in old], color="C1", lw=1.0, ls="--",
                    label="ours before the per-cell token statistics (seed 0, superseded)")
        reached = False
        for i, (seed, stages) in enumerate(ours.items()):
            pts = stages.get(size, [])
            if pts:
                reached = True
                ax.plot([p[0] for p in pts], [p[1] for p in pts], color=OUR_COLOURS[i % len(OUR_COLOURS)],
                        lw=1.6, label=f"ours (seed {seed})")
        ax.set_title(f"{size}x{size} stage" + ("" if reached else " (not reached yet)"))
        ax.set_xlabel("iteration in the stage")
        ax.set_xlim(0, 1000)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("deterministic evaluation")
    axes[0].legend(loc="upper left", fontsize=8)
    going = _running(by_seed)
    fig.suptitle("CuCo on Pusher, paper scale: ours beside the official runs" +
                 (f"\nours, running: {'; '.join(going)}" if going else ""), fontsize=10)
    fig.tight_layout()
    return save_figure(fig, out, "cuco_pusher_stages")


def draw_ga(by_seed, out):
    """``by_seed``: seed -> GA run; each seed's best so far a line, every robot it trained a dot."""
    import matplotlib.pyplot as plt

    from .figures import save_figure
    fig, ax = plt.subplots(figsize=(6.5, 3.8))
    mean, se = TABLE1["pusher"]["ga"]
    ax.axhspan(mean - se, mean + se, color="C1", alpha=0.15, label=f"paper: GA {mean:.2f} ± {se:.2f}")
    ax.axhline(mean, color="C1", lw=1)
    robots = [(_num(r["env_steps"]) / 1e6, v) for run in by_seed.values() for r in run["rows"]
              for v in _numbers(r.get("scores"))]
    if robots:
        ax.plot(*zip(*robots), ".", color="0.55", ms=4, label="ours: each robot trained in the generation")
    for i, (seed, run) in enumerate(sorted(by_seed.items())):
        g = ga_generations(run)
        if g:
            ax.plot([x[0] / 1e6 for x in g], [x[1] for x in g], "o-", color=OUR_COLOURS[i % len(OUR_COLOURS)],
                    ms=3, label=f"ours (seed {seed}): best so far")
    ax.set_xlabel("env steps (M)")
    ax.set_ylabel("fitness")
    ax.set_xlim(0, 24.6)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper left")
    going = _running(by_seed)
    ax.set_title("GA on Pusher, paper scale" + (f"\nrunning: {'; '.join(going)}" if going else ""), fontsize=10)
    fig.tight_layout()
    return save_figure(fig, out, "ga_pusher_generations")


def _cell(run: dict) -> tuple:
    """(ours, how far) of one run's row in pusher.md."""
    if run["summary"]:
        return f"{run['summary']['final_score']:.2f}", f"finished: {progress_text(run)}"
    if not run["rows"]:  # started, its first step (a GA generation: 12 robots) still under way
        return "running", progress_text(run)
    return running_text(run), progress_text(run)


def pusher_table(runs: dict, official: dict) -> str:
    """``runs``: :func:`read_runs`' method -> seed -> run."""
    lines = ["# Pusher at paper scale: our campaign beside the paper", "",
             "Scale: `paper` (Table 2's settings; 24.6 M env steps per run). Ours: each seed run so far "
             f"({_seeds(runs)}); the paper: mean ± standard error over 7 runs (Table 1).", "",
             "| method | seed | ours | how far | paper (Table 1) |", "|---|---|---|---|---|"]
    for m in METHODS:
        mean, se = TABLE1["pusher"][m]
        paper = f"{mean:.2f} ± {se:.2f}"
        by_seed = runs.get(m, {})
        if not by_seed:
            lines.append(f"| {METHOD_NAMES[m]} | — | — | not started | {paper} |")
        for seed, run in sorted(by_seed.items()):
            ours, far = _cell(run)
            lines.append(f"| {METHOD_NAMES[m]} | {seed} | {ours} | {far} | {paper} |")
        done = [run["summary"]["final_score"] for run in by_seed.values() if run["summary"]]
        if len(done) > 1:
            se = statistics.stdev(done) / math.sqrt(len(done))  # as Table 1's cells
            lines.append(f"| {METHOD_NAMES[m]} | mean of {len(done)} finished | {statistics.mean(done):.2f} ± {se:.2f} "
                         f"| | {paper} |")
    lines += ["", "The official CuCo runs' deterministic evaluation at the end of each stage (iteration 1000; "
              f"source: {SOURCE}), with their training episodes per stage (their logs hold no times):", "",
              "| seed | 3x3 | 5x5 | 7x7 | training episodes per stage |", "|---|---|---|---|---|"]
    for seed, stages in sorted(official.items()):
        ends = [stages[s][-1] for s in (3, 5, 7)]
        lines.append(f"| {seed} | " + " | ".join(f"{e[1]:.2f}" for e in ends) + " | " +
                     " / ".join(f"{e[2]:,}" for e in ends) + " |")
    keys = {"cuco": ("size", "stage"), "ga": ("generation", "generation")}
    timed = [(m, seed, run) for m, seed, run in each_run(runs) if m in keys and run["rows"]]
    if timed:
        lines += ["", "Wall time per stage and per generation, from our progress rows (the time the run was "
                  "running, on 2-core machines it shared with other work; unfinished ones so far):", ""]
        for m, seed, run in timed:
            key, unit = keys[m]
            for value, steps, hours in hours_per(run, key):
                name = f"{value}x{value} stage" if unit == "stage" else f"generation {value}"
                lines.append(f"- {_label(METHOD_NAMES[m], seed)} {name}: {steps} step{'s' if steps != 1 else ''}, "
                             f"{hours:.2f} h")
    for seed, run in sorted(runs.get("cuco", {}).items()):
        stages = cuco_stages(run)
        lines += ["", f"Ours, CuCo seed {seed}: the latest evaluation of each stage reached:", ""]
        for size in sorted(stages):
            it, score = stages[size][-1]
            lines.append(f"- {size}x{size}: {score:.2f} at iteration {it}")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description="Report the paper-scale campaign's runs (finished or not).")
    p.add_argument("--results", default="reports/campaign", help="the campaign's results directory")
    p.add_argument("--out", default="reports/out/paper", help="where to write the figures and the table")
    p.add_argument("--seeds", type=int, nargs="+", default=None, metavar="SEED",
                   help="only these seeds (default: every seed-N directory that has started)")
    a = p.parse_args(argv)
    runs = read_runs(Path(a.results) / "paper" / "pusher", a.seeds)
    official = official_runs()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    from cuco_bench.store import atomic_write_bytes
    atomic_write_bytes(out / "pusher.md", pusher_table(runs, official).encode())
    draw_cuco(runs.get("cuco", {}), official, out)
    draw_ga(runs.get("ga", {}), out)
    wrote = [out / "pusher.md", out / "cuco_pusher_stages.png", out / "ga_pusher_generations.png"]
    if draw_bodies(runs, out):
        wrote.append(out / "pusher_bodies.png")
    print("wrote " + ", ".join(map(str, wrote)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
