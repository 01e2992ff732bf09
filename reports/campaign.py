"""The paper-scale campaign (campaign/), read while its runs are still going.

``python -m reports.campaign`` (``make campaign-report``) writes ``published/paper/``:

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
  (``campaign/superseded/cuco_pusher_seed0_pooled_tokens.csv``, superseded);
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

The runs and the official logs are read by :mod:`reports.campaign_runs`; the departure study's tables
and figure are :mod:`reports.departures`'.
"""

from __future__ import annotations

import argparse
import csv
import math
import statistics
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from cuco_bench.atomic import atomic_write_bytes
from cuco_bench.errors import UserError
from cuco_bench.sim.render import body_image

from .campaign_runs import (
    OFFICIAL,
    SOURCE,
    STAGE_TAIL,
    STUDY,
    as_matrix,
    as_number,
    as_numbers,
    best_so_far,
    cuco_stages,
    each_run,
    evaluations_of,
    fmt_number,
    ga_generations,
    hours_per,
    is_running,
    of_method,
    official_runs,
    official_train_window,
    progress_text,
    read_runs,
    run_colour,
    run_label,
    run_state,
    running_text,
    seeds_of,
    stage_summary,
    stop_afters,
    variants_of,
)
from .departures import departures, departures_table, draw_departures, ga_pairs, ga_pairs_table
from .figures import DEFAULTS_ONLY_HELP, save_figure
from .paper import METHOD_NAMES, METHODS, TABLE1, TASK_NAMES, method_order, split_method, variant_label, variant_note

# our first run's progress rows, before the control tokens were normalised per cell as the official's
# are (superseded), in the campaign's folder
POOLED = Path("superseded") / "cuco_pusher_seed0_pooled_tokens.csv"
METHOD_COLOURS = {"cuco": "C0", "cuco-ncu": "C4", "ga": "C2", "cppn_neat": "C3", "bo": "C5"}
VARIANT_STYLES = {"": "--", "corrected": "-", "corrected-v0": ":"}  # the plain (official) names dashed
SEED_MARKERS = ["o", "s", "^", "D", "v", "P", "X"]
BUDGET = 24_576_000  # env steps of a paper-scale Pusher run (Table 2: 3 stages x 1000 iterations x 8192)


def bodies(runs: dict) -> list:
    """(title, body, caption) per panel of ``pusher_bodies.png``, in :func:`each_run`'s order: for a
    curriculum run (rows with a ``size``), the design of the last evaluation of each stage reached; for
    the others, the best body so far (the summary's once finished)."""
    out = []
    for m, seed, run in each_run(runs):
        if not run["rows"]:
            continue
        name, rows = run_label(m, seed), run["rows"]
        if "size" in rows[-1]:
            last = {}
            for size, it, score, r in evaluations_of(run):
                design = as_matrix(r.get("design"))
                if design is not None:
                    last[size] = (it, score, design)
            current = int(as_number(rows[-1]["size"]))
            for size, (it, score, design) in sorted(last.items()):
                going = size == current and not run["summary"]
                out.append(
                    (
                        f"{name}, {size}x{size} stage" + (f" ({run_state(run)})" if going else ""),
                        design,
                        f"{score:.2f} at iteration {it}",
                    )
                )
        else:
            done = run["summary"]
            body = as_matrix(done.get("best_body")) if done else as_matrix(rows[-1].get("best_body"))
            score = done["final_score"] if done else as_number(rows[-1].get("best_score"))
            if body is not None:
                out.append(
                    (
                        f"{name}, best body" + ("" if done else " so far"),
                        body,
                        f"{score:.2f}" + (" (final test)" if done else ""),
                    )
                )
    return out


def _variant_footer(fig, runs: dict, y: float = 0.005):
    """The notes of the variants shown, at the foot of a figure."""
    notes = [variant_note(v) for v in variants_of(runs)]
    changed = [
        f"{run_label(name, seed)} ({run['settings']})" for name, seed, run in each_run(runs) if run.get("settings")
    ]
    if changed:
        notes.append("settings other than the scale's defaults: " + ", ".join(changed))
    if notes:
        fig.text(0.5, y, "; ".join(notes), ha="center", va="bottom", fontsize=7, wrap=True)


def draw_bodies(runs, out, per_row: int = 6):
    """The panels of :func:`bodies`, one voxel the same size in each (smaller bodies centred), at most
    ``per_row`` panels a row."""
    panels = bodies(runs)
    if not panels:
        return []
    n = max(max(len(b), len(b[0])) for _, b, _ in panels)
    cols = min(per_row, len(panels))
    nrows = -(-len(panels) // cols)
    fig, axes = plt.subplots(nrows, cols, figsize=(2.8 * cols, 3.1 * nrows + 0.4), squeeze=False)
    for ax in axes.ravel()[len(panels) :]:
        ax.axis("off")
    for ax, (title, body, caption) in zip(axes.ravel(), panels):
        h, w = len(body), len(body[0])
        grid = np.zeros((n, n), dtype=int)  # empty voxels around a smaller body
        top, left = (n - h) // 2, (n - w) // 2
        grid[top : top + h, left : left + w] = body
        ax.imshow(body_image(grid.tolist(), cell=16))
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_title(title.replace(", seed", "\nseed", 1), fontsize=8)
        ax.set_xlabel(caption, fontsize=8)
    fig.suptitle(f"Pusher at paper scale: the bodies behind the numbers ({seeds_of(runs)})", fontsize=10)
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    _variant_footer(fig, runs)
    return save_figure(fig, out, "pusher_bodies")


def draw_cuco(runs, official, out, pooled_path=None):
    """``runs``: algorithm name -> seed -> CuCo run (:func:`of_method`), each (variant, seed) a curve of
    its own colour, the plain (official) names dashed."""
    sizes = [3, 5, 7]
    fig, axes = plt.subplots(1, 3, figsize=(13, 4.2), sharey=True)
    ours = [(name, seed, cuco_stages(run)) for name, seed, run in each_run(runs)]
    pooled = []
    if pooled_path is not None and pooled_path.exists():
        with open(pooled_path) as f:
            pooled = list(csv.DictReader(f))
    for ax, size in zip(axes, sizes):
        for seed, stages in sorted(official.items()):
            pts = stages.get(size, [])
            ax.plot(
                [p[0] for p in pts],
                [p[1] for p in pts],
                color="0.6",
                lw=0.9,
                label=f"the official runs' logs ({len(official)} seeds)" if seed == min(official) else None,
            )
        old = cuco_stages({"rows": pooled}).get(size, []) if pooled else []
        if old:
            ax.plot(
                [p[0] for p in old],
                [p[1] for p in old],
                color="C1",
                lw=1.0,
                ls="-.",
                label="ours before the per-cell token statistics (seed 0, superseded)",
            )
        reached = False
        for i, (name, seed, stages) in enumerate(ours):
            pts = stages.get(size, [])
            if pts:
                reached = True
                v = split_method(name)[1]
                ax.plot(
                    [p[0] for p in pts],
                    [p[1] for p in pts],
                    color=run_colour(i),
                    lw=1.6,
                    ls=VARIANT_STYLES.get(v, "-."),
                    label=f"ours, variant {variant_label(v)} (seed {seed})",
                )
        ax.set_title(f"{size}x{size} stage" + ("" if reached else " (not reached yet)"))
        ax.set_xlabel("iteration in the stage")
        ax.set_xlim(0, 1000)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("deterministic evaluation")
    axes[0].legend(loc="upper left", fontsize=7)
    going = is_running(runs)
    fig.suptitle(
        "CuCo on Pusher, paper scale: ours beside the official runs" + "".join(f"\n{g}" for g in going), fontsize=9
    )
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    _variant_footer(fig, runs)
    return save_figure(fig, out, "cuco_pusher_stages")


def draw_ga(runs, out):
    """``runs``: algorithm name -> seed -> GA run; each (variant, seed)'s best so far a line (the plain
    names dashed), every robot it trained a dot."""
    fig, ax = plt.subplots(figsize=(7, 4.4))
    mean, se = TABLE1["pusher"]["ga"]
    ax.axhspan(mean - se, mean + se, color="C1", alpha=0.15, label=f"paper: GA {mean:.2f} ± {se:.2f}")
    ax.axhline(mean, color="C1", lw=1)
    robots = [
        (as_number(r["env_steps"]) / 1e6, v)
        for _, _, run in each_run(runs)
        for r in run["rows"]
        for v in as_numbers(r.get("scores"))
    ]
    if robots:
        ax.plot(*zip(*robots), ".", color="0.55", ms=4, label="ours: each robot trained in the generation")
    for i, (name, seed, run) in enumerate(each_run(runs)):
        g = ga_generations(run)
        if g:
            v = split_method(name)[1]
            ax.plot(
                [x[0] / 1e6 for x in g],
                [x[1] for x in g],
                "o",
                ls=VARIANT_STYLES.get(v, "-."),
                color=run_colour(i),
                ms=3,
                label=f"ours, variant {variant_label(v)} (seed {seed}): best so far",
            )
    ax.set_xlabel("env steps (M)")
    ax.set_ylabel("fitness")
    ax.set_xlim(0, 24.6)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="upper left")
    going = is_running(runs)
    ax.set_title("GA on Pusher, paper scale" + "".join(f"\n{g}" for g in going), fontsize=9)
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    _variant_footer(fig, runs)
    return save_figure(fig, out, "ga_pusher_generations")


def draw_best_so_far(runs, out, budget: float = BUDGET):
    """Every run's best score so far against env steps, a line per (method, variant, seed): the method's
    colour, the variant's line style (the plain, official names dashed), the seed's marker; a finished
    run's final test score a star at its end; at the budget, the paper's final mean ± standard error
    of each method in its colour."""
    fig, ax = plt.subplots(figsize=(11, 5.2))
    for name, seed, run in each_run(runs):
        base, v = split_method(name)
        pts = best_so_far(run)
        if not pts:
            continue
        colour = METHOD_COLOURS.get(base, "0.3")
        marker = SEED_MARKERS[seed % len(SEED_MARKERS)]
        ax.plot(
            [p[0] / 1e6 for p in pts],
            [p[1] for p in pts],
            color=colour,
            ls=VARIANT_STYLES.get(v, "-."),
            lw=1.4,
            marker=marker,
            ms=4,
            markevery=max(1, len(pts) // 8),
            label=run_label(name, seed) + ("" if run["summary"] else f" ({run_state(run)})"),
        )
        if run["summary"]:
            ax.plot([pts[-1][0] / 1e6], [run["summary"]["final_score"]], "*", color=colour, ms=11, mec="k", mew=0.5)
    x0 = budget / 1e6
    for i, m in enumerate(METHODS):
        mean, se = TABLE1["pusher"][m]
        x = x0 + 0.3 * i  # side by side at the budget's edge
        ax.errorbar(
            [x],
            [mean],
            yerr=[se],
            fmt="_",
            color=METHOD_COLOURS[m],
            ms=12,
            mew=2,
            elinewidth=3,
            capsize=3,
            label=f"paper: {METHOD_NAMES[m]} {mean:.2f} ± {se:.2f}",
        )
    ax.axvline(x0, color="0.7", lw=0.8, ls=":")
    ax.set_xlim(0, x0 + 0.3 * len(METHODS) + 0.3)
    ax.set_xlabel("env steps (M)")
    ax.set_ylabel("best score so far")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.set_title(
        "Pusher at paper scale: each run's best score so far against env steps; at the budget, the "
        "paper's final mean ± s.e. (Table 1, 7 runs)\nCuCo: its best deterministic evaluation so far, of "
        "the stage it is in (each stage starts anew); GA, CPPN-NEAT, BO: the best fitness per "
        "generation\n★: a finished run's final test score",
        fontsize=8,
    )
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    _variant_footer(fig, runs)
    return save_figure(fig, out, "pusher_best_so_far")


def _cell(run: dict) -> tuple:
    """(ours, how far) of one run's row in pusher.md."""
    if run["summary"]:
        return f"{run['summary']['final_score']:.2f}", f"finished: {progress_text(run)}"
    if not run["rows"]:  # started, its first step (a GA generation: 12 robots) still under way
        return run_state(run), progress_text(run)
    return running_text(run), progress_text(run)


def pusher_table(runs: dict, official: dict, study: dict | None = None, official_log=OFFICIAL) -> str:
    """``runs``: :func:`read_runs`' algorithm name -> seed -> run; ``official``: :func:`official_runs` of
    ``official_log``, whose training scores the stage table reads; ``study``: task -> the same as
    ``runs``, of the departure study's own results folder."""
    lines = [
        "# Pusher at paper scale: our campaign beside the paper",
        "",
        "Scale: `paper` (Table 2's settings; 24.6 M env steps per run). Ours: each (method, variant, seed) "
        f"run so far ({seeds_of(runs) if runs else 'none'}); the paper: mean ± standard error over 7 runs "
        "(Table 1), which ran the official code.",
        "",
        "Variants (reports/paper.py): "
        + "; ".join(
            variant_note(v)
            for v in ["official", "corrected"] + [v for v in variants_of(runs) if v not in ("official", "corrected")]
        )
        + ".",
        "",
        "| method | variant | seed | ours | how far | paper (Table 1) |",
        "|---|---|---|---|---|---|",
    ]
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
                lines.append(
                    f"| {METHOD_NAMES[m]} | {v} | mean of {len(done)} finished | "
                    f"{statistics.mean(done):.2f} ± {s:.2f} | | {paper} |"
                )
    changed = [
        f"{run_label(name, seed)}: {run['settings']}" for name, seed, run in each_run(runs) if run.get("settings")
    ]
    if changed:
        lines += [
            "",
            "⁵ a run made with settings other than the scale's defaults (--set), in its mean too: "
            + "; ".join(changed)
            + ". --defaults-only leaves them out.",
        ]
    lines += [
        "",
        "A (method, variant)'s mean is over that variant's finished seeds only. \"paused at stop-after=N\": "
        "the campaign's queue (campaign/queue) stopped the run, checkpointed, after N steps; "
        "\"unfinished\": no process is running it now.",
        "",
        "The official CuCo runs' deterministic evaluation at the end of each stage (iteration 1000; "
        f"source: {SOURCE}), the best one of the stage, the mean training score at the logged iterations "
        f"{1000 - STAGE_TAIL}–1000, and their training episodes per stage (their logs hold no times):",
        "",
        "| seed | 3x3 | 5x5 | 7x7 | best in stage | training score, "
        f"iterations {1000 - STAGE_TAIL}–1000 | training episodes per stage |",
        "|---|---|---|---|---|---|---|",
    ]
    windows = (
        {s: official_train_window(official_log, (1000 - STAGE_TAIL, 1000), size=s) for s in (3, 5, 7)}
        if official
        else {}
    )
    for seed, stages in sorted(official.items()):
        ends = [stages[s][-1] for s in (3, 5, 7)]
        lines.append(
            f"| {seed} | "
            + " | ".join(f"{e[1]:.2f}" for e in ends)
            + " | "
            + " / ".join(f"{max(r[1] for r in stages[s]):.2f}" for s in (3, 5, 7))
            + " | "
            + " / ".join(fmt_number(windows[s].get(seed)) for s in (3, 5, 7))
            + " | "
            + " / ".join(f"{e[2]:,}" for e in ends)
            + " |"
        )
    keys = {"cuco": ("size", "stage"), "ga": ("generation", "generation"), "cppn_neat": ("generation", "generation")}
    timed = [
        (name, seed, run)
        for name, seed, run in each_run(runs)
        if split_method(name)[0] in keys and run["rows"] and keys[split_method(name)[0]][0] in run["rows"][0]
    ]
    if timed:
        lines += [
            "",
            "Wall time per stage and per generation, from our progress rows (the time the run was "
            "running, on 2-core machines it shared with other work; unfinished ones so far):",
            "",
        ]
        for name, seed, run in timed:
            key, unit = keys[split_method(name)[0]]
            for value, steps, hours in hours_per(run, key):
                what = f"{value}x{value} stage" if unit == "stage" else f"generation {value}"
                lines.append(
                    f"- {run_label(name, seed)}, {what}: {steps} step{'s' if steps != 1 else ''}, {hours:.2f} h"
                )
    for name, by_seed in sorted(of_method(runs, "cuco").items(), key=lambda kv: method_order(kv[0])):
        for seed, run in sorted(by_seed.items()):
            stages = stage_summary(run)
            lines += [
                "",
                f"Ours, {run_label(name, seed)}: the latest evaluation of each stage reached, the best "
                f"of the stage, and the mean training score at the logged iterations of its last {STAGE_TAIL}:",
                "",
            ]
            for size in sorted(stages):
                it, score, best, train = stages[size]
                lines.append(
                    f"- {size}x{size}: {score:.2f} at iteration {it} (best {best:.2f}; training score "
                    f"{fmt_number(train)}, iterations {max(0, it - STAGE_TAIL)}–{it})"
                )
            if not stages:
                lines.append("- no evaluation yet")
    if study:
        lines += [
            "",
            f"The departure study's own runs (`<results>/{STUDY}/paper/`; departures.md compares them):",
            "",
            "| task | method | variant | seed | state | how far |",
            "|---|---|---|---|---|---|",
        ]
        for task, task_runs in sorted(study.items()):
            for name, seed, run in each_run(task_runs):
                state = "finished" if run["summary"] else run_state(run)
                lines.append(
                    f"| {TASK_NAMES.get(task, task)} | {METHOD_NAMES[split_method(name)[0]]} | "
                    f"{variant_label(split_method(name)[1])} | {seed} | {state} | {progress_text(run)} |"
                )
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description="Report the paper-scale campaign's runs (finished or not).")
    p.add_argument("--results", default="campaign", help="the campaign's results directory")
    p.add_argument("--out", default="published/paper", help="where to write the figures and the table")
    p.add_argument(
        "--seeds",
        type=int,
        nargs="+",
        default=None,
        metavar="SEED",
        help="only these seeds (default: every seed-N directory that has started)",
    )
    p.add_argument(
        "--variant",
        default=None,
        metavar="NAME",
        help="only this variant's runs (the <method>+NAME folders; official: the plain names); "
        "default: every variant, each its own rows and lines",
    )

    p.add_argument("--defaults-only", action="store_true", help=DEFAULTS_ONLY_HELP)
    a = p.parse_args(argv)
    results = Path(a.results)
    if not results.is_dir():  # a typo: one line, not empty tables over the committed ones
        raise UserError(f"no results folder {str(results)!r}")
    stops = stop_afters(results)
    runs = read_runs(results / "paper" / "pusher", a.seeds, a.variant, stops, a.defaults_only)
    study_root = results / STUDY / "paper"
    study_runs = (
        {
            t.name: r
            for t in sorted(study_root.iterdir())
            if t.is_dir() and (r := read_runs(t, a.seeds, a.variant, stops, a.defaults_only))
        }
        if study_root.is_dir()
        else {}
    )
    official = official_runs()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)

    atomic_write_bytes(out / "pusher.md", pusher_table(runs, official, study_runs).encode())
    draw_best_so_far(runs, out)
    draw_cuco(of_method(runs, "cuco"), official, out, results / POOLED)
    draw_ga(of_method(runs, "ga"), out)
    study = departures(results)
    atomic_write_bytes(
        out / "departures.md", (departures_table(study, results) + ga_pairs_table(ga_pairs(results))).encode()
    )
    draw_departures(study, out)
    wrote = [
        out / "pusher.md",
        out / "pusher_best_so_far.png",
        out / "cuco_pusher_stages.png",
        out / "ga_pusher_generations.png",
        out / "departures.md",
        out / "departures.png",
    ]
    if draw_bodies(runs, out):
        wrote.append(out / "pusher_bodies.png")
    print("wrote " + ", ".join(map(str, wrote)))
    return 0


if __name__ == "__main__":
    from cuco_bench.reports.figures import run_main

    raise SystemExit(run_main(main))
