"""What the report figures share: writing a matplotlib figure as PNG and PDF, atomically."""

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
