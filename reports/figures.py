"""What the reports share: their command-line arguments and reading of the results, and writing a
matplotlib figure as PNG and PDF, atomically."""

from __future__ import annotations

from pathlib import Path

from cuco_bench.scales import check_scale
from cuco_bench.store import atomic_write


def save_figure(fig, out: Path, name: str, dpi: int = 110) -> list[Path]:
    """Write ``fig`` to ``out/name.png`` and ``out/name.pdf`` (each via a temporary file), then close it."""
    import matplotlib.pyplot as plt

    # no creation date in the PDF, so regenerating a figure from the same runs gives the same bytes
    meta = {"png": None, "pdf": {"CreationDate": None}}
    paths = [atomic_write(Path(out) / f"{name}.{ext}",
                          lambda tmp, ext=ext: fig.savefig(tmp, dpi=dpi, format=ext, metadata=meta[ext]))
             for ext in ("png", "pdf")]
    plt.close(fig)
    return paths


def report_parser(description: str):
    """The arguments every report takes: ``--scale`` (default: the project's), ``--results`` and ``--out``."""
    import argparse

    from cuco_bench.scales import DEFAULT_SCALE
    p = argparse.ArgumentParser(description=description)
    p.add_argument("--scale", default=DEFAULT_SCALE)
    p.add_argument("--results", default="results")
    p.add_argument("--out", default=None, help="default reports/out/<scale>")
    return p


def results_root(args, make: str = "table1") -> Path:
    """``RESULTS/<scale>``, checked: a one-line ``ValueError`` for an unknown scale, and for a folder that
    is missing or holds no run (so a report never overwrites a committed one with an empty table)."""
    check_scale(args.scale)
    root = Path(args.results) / args.scale
    if not root.is_dir() or not any(root.rglob("config.json")):
        raise ValueError(f"no runs under {root}: run `make {make}` first")
    return root


def read_results(args, loader, make: str = "table1"):
    """``loader`` (``load_runs`` or ``load_progress``) over ``RESULTS/<scale>``; a ``ValueError`` (one
    line) when it holds no run: see :func:`results_root`."""
    return loader(results_root(args, make))


def run_main(main, argv=None) -> int:
    """``main(argv)`` as a command: a ``ValueError`` (bad input, no runs) is one line on stderr and
    exit status 2, not a traceback."""
    import sys
    spec = getattr(sys.modules.get(main.__module__), "__spec__", None)
    name = spec.name if spec is not None else main.__module__  # reports.table1, also under python -m
    try:
        return int(main(argv) or 0)
    except ValueError as exc:
        print(f"{name}: error: {exc}", file=sys.stderr)
        return 2


def out_dir(args) -> Path:
    return Path(args.out or Path("reports") / "out" / args.scale)
