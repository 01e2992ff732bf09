"""The archive's heat map: the best tuned return in each cell of actuator fraction x voxel count.

``map-elites-figure RUN_DIR [--out archive.png]`` (or ``python -m map_elites.figure``) draws the
archive of a run's latest checkpoint (read with ``torch.load(weights_only=True)``); the run may be
unfinished.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from cuco_bench.algorithm import Context
from cuco_bench.atomic import atomic_write
from cuco_bench.errors import UserError
from cuco_bench.registry import resolve_algorithm
from cuco_bench.store import RunDir


def archive_figure(algo, path, title: str = "") -> Path:
    """Write the heat map of ``algo``'s archive (a :class:`~map_elites.MapElites`) to ``path`` (PNG),
    atomically; empty cells are blank (matplotlib; pyribs' own heat map needs seaborn, which this
    example does not install)."""
    import matplotlib  # (the Agg backend chosen before pyplot loads)

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # (after the backend is chosen)

    archive = algo.archive
    grid = np.full(tuple(int(d) for d in archive.dims), np.nan)  # (actuator fraction, voxel count)
    d = archive.data()
    if len(d["index"]):
        grid[tuple(archive.int_to_grid_index(d["index"]).T)] = d["objective"]
    xb, yb = archive.boundaries
    fig, ax = plt.subplots(figsize=(5.0, 3.6))
    mesh = ax.pcolormesh(xb, yb, np.ma.masked_invalid(grid.T), cmap="viridis")
    fig.colorbar(mesh, ax=ax)
    ax.set_xlabel("actuator fraction (H, V voxels / voxels)")
    ax.set_ylabel("voxel count")
    stats = algo.archive_stats()
    ax.set_title(
        title or f"{algo.task.world}: {stats['archive_size']} elites, QD score {stats['qd_score']:.2f}", fontsize=9
    )
    fig.axes[-1].set_ylabel("tuned return")
    fig.tight_layout()
    try:
        return atomic_write(Path(path), lambda tmp: fig.savefig(tmp, format="png", dpi=110))
    finally:
        plt.close(fig)


def algorithm_of_run(run_dir):
    """The :class:`~map_elites.MapElites` of a run directory, at its latest checkpoint."""
    rd = RunDir(Path(run_dir))
    if not rd.config_path.is_file():
        raise UserError(f"{str(run_dir)!r} is not a run directory (no config.json)")
    config = json.loads(rd.config_path.read_text())
    cls = resolve_algorithm(config["algo"])
    if not hasattr(cls, "archive_stats"):
        raise UserError(f"{str(run_dir)!r} is a run of {config['algo']}, not of map-elites")
    payload = rd.load_latest_checkpoint()
    if payload is None:
        raise UserError(f"{str(run_dir)!r} has no readable checkpoint")
    cfg = cls.Config.from_dict(config["algo_config"])
    algo = cls(config["task"], cfg, config["seed"], Context(config["task"], config["budget"], config["scale"]))
    algo.load_state_dict(payload["algo"])
    return algo


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="map-elites-figure", description=__doc__.split("\n\n")[0])
    p.add_argument("run_dir", help="a map-elites run directory (results/<scale>/<task>/map-elites/seed-N)")
    p.add_argument("--out", default="", help="the PNG to write (default: RUN_DIR/archive.png)")
    args = p.parse_args(argv)
    try:
        algo = algorithm_of_run(args.run_dir)
        out = archive_figure(algo, args.out or Path(args.run_dir) / "archive.png")
    except UserError as exc:  # a bad run directory: one line; anything else keeps its traceback
        print(f"map-elites-figure: error: {exc}", file=sys.stderr)
        return 2
    print(out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
