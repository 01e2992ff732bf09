"""Learning curves (paper Figure 15): best score vs env steps per task, mean ± standard error over
seeds, one line per method, from run directories only.
``python -m cuco_bench.reports.curves --scale smoke`` (``make curves``) writes ``published/<scale>/curves.png``
and ``.pdf``; ``--variant NAME`` draws the ``<method>+NAME`` runs (default: the plain, official ones)."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from cuco_bench.results import load_progress

from .figures import note_figure, out_dir, read_results, report_parser, save_figure
from .paper import METHOD_NAMES, METHODS, TASK_NAMES, TASKS, variant_caption


def curve(progress, task, method, grid):
    """(mean, se, n) of the best score on ``grid`` env steps over the method's seeds (step-wise hold)."""
    sel = progress[(progress.task == task) & (progress.algo == method)]
    series = []
    for _, run in sel.groupby("run_dir"):
        run = run.sort_values("env_steps")
        x = run["env_steps"].to_numpy(dtype=float)
        y = run["best_score"].astype(float).to_numpy()
        idx = np.searchsorted(x, grid, side="right") - 1
        series.append(np.where(idx >= 0, y[np.clip(idx, 0, None)], np.nan))
    if not series:
        return None
    ys = np.array(series)
    n = np.sum(~np.isnan(ys), axis=0)
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # grid points before a run's first row are NaN
        mean = np.nanmean(ys, axis=0)
        se = np.where(n > 1, np.nanstd(ys, axis=0, ddof=1) / np.sqrt(np.maximum(n, 1)), 0.0)
    return mean, se, n


def draw_panel(ax, progress, task, methods, names, x_from_zero=True, empty="no runs"):
    """One task's panel: a mean ± standard-error band per method over the runs in ``progress``."""
    sel = progress[progress.task == task] if len(progress) else progress
    if len(sel):
        lo = 0.0 if x_from_zero else float(sel["env_steps"].min())
        grid = np.linspace(lo, float(sel["env_steps"].max()), 200)
        for m in methods:
            c = curve(sel, task, m, grid)
            if c is None:
                continue
            mean, se, n = c
            runs = sel[sel.algo == m]["run_dir"].nunique()
            k = int(n.max())  # runs with a score: a CuCo run whose design was never valid has none
            label = f"{k} seed{'s' * (k != 1)}" if k == runs else f"{k} of {runs} runs scored"
            (line,) = ax.plot(grid, mean, label=f"{names.get(m, m)} ({label})")
            ax.fill_between(grid, mean - se, mean + se, alpha=0.2, color=line.get_color())
    ax.set_title(TASK_NAMES.get(task, task))
    ax.ticklabel_format(style="sci", axis="x", scilimits=(0, 0))
    ax.set_xlabel("env steps")
    # a CuCo run's best_score is its stage's best: it starts anew, and may fall, at a stage change
    ax.set_ylabel(
        "best score (CuCo: best of its stage)" if any(m.startswith("cuco") for m in methods) else "best score"
    )
    if ax.lines:
        ax.legend(fontsize=7)
    else:
        ax.text(0.5, 0.5, empty, ha="center", va="center", transform=ax.transAxes)


def plot(progress, scale: str, out: Path, tasks=TASKS, methods=METHODS, variant="") -> list[Path]:
    """The curves of ``progress``' runs; its runs of settings other than the defaults are named at the
    foot (:func:`reports.figures.note_figure`)."""
    import matplotlib  # (the Agg backend chosen before pyplot loads, only when a figure is drawn)

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # (after the backend is chosen)

    fig, axes = plt.subplots(2, 4, figsize=(16, 7))
    for ax, task in zip(axes.ravel(), tasks):
        draw_panel(ax, progress, task, methods, METHOD_NAMES)
    fig.suptitle(f"Learning curves at scale '{scale}' (mean ± standard error over seeds)\n{variant_caption(variant)}")
    fig.tight_layout()
    note_figure(fig, progress)
    return save_figure(fig, out, "curves")


def main(argv=None) -> int:
    p = report_parser("Draw learning curves from run directories.")
    a = p.parse_args(argv)
    progress = read_results(a, load_progress)
    for path in plot(progress, a.scale, out_dir(a), variant=a.variant):
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    from cuco_bench.reports.figures import run_main

    raise SystemExit(run_main(main))
