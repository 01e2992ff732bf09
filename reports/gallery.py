"""Morphology gallery (paper Figures 4 and 16): each method's best body per task, with its final score,
from run directories only. ``python -m reports.gallery --scale smoke`` (``make gallery``) writes
``reports/out/<scale>/gallery.png`` and ``.pdf``."""

from __future__ import annotations

import json
from pathlib import Path

from cuco_bench.store import load_runs

from .figures import save_figure, out_dir, read_results, report_parser
from .paper import METHOD_NAMES, METHODS, TASK_NAMES, TASKS


def best_runs(runs, tasks=TASKS, methods=METHODS) -> dict:
    """{(task, method): (score, body, seed)} of the finished run with the best final score."""
    out = {}
    if not len(runs):
        return out
    fin = runs[runs.status == "finished"]
    for (task, algo), grp in fin.groupby(["task", "algo"]):
        if task not in tasks or algo not in methods:
            continue
        top = grp.sort_values("final_score", ascending=False).iloc[0]
        path = Path(top["run_dir"]) / "best_body.json"
        if path.exists():
            try:
                body = json.loads(path.read_text())
            except (OSError, ValueError) as exc:
                raise ValueError(f"best body {str(path)!r} could not be read ({exc.__class__.__name__})") from None
            out[(task, algo)] = (float(top["final_score"]), body, int(top["seed"]))
    return out


def plot(best: dict, scale: str, out: Path, tasks=TASKS, methods=METHODS) -> list[Path]:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from cuco_bench.sim.render import body_image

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
                ax.text(0.5, 0.5, "no run", ha="center", va="center", transform=ax.transAxes, fontsize=8)
            if i == 0:
                ax.set_title(METHOD_NAMES.get(m, m), fontsize=9)
            if j == 0:
                ax.set_ylabel(TASK_NAMES.get(task, task), fontsize=9)
    fig.suptitle(f"Best bodies and their final scores, scale '{scale}'")
    fig.tight_layout()
    return save_figure(fig, out, "gallery")


def main(argv=None) -> int:
    p = report_parser("Draw the morphology gallery from run directories.")
    a = p.parse_args(argv)
    runs = read_results(a, load_runs)
    for path in plot(best_runs(runs), a.scale, out_dir(a)):
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    from reports.figures import run_main
    raise SystemExit(run_main(main))
