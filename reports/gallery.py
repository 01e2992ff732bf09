"""Morphology gallery (paper Figures 4 and 16): each method's best body per task, with its final score,
from run directories only. ``python -m cuco_bench.reports.gallery --scale smoke`` (``make gallery``) writes
``published/<scale>/gallery.png`` and ``.pdf``; ``--variant NAME`` draws the ``<method>+NAME`` runs
(default: the plain, official ones)."""

from __future__ import annotations

import json
from pathlib import Path

from cuco_bench.errors import UserError
from cuco_bench.results import load_runs
from cuco_bench.sim.render import body_image

from .figures import out_dir, read_results, report_parser, save_figure
from .paper import METHOD_NAMES, METHODS, TASK_NAMES, TASKS, variant_caption


def best_runs(runs, tasks=TASKS, methods=METHODS) -> dict:
    """{(task, method): (score, body, seed)} of the finished run with the best final score among those
    that have a body (a CuCo run whose deterministic design was never valid has none, and scores 0)."""
    out = {}
    if not len(runs):
        return out
    fin = runs[runs.status == "finished"]
    for (task, algo), grp in fin.groupby(["task", "algo"]):
        if task not in tasks or algo not in methods:
            continue
        for _, run in grp.sort_values("final_score", ascending=False).iterrows():
            path = Path(run["run_dir"]) / "best_body.json"
            if path.exists():
                try:
                    body = json.loads(path.read_text())
                except (OSError, ValueError) as exc:
                    raise UserError(f"best body {str(path)!r} could not be read ({exc.__class__.__name__})") from None
                out[(task, algo)] = (float(run["final_score"]), body, int(run["seed"]))
                break
    return out


def finished_counts(runs) -> dict:
    """{(task, method): number of finished runs}, to tell an empty gallery cell's "no run" from "no body"."""
    if not len(runs):
        return {}
    fin = runs[runs.status == "finished"]
    return {key: len(grp) for key, grp in fin.groupby(["task", "algo"])}


def plot(best: dict, scale: str, out: Path, tasks=TASKS, methods=METHODS, finished=None, variant="") -> list[Path]:
    """``finished``: :func:`finished_counts`, so that a cell whose runs all lack a body says so."""
    import matplotlib  # (the Agg backend chosen before pyplot loads, only when a figure is drawn)

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # (after the backend is chosen)

    fig, axes = plt.subplots(len(tasks), len(methods), figsize=(2.1 * len(methods), 2.0 * len(tasks)))
    for i, task in enumerate(tasks):
        for j, m in enumerate(methods):
            ax = axes[i][j]
            ax.set_xticks([])
            ax.set_yticks([])
            if (task, m) in best:
                score, body, seed = best[(task, m)]
                ax.imshow(body_image(body, cell=16))
                ax.set_xlabel(f"{score:.2f} (seed {seed})", fontsize=8)
            else:
                n = (finished or {}).get((task, m), 0)
                text = f"no valid design\n({n} run{'s' if n != 1 else ''})" if n else "no run"
                ax.text(0.5, 0.5, text, ha="center", va="center", transform=ax.transAxes, fontsize=8)
            if i == 0:
                ax.set_title(METHOD_NAMES.get(m, m), fontsize=9)
            if j == 0:
                ax.set_ylabel(TASK_NAMES.get(task, task), fontsize=9)
    fig.suptitle(f"Best bodies and their final scores, scale '{scale}'\n{variant_caption(variant)}", fontsize=9)
    fig.tight_layout()
    return save_figure(fig, out, "gallery")


def main(argv=None) -> int:
    p = report_parser("Draw the morphology gallery from run directories.")
    a = p.parse_args(argv)
    runs = read_results(a, load_runs)
    for path in plot(best_runs(runs), a.scale, out_dir(a), finished=finished_counts(runs), variant=a.variant):
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    from cuco_bench.reports.figures import run_main

    raise SystemExit(run_main(main))
