"""Copy the runs' light files (config, progress log, summary, best body; not the checkpoints or the
controllers) to ``reports/out/<scale>/runs/``, so committed reports keep the data they were drawn
from, and every report can be redrawn from it (``python -m reports.table1 --scale small --results
reports/out/small/runs`` reads it like a results directory). ``make publish SCALE=small``.
"""

from __future__ import annotations

import argparse
import shutil
from pathlib import Path

from cuco_bench.scales import DEFAULT_SCALE

LIGHT_FILES = ("config.json", "progress.csv", "summary.json", "best_body.json")


def export(results: Path, scale: str, out: Path) -> int:
    """Copy every run's light files under ``results/<scale>`` to ``out/<scale>/...``; returns the runs copied."""
    root = Path(results) / scale
    n = 0
    for cfg in sorted(root.glob("*/*/seed-*/config.json")):
        run = cfg.parent
        dest = Path(out) / scale / run.relative_to(root)
        dest.mkdir(parents=True, exist_ok=True)
        for name in LIGHT_FILES:
            if (run / name).exists():
                shutil.copy2(run / name, dest / name)
        n += 1
    return n


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description="Copy the runs' configs, progress logs, summaries and best bodies "
                                            "next to the reports.")
    p.add_argument("--scale", default=DEFAULT_SCALE)
    p.add_argument("--results", default="results")
    p.add_argument("--out", default=None, help="default reports/out/<scale>/runs")
    a = p.parse_args(argv)
    from .figures import results_root
    results_root(a)  # an unknown scale, or no runs: one line, nothing written
    out = Path(a.out or Path("reports") / "out" / a.scale / "runs")
    n = export(Path(a.results), a.scale, out)
    print(f"copied {n} runs' summaries to {out / a.scale}")
    return 0


if __name__ == "__main__":
    from reports.figures import run_main
    raise SystemExit(run_main(main))
