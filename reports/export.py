"""Copy the runs' light files (config, progress log, summary, best body; not the checkpoints or the
controllers) to ``published/<scale>/runs/``, so committed reports keep the data they were drawn
from, and every report can be redrawn from it (``python -m cuco_bench.reports.table1 --scale small --results
published/small/runs`` reads it like a results directory). ``make publish SCALE=small``.
``--variant NAME`` copies the runs of the ``<method>+NAME`` folders (default: the plain names', the
official code's); they keep their folder names.
"""

from __future__ import annotations

import argparse
import shutil
from pathlib import Path

from cuco_bench.errors import UserError
from cuco_bench.scales import DEFAULT_SCALE

from .figures import VARIANT_HELP, results_root
from .paper import normal_variant, split_method, variant_label

LIGHT_FILES = ("config.json", "progress.csv", "summary.json", "best_body.json")


def export(results: Path, scale: str, out: Path, variant="") -> int:
    """Copy the light files of every run of ``variant`` ("" or "official": the plain names) under
    ``results/<scale>`` to ``out/<scale>/...``, replacing what was there: the published runs are the
    ones the reports beside them were drawn from, so a run renamed or of another variant does not stay
    behind. Returns the runs copied."""
    root = Path(results) / scale
    dest_root = Path(out) / scale
    new = dest_root.with_name(f".{scale}.new")
    shutil.rmtree(new, ignore_errors=True)
    n = 0
    for cfg in sorted(root.glob("*/*/seed-*/config.json")):
        run = cfg.parent
        if split_method(run.parent.name)[1] != normal_variant(variant):
            continue
        dest = new / run.relative_to(root)
        dest.mkdir(parents=True, exist_ok=True)
        for name in LIGHT_FILES:
            if (run / name).exists():
                shutil.copy2(run / name, dest / name)
        n += 1
    if n:  # swap the new copy in whole; with no runs, leave what was published
        old = dest_root.with_name(f".{scale}.old")
        shutil.rmtree(old, ignore_errors=True)
        if dest_root.exists():
            dest_root.rename(old)
        new.rename(dest_root)
        shutil.rmtree(old, ignore_errors=True)
    else:
        shutil.rmtree(new, ignore_errors=True)
    return n


def main(argv=None) -> int:
    p = argparse.ArgumentParser(
        description="Copy the runs' configs, progress logs, summaries and best bodies next to the reports."
    )
    p.add_argument("--scale", default=DEFAULT_SCALE)
    p.add_argument("--results", default="results")
    p.add_argument("--out", default=None, help="default published/<scale>/runs")

    p.add_argument("--variant", default="", metavar="NAME", help=VARIANT_HELP)
    a = p.parse_args(argv)

    results_root(a)  # an unknown scale, or no runs: one line, nothing written
    out = Path(a.out or Path("published") / a.scale / "runs")
    n = export(Path(a.results), a.scale, out, a.variant)

    if not n:
        raise UserError(f"no runs of variant {variant_label(a.variant)} under {Path(a.results) / a.scale}")
    print(f"copied {n} runs' summaries (variant {variant_label(a.variant)}) to {out / a.scale}")
    return 0


if __name__ == "__main__":
    from cuco_bench.reports.figures import run_main

    raise SystemExit(run_main(main))
