"""An aggregate view over tasks as rliable computes it (Agarwal et al., 2021, "Deep RL at the edge of the
statistical precipice"): the interquartile mean (IQM) of normalised final scores with stratified
bootstrap 95 % confidence intervals over runs, performance profiles (the fraction of runs scoring above
each threshold), and the probability of improvement between methods. With 3–7 seeds per task a mean ±
standard error per task is fragile; pooling runs across tasks is less so.

Normalisation: fixed per task and scale (:mod:`reports.normalisation`): 0 = random search at that
scale, 1 = the paper's best Table 1 mean (or the task's upper bound where that reaches it); the report
prints both for every task. Adding a run never moves another run's normalised score.

The rliable library itself is not a dependency: its last release (1.2.0) needs ``arch < 8``, and arch
7.2 fails to import under pandas 3 (``deprecate_kwarg() missing ... 'new_arg_name'``), which the
project's ``pandas>=2.0`` installs; it would also bring 8 packages (statsmodels, seaborn, arch, ...;
79 MiB). The functions here follow rliable's published formulas (``metrics.aggregate_iqm``,
``metrics.probability_of_improvement``, ``library.run_score_deviation``, the percentile interval of
``library.StratifiedBootstrap``), and tests/test_aggregate.py checks them against numbers rliable 1.2.0
computed on a fixed score matrix.

``python -m cuco_bench.reports.aggregate --scale small`` writes ``published/<scale>/aggregate.png``/``.pdf``/``.md``;
``--variant NAME`` reads the ``<method>+NAME`` runs (default: the plain, official ones).
"""

from __future__ import annotations

import numpy as np
from scipy.stats import trim_mean

from cuco_bench.atomic import atomic_write_bytes
from cuco_bench.errors import UserError
from cuco_bench.results import load_runs

from .figures import out_dir, read_results, report_parser, save_figure, settings_note
from .normalisation import reference_table, references
from .paper import METHOD_NAMES, METHODS, TASKS, variant_caption, variant_label

REPS = 50000  # bootstrap replications of the IQM's interval (rliable's get_interval_estimates)
PROFILE_REPS = 2000  # ... of the profiles' and the probabilities' (rliable's create_performance_profile)
TAUS = np.linspace(-0.25, 1.25, 61)  # the thresholds of the performance profiles (normalised score)


def task_order(task) -> tuple:
    return (TASKS.index(task) if task in TASKS else len(TASKS), task)


def iqm(x) -> float:
    """Mean of the middle 50 % of the values: ``scipy.stats.trim_mean(x, 0.25)`` over all of them, as
    rliable's ``aggregate_iqm`` (25 % trimmed from each end, rounded down)."""
    return float(trim_mean(np.asarray(x, dtype=float).ravel(), 0.25))


def normalised_scores(runs, refs=None, scale=None) -> dict:
    """{method: {task: array of normalised final scores}} of the finished runs, normalised by ``refs``
    ({task: Reference}; default: :func:`reports.normalisation.references` at ``scale``, or the runs' own)."""
    fin = runs[runs.status == "finished"]
    if refs is None:
        scales = sorted(set(fin["scale"])) if scale is None else [scale]
        if len(scales) > 1:
            raise UserError(f"runs of several scales ({', '.join(scales)}): aggregate one at a time")
        refs = references(scales[0], sorted(set(fin["task"]))) if scales else {}
    out: dict = {}
    for task, grp in fin.groupby("task"):
        for algo, g in grp.groupby("algo"):
            out.setdefault(algo, {})[task] = refs[task].normalise(g["final_score"].astype(float).to_numpy())
    return out


def stratified_samples(per_task: dict, rng: np.random.Generator, reps: int) -> np.ndarray:
    """``reps`` stratified bootstrap samples, [reps, runs of all tasks]: each task's runs resampled with
    replacement among themselves (rliable's ``StratifiedBootstrap``, runs only, not tasks)."""
    parts = [np.asarray(v, dtype=float)[rng.integers(0, len(v), (reps, len(v)))] for v in per_task.values()]
    return np.concatenate(parts, axis=1)


def percentile_interval(samples: np.ndarray, size: float = 0.95) -> tuple:
    """The percentile interval of bootstrap statistics (along axis 0), as arch's ``conf_int('percentile')``."""
    tail = 100 * (1 - size) / 2
    return np.percentile(samples, tail, axis=0), np.percentile(samples, 100 - tail, axis=0)


def iqm_ci(per_task: dict, rng: np.random.Generator, reps: int = REPS) -> tuple[float, float, float]:
    """IQM over all runs of all tasks, and its 95 % stratified bootstrap interval."""
    point = iqm(np.concatenate([np.asarray(v, dtype=float) for v in per_task.values()]))
    samples = np.sort(stratified_samples(per_task, rng, reps), axis=1)
    cut = int(0.25 * samples.shape[1])  # trim_mean's cut, row by row
    boots = samples[:, cut : samples.shape[1] - cut].mean(axis=1)
    lo, hi = percentile_interval(boots)
    return point, float(lo), float(hi)


def score_distribution(scores, taus=TAUS) -> np.ndarray:
    """The performance profile: the fraction of runs (of all tasks) scoring above each tau (rliable's
    ``run_score_deviation``); ``scores`` [..., runs] gives [..., len(taus)]."""
    s = np.asarray(scores, dtype=float)
    return (s[..., :, None] > np.asarray(taus)).mean(axis=-2)


def performance_profile(per_task: dict, rng: np.random.Generator, taus=TAUS, reps: int = PROFILE_REPS):
    """(profile, lower, upper) over ``taus``: the score distribution and its 95 % stratified interval."""
    point = score_distribution(np.concatenate([np.asarray(v, dtype=float) for v in per_task.values()]), taus)
    lo, hi = percentile_interval(score_distribution(stratified_samples(per_task, rng, reps), taus))
    return point, lo, hi


def improvement_matrix(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """P(X > Y) + P(X = Y) / 2 of the runs of one task (the Mann-Whitney U statistic over nx * ny), for
    samples [..., nx] and [..., ny]."""
    gt = (x[..., :, None] > y[..., None, :]).mean(axis=(-2, -1))
    eq = (x[..., :, None] == y[..., None, :]).mean(axis=(-2, -1))
    return gt + 0.5 * eq


def probability_of_improvement(
    x: dict, y: dict, rng: np.random.Generator | None = None, reps: int = PROFILE_REPS
) -> tuple[float, float, float]:
    """P(X > Y) averaged over the tasks both have (rliable's ``probability_of_improvement``), and its
    95 % stratified bootstrap interval (each method's runs resampled within each task); without ``rng``
    the interval is (nan, nan)."""
    tasks = [t for t in x if t in y]
    if not tasks:
        return float("nan"), float("nan"), float("nan")
    point = float(np.mean([improvement_matrix(np.asarray(x[t], float), np.asarray(y[t], float)) for t in tasks]))
    if rng is None:
        return point, float("nan"), float("nan")
    boots = np.zeros(reps)
    for t in tasks:  # the same order as rliable's bootstrap: X's tasks, then Y's
        xs = np.asarray(x[t], float)[rng.integers(0, len(x[t]), (reps, len(x[t])))]
        ys = np.asarray(y[t], float)[rng.integers(0, len(y[t]), (reps, len(y[t])))]
        boots += improvement_matrix(xs, ys) / len(tasks)
    lo, hi = percentile_interval(boots)
    return point, float(lo), float(hi)


def main(argv=None) -> int:
    p = report_parser(
        "IQM of normalised scores over tasks, with bootstrap CIs, performance profiles and "
        "probabilities of improvement."
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the bootstrap")
    p.add_argument("--reps", type=int, default=REPS, help=f"bootstrap replications of the IQM (default {REPS})")
    a = p.parse_args(argv)
    runs = read_results(a, load_runs)
    out = out_dir(a)
    fin = runs[runs.status == "finished"] if len(runs) else runs
    refs = references(a.scale, sorted(set(fin["task"]), key=task_order)) if len(fin) else {}
    scores = normalised_scores(runs, refs) if len(runs) else {}
    rng = np.random.default_rng(a.seed)
    methods = [m for m in METHODS if m in scores]
    rows = [
        (m, *iqm_ci(scores[m], rng, a.reps), sum(len(v) for v in scores[m].values()), len(scores[m])) for m in methods
    ]
    profiles = {m: performance_profile(scores[m], rng) for m in methods}
    pairs = [(m, o, *probability_of_improvement(scores[m], scores[o], rng)) for m in methods for o in methods if o != m]
    name = lambda m: METHOD_NAMES.get(m, m)  # noqa: E731
    md = [
        f"Aggregate at scale `{a.scale}`, {variant_caption(a.variant)}: IQM of normalised final scores over "
        f"runs of all tasks, 95 % stratified bootstrap CI over runs ({a.reps} replications; rliable's "
        "formulas). Normalised per task: 0 = random search at this scale, 1 = the paper's best Table 1 mean "
        "(or the task's upper bound where that reaches it), fixed, so adding a run moves no other.",
        "",
        "| Method | IQM | 95 % CI | runs | tasks |",
        "|---|---|---|---|---|",
    ]
    md += [f"| {name(m)} | {v:.3f} | [{lo:.3f}, {hi:.3f}] | {n} | {t} |" for m, v, lo, hi, n, t in rows]
    md += [
        "",
        f"Probability of improvement P(row > column), averaged over tasks, 95 % CI ({PROFILE_REPS} replications):",
        "",
        "| P(X > Y) | " + " | ".join(name(m) for m in methods) + " |",
        "|---|" + "---|" * len(methods),
    ]
    cell = {(m, o): (v, lo, hi) for m, o, v, lo, hi in pairs}
    md += [
        f"| {name(m)} | "
        + " | ".join("–" if o == m else "{:.2f} [{:.2f}, {:.2f}]".format(*cell[m, o]) for o in methods)
        + " |"
        for m in methods
    ]
    md += [
        "",
        "The normalisation's references (reports/normalisation.py, reports/data/random_search.json):",
        "",
        *reference_table(refs),
    ]
    md += ["", settings_note(runs)] if settings_note(runs) else []  # runs of settings other than the defaults
    atomic_write_bytes(out / "aggregate.md", ("\n".join(md) + "\n").encode())
    import matplotlib  # (the Agg backend chosen before pyplot loads, only when a figure is drawn)

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # (after the backend is chosen)

    fig, (ax, pax) = plt.subplots(1, 2, figsize=(11, 0.5 * max(len(rows), 4) + 1.6))
    for i, (_m, v, lo, hi, _n, _t) in enumerate(rows):
        ax.barh(i, hi - lo, left=lo, height=0.6, alpha=0.4, color=f"C{i}")
        ax.plot([v, v], [i - 0.3, i + 0.3], color="k")
    ax.set_yticks(range(len(rows)), [name(r[0]) for r in rows])
    ax.axvline(0, color="grey", lw=0.6, ls=":")
    ax.set_xlabel("IQM of normalised score (95 % CI)\n0 = random search at this scale, 1 = paper's best")
    ax.set_title(f"Aggregate over tasks, scale '{a.scale}', variant {variant_label(a.variant)}", fontsize=9)
    for i, m in enumerate(methods):
        prof, lo, hi = profiles[m]
        pax.plot(TAUS, prof, color=f"C{i}", label=name(m))
        pax.fill_between(TAUS, lo, hi, color=f"C{i}", alpha=0.2)
    pax.set_xlabel("normalised score τ")
    pax.set_ylabel("fraction of runs with score > τ")
    pax.set_title("Performance profiles (95 % CI)", fontsize=9)
    pax.legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, out, "aggregate")
    print("\n".join(md))
    print(f"wrote {out / 'aggregate.md'}, .png and .pdf")
    return 0


if __name__ == "__main__":
    from cuco_bench.reports.figures import run_main

    raise SystemExit(run_main(main))
