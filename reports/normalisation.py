"""A fixed score normalisation per task and scale, so aggregates compare across scales and over time
(they do not move when a run is added):

    normalised = (score - random) / (paper - random)

* 0 = random search at that scale: the mean final score of the ``random-search`` runs recorded in
  :data:`RECORD` (``reports/data/random_search.json``), with the runs it averages named there;
* 1 = the best Table 1 mean of the paper (:data:`reports.paper.TABLE1`), or the task's upper bound
  (:data:`reports.paper.UPPER_BOUND`) where the paper's best reaches it (Walker: 10.46 >= 10.45).

``python -m cuco_bench.reports.normalisation --scale small --results DIR --record`` records the finished
random-search runs of ``DIR/<scale>`` as that scale's reference (run them with ``cuco-bench run --algo random-search
--task all-eight --seeds 0-2 --scale small``); ``python -m cuco_bench.reports.normalisation --scale small`` prints
the references.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cuco_bench.atomic import atomic_write_bytes
from cuco_bench.errors import UserError
from cuco_bench.results import load_runs
from cuco_bench.scales import check_scale

from .figures import report_parser
from .paper import METHOD_NAMES, TABLE1, TASK_NAMES, TASKS, UPPER_BOUND

RECORD = Path(__file__).resolve().parent / "data" / "random_search.json"
RANDOM_ALGO = "random-search"


@dataclass(frozen=True)
class Reference:
    task: str
    zero: float  # random search's mean final score at the scale
    one: float  # the paper's best Table 1 mean, or the task's upper bound where that reaches it
    zero_note: str
    one_note: str

    def normalise(self, scores):
        return (np.asarray(scores, dtype=float) - self.zero) / (self.one - self.zero)


def paper_best(task: str) -> tuple[float, str]:
    """The score that normalises to 1, and where it comes from."""
    method, (mean, _) = max(TABLE1[task].items(), key=lambda kv: kv[1][0])
    bound = UPPER_BOUND.get(task)
    if bound is not None and mean >= bound:
        return float(bound), f"upper bound {bound:.2f} (Table 1's best, {METHOD_NAMES[method]} {mean:.2f}, reaches it)"
    return float(mean), f"Table 1's best mean ({METHOD_NAMES[method]} {mean:.2f})"


def read_record(path=None) -> dict:
    """{scale: {task: {"mean": m, "runs": {seed: final score}}}} as recorded (in ``path``, default :data:`RECORD`)."""
    path = Path(RECORD if path is None else path)
    if not path.exists():
        return {}
    return json.loads(path.read_text())["scales"]


def references(scale: str, tasks, path=None) -> dict:
    """{task: :class:`Reference`} at ``scale``; a one-line ``UserError`` for a task that has none."""
    rec = read_record(path).get(scale, {})
    missing = [t for t in tasks if t not in rec or t not in TABLE1]
    if missing:
        raise UserError(
            f"no fixed normalisation at scale {scale!r} for {', '.join(missing)}: "
            f"{'not a Table 1 task; ' if any(t not in TABLE1 for t in missing) else ''}"
            f"run 'cuco-bench run --algo {RANDOM_ALGO} --task {','.join(missing)} --seeds 0-2 --scale "
            f"{scale}', then 'python -m cuco_bench.reports.normalisation --scale {scale} --results RESULTS --record'"
        )
    out = {}
    for t in tasks:
        r = rec[t]
        one, one_note = paper_best(t)
        seeds = sorted(int(s) for s in r["runs"])
        out[t] = Reference(
            t,
            float(r["mean"]),
            one,
            f"random search at {scale}: mean of {len(seeds)} run(s) (seeds {','.join(map(str, seeds))})",
            one_note,
        )
        if not out[t].one > out[t].zero:
            raise UserError(
                f"{t}: random search's {out[t].zero:.3f} at {scale} is not below the paper's "
                f"{one:.3f}, so it cannot be 0 of a scale whose 1 is the paper's"
            )
    return out


def reference_table(refs: dict) -> list[str]:
    """Markdown lines naming each task's 0 and 1."""
    lines = ["| Task | 0 = random search | 1 = paper | from |", "|---|---|---|---|"]
    for t, r in refs.items():
        lines.append(f"| {TASK_NAMES.get(t, t)} | {r.zero:.4f} | {r.one:.2f} | {r.zero_note}; {r.one_note} |")
    return lines


def record(results, scale: str, path=None) -> dict:
    """Record the finished random-search runs under ``results/<scale>`` as ``scale``'s references."""
    root = Path(results) / scale
    runs = load_runs(root) if root.is_dir() else None
    if runs is None or not len(runs):
        raise UserError(f"no runs under {str(root)!r}")
    fin = runs[(runs.algo == RANDOM_ALGO) & (runs.status == "finished") & (runs.scale == scale)]
    if not len(fin):
        raise UserError(f"no finished {RANDOM_ALGO} run under {str(root)!r}")
    data = {"scales": read_record(path)}
    data["scales"][scale] = {
        t: {
            "mean": float(g.final_score.astype(float).mean()),
            "runs": {str(int(s)): float(v) for s, v in zip(g.seed, g.final_score.astype(float))},
        }
        for t, g in sorted(fin.groupby("task"), key=lambda kv: TASKS.index(kv[0]) if kv[0] in TASKS else 99)
    }
    data["note"] = (
        "0 of reports/normalisation.py's fixed normalisation: the mean final score of random search "
        "(cuco-bench run --algo random-search) per task at each scale, recorded by python -m "
        "reports.normalisation --scale SCALE --results RESULTS --record"
    )
    atomic_write_bytes(
        Path(RECORD if path is None else path), (json.dumps(data, indent=1, sort_keys=False) + "\n").encode()
    )
    return data["scales"][scale]


def main(argv=None) -> int:
    p = report_parser("Record (--results) or print the fixed normalisation's references of a scale.")
    p.add_argument("--record", action="store_true", help="record the random-search runs of --results/<scale>")
    a = p.parse_args(argv)

    check_scale(a.scale)  # an unknown scale: one line, not an empty table
    if a.record:
        rec = record(a.results, a.scale)
        print(
            f"recorded {sum(len(r['runs']) for r in rec.values())} random-search run(s) of {len(rec)} task(s) "
            f"at {a.scale} in {RECORD}"
        )
    refs = references(a.scale, [t for t in TASKS if t in read_record().get(a.scale, {})])
    print("\n".join(reference_table(refs)))
    return 0


if __name__ == "__main__":
    from cuco_bench.reports.figures import run_main

    raise SystemExit(run_main(main))
