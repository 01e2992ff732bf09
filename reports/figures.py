"""What the reports share: their command-line arguments and reading of the results (the runs of one
variant: ``--variant``), and writing a matplotlib figure as PNG and PDF, atomically."""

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


VARIANT_HELP = ("read the runs of this variant, the <method>+NAME folders (e.g. corrected: cuco+corrected, "
                "ga+corrected, ...); default: the plain names, the official code's behaviour (variant official)")


def report_parser(description: str):
    """The arguments every report takes: ``--scale`` (default: the project's), ``--results``, ``--out``
    and ``--variant`` (default: the plain names)."""
    import argparse

    from cuco_bench.scales import DEFAULT_SCALE
    p = argparse.ArgumentParser(description=description)
    p.add_argument("--scale", default=DEFAULT_SCALE)
    p.add_argument("--results", default="results")
    p.add_argument("--out", default=None, help="default reports/out/<scale>")
    p.add_argument("--variant", default="", metavar="NAME", help=VARIANT_HELP)
    return p


def select_variant(frame, variant, where="the results"):
    """The rows of ``frame`` (``load_runs`` or ``load_progress``) whose run is of ``variant`` ("" or
    "official": the plain names), with ``algo`` the plain method name (the full name in ``algorithm``).
    ``frame.attrs["variants"]``: {method: the other variants it has runs of}. A one-line ``ValueError``
    when ``frame`` holds runs but none of this variant (a report never draws an empty table of it)."""
    from .paper import normal_variant, split_method, variant_label
    variant = normal_variant(variant)
    if not len(frame) or "algo" not in frame:
        frame.attrs["variants"] = {}
        return frame
    parts = frame["algo"].map(split_method)
    keep = parts.map(lambda p: p[1] == variant)
    others: dict = {}
    for base, v in set(parts[~keep]):
        others.setdefault(base, set()).add(variant_label(v))
    if not keep.any():
        seen = sorted({variant_label(v) for _, v in parts})
        raise ValueError(f"no runs of variant {variant_label(variant)} under {where} (its runs are of "
                         f"variant{'s' * (len(seen) != 1)} {', '.join(seen)}: --variant NAME picks one)")
    out = frame[keep].copy()
    out["algorithm"] = out["algo"]
    out["algo"] = [p[0] for p in parts[keep]]
    out.attrs["variants"] = others
    return out


def results_root(args, make: str = "table1") -> Path:
    """``RESULTS/<scale>``, checked: a one-line ``ValueError`` for an unknown scale, and for a folder that
    is missing or holds no run (so a report never overwrites a committed one with an empty table)."""
    check_scale(args.scale)
    root = Path(args.results) / args.scale
    if not root.is_dir() or not any(root.rglob("config.json")):
        raise ValueError(f"no runs under {root}: run `make {make}` first")
    return root


def read_results(args, loader, make: str = "table1"):
    """``loader`` (``load_runs`` or ``load_progress``) over ``RESULTS/<scale>``, the runs of
    ``args.variant`` only (:func:`select_variant`: ``algo`` is then the plain method name); a
    ``ValueError`` (one line) when it holds no run, or none of that variant: see :func:`results_root`."""
    root = results_root(args, make)
    return select_variant(loader(root), getattr(args, "variant", ""), str(root))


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
