"""What the reports share: their command-line arguments and reading of the results (the runs of one
variant: ``--variant``), and writing a matplotlib figure as PNG and PDF, atomically."""

from __future__ import annotations

import argparse
import sys
import textwrap
from pathlib import Path

from cuco_bench.atomic import atomic_write, atomic_write_bytes
from cuco_bench.errors import UserError
from cuco_bench.scales import DEFAULT_SCALE, check_scale

from .paper import TASK_NAMES, method_label, normal_variant, split_method, variant_label


def save_figure(fig, out: Path, name: str, dpi: int = 110) -> list[Path]:
    """Write ``fig`` to ``out/name.png`` and ``out/name.pdf`` (each via a temporary file), then close it."""
    import matplotlib.pyplot as plt  # (import cost: the text reports import this module too)

    # no creation date in the PDF, so regenerating a figure from the same runs gives the same bytes
    meta = {"png": None, "pdf": {"CreationDate": None}}
    paths = [
        atomic_write(
            Path(out) / f"{name}.{ext}", lambda tmp, ext=ext: fig.savefig(tmp, dpi=dpi, format=ext, metadata=meta[ext])
        )
        for ext in ("png", "pdf")
    ]
    plt.close(fig)
    return paths


VARIANT_HELP = (
    "read the runs of this variant, the <method>+NAME folders (e.g. corrected: cuco+corrected, "
    "ga+corrected, ...); default: the plain names, the official code's behaviour (variant official)"
)


def report_parser(description: str):
    """The arguments every report takes: ``--scale`` (default: the project's), ``--results``, ``--out``
    and ``--variant`` (default: the plain names)."""
    p = argparse.ArgumentParser(description=description)
    p.add_argument("--scale", default=DEFAULT_SCALE)
    p.add_argument("--results", default="results")
    p.add_argument("--out", default=None, help="default published/<scale>")
    p.add_argument("--variant", default="", metavar="NAME", help=VARIANT_HELP)
    p.add_argument("--defaults-only", action="store_true", help=DEFAULTS_ONLY_HELP)
    return p


DEFAULTS_ONLY_HELP = (
    "leave out the runs made with settings other than their scale's defaults (--set); "
    "without it they are included and marked"
)


def _run_label(row) -> str:
    """ "Walker CuCo (corrected) seed 0"."""
    name = row["algorithm"] if "algorithm" in row else row["algo"]
    return f"{TASK_NAMES.get(row['task'], row['task'])} {method_label(name)} seed {row['seed']}"


def select_defaults(frame, defaults_only: bool = False):
    """``frame`` (``load_runs`` or ``load_progress``) with its runs of other settings than their scale's
    defaults (``settings`` not empty: :func:`cuco_bench.store.changed_settings`) left out if
    ``defaults_only``. ``frame.attrs``: "changed" {run label: its settings} of those runs (kept or left
    out: "left_out"), and "unchecked" [run labels] whose settings could not be compared."""
    attrs = dict(frame.attrs)
    if not len(frame) or "settings" not in frame:
        frame.attrs.update(changed={}, unchecked=[], left_out=False)
        return frame
    runs = frame.drop_duplicates("run_dir")
    changed = {_run_label(r): r["settings"] for _, r in runs.iterrows() if r["settings"]}
    unchecked = [_run_label(r) for _, r in runs.iterrows() if not r["settings_checked"]]
    out = frame[frame["settings"] == ""].copy() if defaults_only else frame
    out.attrs = {**attrs, "changed": changed, "unchecked": unchecked, "left_out": bool(defaults_only and changed)}
    return out


def settings_note(frame, included: bool = True) -> str:
    """One line saying which runs of ``frame`` (:func:`select_defaults`) ran with settings other than
    their scale's defaults, and whether they are included (``included=False``: only the runs left out,
    for a report that marks the included ones itself), and which could not be checked; "" when every
    run is of the defaults."""
    changed, unchecked = frame.attrs.get("changed") or {}, frame.attrs.get("unchecked") or []
    parts = []
    if changed and (included or frame.attrs.get("left_out")):
        runs = "; ".join(f"{k} ({v})" for k, v in sorted(changed.items()))
        parts.append(
            f"Left out (--defaults-only): {len(changed)} run{'s' * (len(changed) != 1)} with settings "
            f"other than the scale's defaults: {runs}."
            if frame.attrs.get("left_out")
            else f"Includes {len(changed)} run{'s' * (len(changed) != 1)} with settings other than the "
            f"scale's defaults: {runs} (--defaults-only leaves them out)."
        )
    if unchecked:
        parts.append(
            f"Settings not checked against the defaults for {len(unchecked)} run"
            f"{'s' * (len(unchecked) != 1)} of an algorithm or variant this code does not know "
            f"(e.g. {unchecked[0]})."
        )
    return " ".join(parts)


def select_variant(frame, variant, where="the results"):
    """The rows of ``frame`` (``load_runs`` or ``load_progress``) whose run is of ``variant`` ("" or
    "official": the plain names), with ``algo`` the plain method name (the full name in ``algorithm``).
    ``frame.attrs["variants"]``: {method: the other variants it has runs of}. A one-line ``UserError``
    when ``frame`` holds runs but none of this variant (a report never draws an empty table of it)."""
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
        raise UserError(
            f"no runs of variant {variant_label(variant)} under {where} (its runs are of "
            f"variant{'s' * (len(seen) != 1)} {', '.join(seen)}: --variant NAME picks one)"
        )
    out = frame[keep].copy()
    out["algorithm"] = out["algo"]
    out["algo"] = [p[0] for p in parts[keep]]
    out.attrs["variants"] = others
    return out


def results_root(args, make: str = "table1") -> Path:
    """``RESULTS/<scale>``, checked: a one-line ``UserError`` for an unknown scale, and for a folder that
    is missing or holds no run (so a report never overwrites a committed one with an empty table)."""
    check_scale(args.scale)
    root = Path(args.results) / args.scale
    if not root.is_dir() or not any(root.rglob("config.json")):
        raise UserError(f"no runs under {root}: run `make {make}` first")
    return root


def read_results(args, loader, make: str = "table1"):
    """``loader`` (``load_runs`` or ``load_progress``) over ``RESULTS/<scale>``, the runs of
    ``args.variant`` only (:func:`select_variant`: ``algo`` is then the plain method name), without the
    runs of other settings than the defaults with ``args.defaults_only`` (:func:`select_defaults`: its
    attrs say which they are, :func:`settings_note` in a line); a
    ``UserError`` (one line) when it holds no run, or none of that variant: see :func:`results_root`."""
    root = results_root(args, make)
    runs = select_variant(loader(root), getattr(args, "variant", ""), str(root))
    return select_defaults(runs, getattr(args, "defaults_only", False))


def note_figure(fig, frame) -> None:
    """:func:`settings_note` of ``frame`` at the foot of ``fig`` (room made for it), if it has one."""
    note = settings_note(frame)
    if note:
        lines = textwrap.fill(note, 200)
        fig.tight_layout(rect=(0, 0.02 + 0.025 * (lines.count("\n") + 1), 1, 1))
        fig.text(0.5, 0.005, lines, ha="center", va="bottom", fontsize=7)


def run_main(main, argv=None) -> int:
    """``main(argv)`` as a command: a ``UserError`` (bad input, no runs) is one line on stderr and
    exit status 2; any other exception, a plain ``ValueError`` too, is a bug and keeps its traceback."""
    spec = getattr(sys.modules.get(main.__module__), "__spec__", None)
    name = spec.name if spec is not None else main.__module__  # cuco_bench.reports.table1, also under python -m
    try:
        return int(main(argv) or 0)
    except UserError as exc:
        print(f"{name}: error: {exc}", file=sys.stderr)
        return 2


def publish_md(path, md: str) -> Path:
    """A report's Markdown: written atomically to ``path``, and printed with where it went."""
    atomic_write_bytes(Path(path), md.encode())
    print(md)
    print(f"wrote {path}")
    return Path(path)


def out_dir(args) -> Path:
    return Path(args.out or Path("published") / args.scale)
