"""Wall time per CuCo iteration at each curriculum stage, split into rollout and PPO update, from the
progress logs of CuCo-family runs. ``python -m cuco_bench.reports.stage_times --scale small`` writes
``published/<scale>/cuco_stage_times.md``; ``--variant NAME`` reads the ``<method>+NAME`` runs (default:
the plain, official ones).

A run logs its stage's cumulative rollout and update seconds after every iteration; they start from 0
at every stage (and after a resume), so one iteration's share is the difference to the row before
within the same stage, or the value itself where the counter restarted.
"""

from __future__ import annotations

import numpy as np

from cuco_bench.results import load_progress

from .figures import out_dir, publish_md, read_results, report_parser
from .paper import variant_caption


def per_iteration(progress):
    """Rows of CuCo-family runs with the seconds of that one iteration: ``rollout_it``, ``update_it``."""
    if not len(progress) or "rollout_s" not in progress:
        return progress.iloc[0:0]
    rows = progress[progress["rollout_s"].notna()].sort_values(["run_dir", "env_steps"]).copy()
    for col in ("rollout_s", "update_s"):
        prev = rows.groupby(["run_dir", "stage"])[col].shift(1)
        diff = rows[col] - prev
        rows[col.replace("_s", "_it")] = np.where(prev.isna() | (diff < 0), rows[col], diff)
    return rows


def table(progress) -> str:
    rows = per_iteration(progress)
    out = [
        "| task | method | stage | grid | iterations | s / iteration | rollout | update |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for (task, algo, stage), g in rows.groupby(["task", "algo", "stage"]):
        size = int(g["size"].iloc[0])
        tot = g["rollout_it"] + g["update_it"]
        out.append(
            f"| {task} | {algo} | {int(stage)} | {size}×{size} | {len(g)} | {tot.mean():.1f} | "
            f"{g['rollout_it'].mean():.1f} | {g['update_it'].mean():.1f} |"
        )
    if len(out) == 2:
        out.append("| (no CuCo runs) | | | | | | | |")
    return "\n".join(out) + "\n"


def main(argv=None) -> int:
    p = report_parser("Wall time per CuCo iteration per stage, rollout vs update.")
    a = p.parse_args(argv)
    progress = read_results(a, load_progress)
    md = (
        f"# CuCo: seconds per iteration per stage, scale '{a.scale}' (mean over the runs' iterations)\n\n"
        f"{variant_caption(a.variant)}\n\n" + table(progress)
    )
    publish_md(out_dir(a) / "cuco_stage_times.md", md)
    return 0


if __name__ == "__main__":
    from cuco_bench.reports.figures import run_main

    raise SystemExit(run_main(main))
