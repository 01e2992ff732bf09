"""The ablation figures, from the variants' run directories (``make ablations`` runs them):

- ``ablation_curriculum_attention``: CuCo vs CuCo-NCU and CuCo-NAT (paper Figure 5);
- ``ablation_inheritance``: CuCo vs CuCo-NIM, -NID, -NIC, -NIDC, from the second stage on (Figure 6);
- ``ablation_nca_cppn``: CuCo (NCA) vs CuCo-CPPN (Figure 18).

Each panel: a task's best evaluation score vs env steps, mean ± standard error over seeds.
``python -m cuco_bench.reports.ablations --scale smoke`` writes them under ``published/<scale>/``; ``--variant NAME``
draws the ``<method>+NAME`` runs (default: the plain, official ones).
"""

from __future__ import annotations

from pathlib import Path

from cuco_bench.results import load_progress

from .curves import draw_panel
from .figures import note_figure, out_dir, read_results, report_parser, save_figure
from .paper import ALGORITHM_NAMES, variant_caption

ABLATION_TASKS = ["walker", "pusher"]
NAMES = {
    m: ALGORITHM_NAMES[m]
    for m in ("cuco", "cuco-ncu", "cuco-nat", "cuco-nim", "cuco-nid", "cuco-nic", "cuco-nidc", "cuco-cppn")
}
# figure name -> (title, methods, first stage drawn)
FIGURES = {
    "ablation_curriculum_attention": ("Curriculum and attention (paper Fig. 5)", ["cuco", "cuco-ncu", "cuco-nat"], 1),
    "ablation_inheritance": (
        "Inheritance, from the second stage (paper Fig. 6)",
        ["cuco", "cuco-nim", "cuco-nid", "cuco-nic", "cuco-nidc"],
        2,
    ),
    "ablation_nca_cppn": ("NCA vs CPPN design policy (paper Fig. 18)", ["cuco", "cuco-cppn"], 1),
}
ABLATION_METHODS = sorted({m for _, methods, _ in FIGURES.values() for m in methods} - {"cuco", "cuco-ncu"})


def from_stage(progress, stage: int):
    """The progress rows from curriculum stage ``stage`` on (one-stage runs such as CuCo-NCU: all rows)."""
    if stage <= 1 or not len(progress) or "stage" not in progress:
        return progress
    staged = progress["stage"].fillna(1)
    last = progress.groupby("run_dir")["stage"].transform("max").fillna(1)
    return progress[(staged >= stage) | (last < stage)]


def plot(progress, scale: str, out: Path, name: str, tasks=ABLATION_TASKS, variant="") -> list[Path]:
    import matplotlib  # (the Agg backend chosen before pyplot loads, only when a figure is drawn)

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # (after the backend is chosen)

    title, methods, stage = FIGURES[name]
    rows = from_stage(progress, stage)
    fig, axes = plt.subplots(1, len(tasks), figsize=(5 * len(tasks), 3.8), squeeze=False)
    for ax, task in zip(axes[0], tasks):
        draw_panel(ax, rows, task, methods, NAMES, x_from_zero=stage <= 1, empty="no runs (make ablations)")
    fig.suptitle(f"{title}, scale '{scale}', mean ± standard error over seeds\n{variant_caption(variant)}")
    fig.tight_layout()
    note_figure(fig, progress)
    return save_figure(fig, out, name)


def main(argv=None) -> int:
    p = report_parser("Draw the ablation figures (paper Figures 5, 6, 18) from run directories.")
    a = p.parse_args(argv)
    progress = read_results(a, load_progress, make="ablations")
    for name in FIGURES:
        for path in plot(progress, a.scale, out_dir(a), name, variant=a.variant):
            print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    from cuco_bench.reports.figures import run_main

    raise SystemExit(run_main(main))
