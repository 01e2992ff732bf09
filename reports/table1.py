"""Table 1: each method's final score per task (mean ± standard error over seeds), ours beside the
paper's, from run directories only. ``python -m cuco_bench.reports.table1 --scale smoke`` (``make table1``);
``--variant corrected`` reads the ``<method>+corrected`` runs instead of the plain (official) ones."""

from __future__ import annotations

import math

import numpy as np

from cuco_bench.atomic import atomic_write_bytes
from cuco_bench.errors import UserError
from cuco_bench.registry import SUITE_PREFIX, expand_tasks, resolve_task, task_name
from cuco_bench.results import load_runs
from cuco_bench.scales import budget

from .figures import out_dir, read_results, report_parser, settings_note
from .paper import (
    METHOD_NAMES,
    METHODS,
    TABLE1,
    TASK_NAMES,
    TASKS,
    UPPER_BOUND,
    normal_variant,
    variant_caption,
    variant_label,
)


def task_label(task: str) -> str:
    """The paper's name of one of its tasks; another task's EvoGym id (``Carrier-v0``)."""
    return TASK_NAMES.get(task) or resolve_task(task).world or task


def table_tasks(text: str | None) -> list[str]:
    """The rows of the table: the paper's eight tasks by default, else ``--tasks``' names and suites
    (``suite:evogym``) as the registry spells them, each once."""
    if not text:
        return list(TASKS)
    names = list(dict.fromkeys(task_name(t) for t in expand_tasks(x for x in text.split(",") if x.strip())))
    if not names:
        raise UserError(f"--tasks {text!r} names no task; give task names or a suite (see 'cuco-bench tasks')")
    return names


def table_name(text: str | None) -> str:
    """The file stem the table is written under: ``table1`` for the paper's tasks, ``table1-<suite>`` for
    one suite, ``table1-tasks`` for another list."""
    if not text:
        return "table1"
    text = text.strip().lower()
    if text.startswith(SUITE_PREFIX) and "," not in text:
        return f"table1-{text[len(SUITE_PREFIX) :].strip()}"
    return "table1-tasks"


def two_stage_tasks(tasks=TASKS) -> list[str]:
    """The tasks whose curriculum has two stages (3x3, 5x5): CuCo's budget there is 2/3 of the others'."""
    return [t for t in tasks if len(resolve_task(t).curriculum) == 2]


def budget_note(variant="", tasks=TASKS) -> str:
    """What CuCo-NCU's budget is beside CuCo's, in the variant's runs."""
    two = ", ".join(task_label(t) for t in two_stage_tasks(tasks))
    if normal_variant(variant) == "corrected-v0":
        return (
            f"CuCo-NCU's corrected-v0 runs had CuCo's budget on every task (2000 iterations on the two-stage "
            f"tasks, {two}); the official CuCo-NCU runs 3000 iterations on every task."
        )
    return (
        f"CuCo-NCU runs the official 3000 iterations on every task, so on the two-stage tasks ({two}) it "
        "spends 1.5x CuCo's budget of env steps."
    )


def aggregate(runs, tasks=TASKS, methods=METHODS):
    """{task: {method: (mean, se, n finished, n unfinished, n finished without a valid body)}} from a
    load_runs DataFrame."""
    out = {}
    for t in tasks:
        out[t] = {}
        for m in methods:
            sel = runs[(runs.task == t) & (runs.algo == m)] if len(runs) else runs
            fin = sel[sel.status == "finished"] if len(sel) else sel
            scores = fin["final_score"].astype(float).to_numpy() if len(fin) else np.array([])
            se = scores.std(ddof=1) / math.sqrt(len(scores)) if len(scores) > 1 else (0.0 if len(scores) else math.nan)
            no_body = int(fin["no_body"].fillna(False).astype(bool).sum()) if len(fin) and "no_body" in fin else 0
            out[t][m] = (scores.mean() if len(scores) else math.nan, se, len(scores), len(sel) - len(scores), no_body)
    return out


SUP = {"1": "¹", "2": "²", "3": "³", "4": "⁴", "5": "⁵"}  # the footnote marks


def changed_cells(runs, tasks=TASKS, methods=METHODS) -> dict:
    """{(task, method): {"seed N": settings}} of the runs made with settings other than their scale's
    defaults (load_runs' ``settings``), for Table 1's ⁵ mark."""
    out: dict = {}
    if not len(runs) or "settings" not in runs:
        return out
    for _, r in runs[runs["settings"] != ""].iterrows():
        if r["task"] in tasks and r["algo"] in methods:
            out.setdefault((r["task"], r["algo"]), {})[f"seed {r['seed']}"] = r["settings"]
    return out


def _cell(mean, se, bold, star, n=2):
    if math.isnan(mean):
        return None
    spread = f"{se:.2f}" if n > 1 else "–"  # one seed: no standard error
    s = f"{'*' if star else ''}{mean:.2f} ± {spread}"
    return s, bold


def _md(s: str, bold: bool) -> str:
    s = s.replace("*", "\\*")
    return f"**{s}**" if bold else s


def _tex(s: str, bold: bool) -> str:
    s = s.replace("±", r"$\pm$").replace("*", "$^*$")
    return r"\textbf{" + s + "}" if bold else s


def kendall_tau(a: dict, b: dict) -> float:
    """Kendall's tau-b between two {method: score} dicts over their shared methods (NaN if < 2)."""
    keys = [k for k in a if k in b and not math.isnan(a[k]) and not math.isnan(b[k])]
    conc = disc = ties_a = ties_b = 0
    for i, x in enumerate(keys):
        for y in keys[i + 1 :]:
            da, db = np.sign(a[x] - a[y]), np.sign(b[x] - b[y])
            if da == 0 and db == 0:
                continue
            if da == 0:
                ties_a += 1
            elif db == 0:
                ties_b += 1
            elif da == db:
                conc += 1
            else:
                disc += 1
    denom = math.sqrt((conc + disc + ties_a) * (conc + disc + ties_b))
    return (conc - disc) / denom if denom else math.nan


def ranking(agg, tasks=TASKS) -> list[str]:
    """Markdown lines: each task's methods ordered by our mean and by the paper's, and Kendall's tau."""
    lines = [
        "",
        "Ranking per task, best first (ours vs paper; Kendall's τ between the two orders, 1 = the same):",
        "",
        "| Environment | ours | paper | τ |",
        "|---|---|---|---|",
    ]
    for t in tasks:
        ours = {m: agg[t][m][0] for m in METHODS}
        paper = {m: TABLE1[t][m][0] for m in METHODS} if t in TABLE1 else {}
        order = [METHOD_NAMES[m] for m in sorted((m for m in ours if not math.isnan(ours[m])), key=lambda m: -ours[m])]
        porder = [METHOD_NAMES[m] for m in sorted(paper, key=lambda m: -paper[m])]
        tau = kendall_tau(ours, paper)
        lines.append(
            f"| {task_label(t)} | {' > '.join(order) or '—'} | {' > '.join(porder) or 'none'} | "
            f"{'—' if math.isnan(tau) else f'{tau:+.2f}'} |"
        )
    return lines


def render(agg, scale, seeds_note, variant="", others=None, changed=None, note="", tasks=TASKS) -> tuple[str, str]:
    """Markdown and LaTeX of the table of ``variant``'s runs ("": the plain names, official); ``others``:
    {method: the other variants it has runs of} (:func:`reports.figures.select_variant`), for the gaps;
    ``changed``: :func:`changed_cells`, the cells marked ⁵ (runs of settings other than the defaults);
    ``note``: :func:`reports.figures.settings_note`, a line under the table; ``tasks``: its rows (a task
    the paper has no number for gets "none" in the paper's columns)."""
    changed = changed or {}
    label = variant_label(variant)
    md = [
        f"Table 1 at scale `{scale}`, {variant_caption(variant)} (budget per run: "
        + ", ".join(f"{task_label(t)} {budget(t, scale):,}" for t in tasks[:1])
        + f" env steps, 2/3 of that for two-stage tasks; {seeds_note}). Ours: mean ± standard error over seeds of "
        "the final score (best body and controller, 5 deterministic test episodes). Paper: ICLR 2023 Table 1, "
        "paper scale, 7 runs. Bold: the best mean in the row; *: the task's upper bound is reached.",
        "",
    ]
    head = (
        "| Environment | "
        + " | ".join(f"{METHOD_NAMES[m]} (ours, {label}) | {METHOD_NAMES[m]} (paper)" for m in METHODS)
        + " |"
    )
    md += [head, "|" + "---|" * (1 + 2 * len(METHODS))]
    tex = [
        f"% Table 1 at scale {scale}, {variant_caption(variant)}",
        r"\begin{tabular}{l" + "rr" * len(METHODS) + "}",
        r"\toprule",
        "Environment & " + " & ".join(f"{METHOD_NAMES[m]} (ours, {label}) & (paper)" for m in METHODS) + r" \\",
        r"\midrule",
    ]
    notes = set()
    for t in tasks:
        means = {m: agg[t][m][0] for m in METHODS}
        finite = [v for v in means.values() if not math.isnan(v)]
        best = max(finite) if finite else None
        pbest = max(TABLE1[t][m][0] for m in METHODS) if t in TABLE1 else None
        row_md, row_tex = [task_label(t)], [task_label(t)]
        for m in METHODS:
            mean, se, n, partial, no_body = agg[t][m]
            bound = UPPER_BOUND.get(t)
            c = _cell(mean, se, best is not None and mean == best, bound is not None and mean >= bound, n)
            if c is None:  # a gap: ¹ runs started, ² none
                marks = "1" if partial else "2"
                md_cell, tex_cell = "—", "--"
            else:  # ³ unfinished runs left out of the mean, ⁴ runs that never had a valid body
                marks = ("3" if partial else "") + ("4" if no_body else "")
                md_cell, tex_cell = _md(*c), _tex(*c)
            if (t, m) in changed:  # ⁵ runs of settings other than the scale's defaults
                marks += "5"
            notes.update(marks)
            row_md.append(md_cell + "".join(SUP[k] for k in marks))
            row_tex.append(tex_cell + "".join(f"$^{k}$" for k in marks))
            if t not in TABLE1:  # not one of the paper's eight tasks
                row_md.append("none")
                row_tex.append("none")
                continue
            pm, pse = TABLE1[t][m]
            ps = f"{'*' if t in UPPER_BOUND and pm >= UPPER_BOUND[t] else ''}{pm:.2f} ± {pse:.2f}"
            row_md.append(_md(ps, pm == pbest))
            row_tex.append(_tex(ps, pm == pbest))
        md.append("| " + " | ".join(row_md) + " |")
        tex.append(" & ".join(row_tex) + r" \\")
    tex += [r"\bottomrule", r"\end{tabular}"]
    if changed:
        tex.append(
            "% $^5$: runs with settings other than the scale's defaults: "
            + "; ".join(
                f"{t} {m} " + ", ".join(f"{k} ({v})" for k, v in sorted(seeds.items()))
                for (t, m), seeds in sorted(changed.items())
            )
        )
    md.append("")
    if "1" in notes:
        md.append("¹ runs started but not finished (a gap, not a zero).")
    if "2" in notes:
        elsewhere = [
            f"{METHOD_NAMES[m]}: {', '.join(sorted((others or {})[m]))}"
            for m in METHODS
            if (others or {}).get(m) and all(agg[t][m][2] + agg[t][m][3] == 0 for t in tasks)
        ]
        md.append(
            f"² no run of this method on this task in the results (variant {label})"
            + (f"; runs of other variants: {'; '.join(elsewhere)} (--variant NAME)." if elsewhere else ".")
        )
    if "3" in notes:
        md.append("³ the mean of the finished seeds only; more runs of this cell are started but not finished.")
    if "4" in notes:
        which = ", ".join(
            f"{task_label(t)} {METHOD_NAMES[m]} {agg[t][m][4]}/{agg[t][m][2]}"
            for t in tasks
            for m in METHODS
            if agg[t][m][4]
        )
        md.append(
            "⁴ runs in which no deterministic design was ever valid score 0 (the paper's reward for an "
            f"invalid body), not a gap: {which}."
        )
    if "5" in notes:
        which = "; ".join(
            f"{task_label(t)} {METHOD_NAMES[m]} " + ", ".join(f"{k} ({v})" for k, v in sorted(seeds.items()))
            for (t, m), seeds in sorted(
                changed.items(), key=lambda kv: (tasks.index(kv[0][0]), METHODS.index(kv[0][1]))
            )
        )
        md.append(
            f"⁵ includes runs made with settings other than the scale's defaults (--set): {which}. "
            "--defaults-only leaves them out."
        )
    if note:  # what the marks do not say: runs left out, settings that could not be checked
        md.append(note)
    if any(t not in TABLE1 for t in tasks):
        md.append(
            "Paper \"none\": the paper reports no number for "
            + ", ".join(task_label(t) for t in tasks if t not in TABLE1)
            + " (Table 1 has its eight tasks only)."
        )
    md.append("Budget: " + budget_note(variant, tasks))
    md += ranking(agg, tasks) + [""]
    md.append(
        "Upper bounds: "
        + ", ".join(f"{TASK_NAMES[t]} {b:.2f}" for t, b in UPPER_BOUND.items())
        + " (goal line − the farthest start of a body in the design space + the goal bonus; reports/paper.py)."
    )
    return "\n".join(md) + "\n", "\n".join(tex) + "\n"


def main(argv=None) -> int:
    p = report_parser("Write Table 1 from run directories.")
    p.add_argument(
        "--require-complete",
        action="store_true",
        help="exit with status 1 if any (task, method) cell has no finished run",
    )
    p.add_argument(
        "--tasks",
        default=None,
        metavar="LIST",
        help="the rows: task names or suites, comma-separated (suite:evogym: all 32 of EvoGym's tasks); "
        "default the paper's eight. Another list writes table1-<suite>.md (table1-tasks.md for a list)",
    )
    a = p.parse_args(argv)
    tasks = table_tasks(a.tasks)
    runs = read_results(a, load_runs)
    seeds = sorted(set(runs["seed"])) if len(runs) else []
    agg = aggregate(runs, tasks)
    md, tex = render(
        agg,
        a.scale,
        f"seeds {', '.join(map(str, seeds)) or 'none'}",
        a.variant,
        runs.attrs.get("variants"),
        changed_cells(runs, tasks),
        settings_note(runs, included=False),
        tasks,
    )
    out, name = out_dir(a), table_name(a.tasks)
    atomic_write_bytes(out / f"{name}.md", md.encode())
    atomic_write_bytes(out / f"{name}.tex", tex.encode())
    print(md)
    print(f"wrote {out / f'{name}.md'} and {out / f'{name}.tex'}")
    gaps = [f"{t}/{m}" for t, row in agg.items() for m, cell in row.items() if cell[2] == 0]
    if a.require_complete and gaps:
        print(
            f"table1: {len(gaps)} of {len(gaps) + sum(c[2] > 0 for r in agg.values() for c in r.values())} "
            f"cells have no finished run: {', '.join(gaps)}"
        )
        return 1
    return 0


if __name__ == "__main__":
    from cuco_bench.reports.figures import run_main

    raise SystemExit(run_main(main))
