"""What the reports share: their command-line arguments and reading of the results, and writing a
matplotlib figure as PNG and PDF, atomically."""

from __future__ import annotations

from pathlib import Path


def save_figure(fig, out: Path, name: str, dpi: int = 110) -> list[Path]:
    """Write ``fig`` to ``out/name.png`` and ``out/name.pdf`` (each via a temporary file), then close it."""
    import matplotlib.pyplot as plt

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for ext in ("png", "pdf"):
        path, tmp = out / f"{name}.{ext}", out / f".{name}.tmp.{ext}"
        fig.savefig(tmp, dpi=dpi)
        tmp.replace(path)
        paths.append(path)
    plt.close(fig)
    return paths


def report_parser(description: str, scale: str = "smoke"):
    """The arguments every report takes: ``--scale``, ``--results`` and ``--out``."""
    import argparse
    p = argparse.ArgumentParser(description=description)
    p.add_argument("--scale", default=scale)
    p.add_argument("--results", default="results")
    p.add_argument("--out", default=None, help="default reports/out/<scale>")
    return p


def read_results(args, loader):
    """``loader`` (``load_runs`` or ``load_progress``) over ``RESULTS/<scale>``; empty when it is absent."""
    root = Path(args.results) / args.scale
    return loader(root) if root.exists() else loader([])


def out_dir(args) -> Path:
    return Path(args.out or Path("reports") / "out" / args.scale)
