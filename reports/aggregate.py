"""An aggregate view over tasks in rliable's style (Agarwal et al., 2021): the interquartile mean (IQM)
of normalised final scores, with stratified bootstrap 95 % confidence intervals over runs. With 3–7
seeds per task, a mean ± standard error per task is fragile; pooling runs across tasks is less so.

Normalisation: per task, min-max over every finished run of every method at that scale (0 = the
worst run seen, 1 = the best), so the view compares methods with each other, not with the paper.
``python -m reports.aggregate --scale smoke`` writes ``reports/out/<scale>/aggregate.png``/``.pdf``/``.md``;
``--variant NAME`` reads the ``<method>+NAME`` runs (default: the plain, official ones).
"""

from __future__ import annotations


import numpy as np

from cuco_bench.store import atomic_write_bytes, load_runs

from .figures import save_figure, out_dir, read_results, report_parser, settings_note
from .paper import METHOD_NAMES, METHODS, variant_caption, variant_label


def iqm(x: np.ndarray) -> float:
    """Mean of the middle 50 % of the values (25 % trimmed from each end)."""
    x = np.sort(np.asarray(x, dtype=float))
    n = len(x)
    lo, hi = int(np.floor(0.25 * n)), int(np.ceil(0.75 * n))
    return float(x[lo:hi].mean()) if hi > lo else float(x.mean())


def normalised_scores(runs) -> dict:
    """{method: {task: array of normalised final scores}} of the finished runs."""
    fin = runs[runs.status == "finished"]
    out: dict = {}
    for task, grp in fin.groupby("task"):
        s = grp["final_score"].astype(float)
        lo, hi = s.min(), s.max()
        for algo, g in grp.groupby("algo"):
            v = (g["final_score"].astype(float).to_numpy() - lo) / (hi - lo) if hi > lo else np.full(len(g), 0.5)
            out.setdefault(algo, {})[task] = v
    return out


def iqm_ci(per_task: dict, rng: np.random.Generator, reps: int = 2000) -> tuple[float, float, float]:
    """IQM over all runs of all tasks, and a 95 % CI by resampling runs within each task."""
    point = iqm(np.concatenate(list(per_task.values())))
    boots = []
    for _ in range(reps):
        sample = [v[rng.integers(0, len(v), len(v))] for v in per_task.values()]
        boots.append(iqm(np.concatenate(sample)))
    lo, hi = np.percentile(boots, [2.5, 97.5])
    return point, float(lo), float(hi)


def main(argv=None) -> int:
    p = report_parser("IQM of normalised scores over tasks, with bootstrap CIs.")
    p.add_argument("--seed", type=int, default=0, help="seed of the bootstrap")
    a = p.parse_args(argv)
    runs = read_results(a, load_runs)
    out = out_dir(a)
    scores = normalised_scores(runs) if len(runs) else {}
    rng = np.random.default_rng(a.seed)
    rows = [(m, *iqm_ci(scores[m], rng), sum(len(v) for v in scores[m].values()), len(scores[m]))
            for m in METHODS if m in scores]
    md = [f"Aggregate at scale `{a.scale}`, {variant_caption(a.variant)}: IQM of per-task min-max normalised final "
          "scores, 95 % stratified bootstrap CI over runs.", "", "| Method | IQM | 95 % CI | runs | tasks |", "|---|---|---|---|---|"]
    md += [f"| {METHOD_NAMES.get(m, m)} | {v:.3f} | [{lo:.3f}, {hi:.3f}] | {n} | {t} |" for m, v, lo, hi, n, t in rows]
    md += ["", settings_note(runs)] if settings_note(runs) else []  # runs of settings other than the defaults
    atomic_write_bytes(out / "aggregate.md", ("\n".join(md) + "\n").encode())
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6, 0.5 * max(len(rows), 1) + 1.2))
    for i, (m, v, lo, hi, n, t) in enumerate(rows):
        ax.barh(i, hi - lo, left=lo, height=0.6, alpha=0.4)
        ax.plot([v, v], [i - 0.3, i + 0.3], color="k")
    ax.set_yticks(range(len(rows)), [METHOD_NAMES.get(r[0], r[0]) for r in rows])
    ax.set_xlabel("IQM of normalised score (95 % CI)")
    ax.set_title(f"Aggregate over tasks, scale '{a.scale}', variant {variant_label(a.variant)}")
    fig.tight_layout()
    save_figure(fig, out, "aggregate")
    print("\n".join(md))
    print(f"wrote {out / 'aggregate.md'}, .png and .pdf")
    return 0


if __name__ == "__main__":
    from reports.figures import run_main
    raise SystemExit(run_main(main))
