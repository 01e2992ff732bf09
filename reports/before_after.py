"""A change of algorithms, before and after: each changed method's final score per task at one scale,
the runs of one variant (before) beside another's (after), with the paper's Table 1 where it has the
method. Made for issue 26's reruns of the small table (BO, CuCo-NCU and CuCo-NAT changed to the
official algorithms; their earlier runs are the ``corrected-v0`` variant):

    python -m cuco_bench.reports.before_after --scale small --results campaign

writes ``published/<scale>/before_after.md``. ``--before``/``--after`` name the variants (default
corrected-v0 -> corrected), ``--methods`` the methods (default bo, cuco-ncu, cuco-nat).
"""

from __future__ import annotations

import math

from cuco_bench.errors import UserError
from cuco_bench.results import load_runs

from .figures import out_dir, publish_md, report_parser, results_root, select_variant
from .paper import ALGORITHM_NAMES, TABLE1, TASK_NAMES, TASKS, variant_label, variant_note
from .table1 import aggregate

DEFAULT_METHODS = ["bo", "cuco-ncu", "cuco-nat"]


def _cell(mean, se, n, unfinished) -> str:
    if math.isnan(mean):
        return f"— ({unfinished} running)" if unfinished else "—"
    spread = f" ± {se:.2f}" if n > 1 else ""
    more = f", {unfinished} unfinished" if unfinished else ""
    return f"{mean:.2f}{spread} (n={n}{more})"


def compare(before, after, methods, tasks=TASKS) -> list[dict]:
    """One row per (task, method) that either variant has a run of: both cells of
    :func:`cuco_bench.reports.table1.aggregate` and the change of the means (after − before)."""
    a, b = aggregate(after, tasks, methods), aggregate(before, tasks, methods)
    rows = []
    for t in tasks:
        for m in methods:
            (mb, sb, nb, ub, _), (ma, sa, na, ua, _) = b[t][m], a[t][m]
            if nb + ub + na + ua == 0:
                continue
            change = ma - mb if nb and na else math.nan
            rows.append(
                {
                    "task": t,
                    "method": m,
                    "before": (mb, sb, nb, ub),
                    "after": (ma, sa, na, ua),
                    "change": change,
                    "paper": TABLE1.get(t, {}).get(m),
                }
            )
    return rows


def render(rows, scale, before, after) -> str:
    bl, al = variant_label(before), variant_label(after)
    md = [
        f"# Before and after at scale `{scale}`: {bl} → {al}",
        "",
        f"Final score (best body and controller, deterministic test episodes): mean ± standard error over the "
        f"finished seeds. Before: {variant_note(before)}. After: {variant_note(after)}. Paper: ICLR 2023 "
        "Table 1 at paper scale (CuCo-NAT is not in it).",
        "",
        f"| task | method | before ({bl}) | after ({al}) | change | paper |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows:
        paper = f"{r['paper'][0]:.2f} ± {r['paper'][1]:.2f}" if r["paper"] else "—"
        change = "—" if math.isnan(r["change"]) else f"{r['change']:+.2f}"
        md.append(
            f"| {TASK_NAMES.get(r['task'], r['task'])} | {ALGORITHM_NAMES.get(r['method'], r['method'])} | "
            f"{_cell(*r['before'])} | {_cell(*r['after'])} | {change} | {paper} |"
        )
    if not rows:
        md.append("| — | — | no runs of these methods | | | |")
    return "\n".join(md) + "\n"


def main(argv=None) -> int:
    p = report_parser("Each changed method's final scores, one variant's runs (before) beside another's (after).")
    p.add_argument("--before", default="corrected-v0", metavar="VARIANT", help="default: corrected-v0")
    p.add_argument("--after", default="corrected", metavar="VARIANT", help="default: corrected")
    p.add_argument(
        "--methods", default=",".join(DEFAULT_METHODS), help=f"comma-separated (default {','.join(DEFAULT_METHODS)})"
    )
    a = p.parse_args(argv)
    methods = [m.strip() for m in a.methods.split(",") if m.strip()]
    unknown = [m for m in methods if m not in ALGORITHM_NAMES]
    if unknown or not methods:
        raise UserError(
            f"--methods {a.methods!r}: unknown {', '.join(unknown) or '(none given)'}; valid: "
            f"{', '.join(ALGORITHM_NAMES)}"
        )
    root = results_root(a)
    runs = load_runs(root)
    before, after = (select_variant(runs.copy(), v, str(root)) for v in (a.before, a.after))
    md = render(compare(before, after, methods), a.scale, a.before, a.after)
    publish_md(out_dir(a) / "before_after.md", md)
    return 0


if __name__ == "__main__":
    from cuco_bench.reports.figures import run_main

    raise SystemExit(run_main(main))
