"""The task worlds (EvoGym's maps, transcribed into ``tasks/worlds/*.json``; a third-party task's beside
its own module) as simulator worlds."""

from __future__ import annotations

import importlib
import json
from functools import cache
from importlib import resources
from pathlib import Path

import numpy as np

from .body import EMPTY, FIXED, RIGID, SOFT
from .world import KIND_ROBOT, Placement, World, build_world

_CHARS = {".": EMPTY, "#": FIXED, "S": SOFT, "R": RIGID}


def world_path(name: str, module: str = "cuco_bench.tasks", file: str = ""):
    """Where a task's world lives: ``file`` (default ``worlds/<name>.json``) resolved against the package
    of ``module``, the module that defines the task (so a third-party task brings its own world)."""
    mod = importlib.import_module(module)
    package = mod.__name__ if hasattr(mod, "__path__") else mod.__package__
    root = resources.files(package) if package else Path(mod.__file__).parent
    return root.joinpath(*(file or f"worlds/{name}.json").split("/"))


@cache
def load_map(name: str, module: str = "cuco_bench.tasks", file: str = "") -> dict:
    """The JSON map of a world, e.g. ``load_map("Walker-v0")`` (a built-in one); a task's own is found
    beside its module (:func:`world_path`)."""
    path = world_path(name, module, file)
    try:
        text = path.read_text()
    except (FileNotFoundError, NotADirectoryError):
        folder = path.parent if hasattr(path, "parent") else None
        known = (
            sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".json"))
            if folder is not None and folder.is_dir()
            else []
        )
        raise ValueError(
            f"world {name!r} has no map file {str(path)!r}; maps there: "
            f"{', '.join(known) or 'none'} (a package ships its maps as package data: "
            "docs/plugins.md, 'Adding a task')"
        ) from None
    return json.loads(text)


def map_placements(world) -> list[Placement]:
    """The terrain and boxes of a map (a dict from :func:`load_map`, or a built-in map's name) as
    placements (cells row 0 = top)."""
    m = load_map(world) if isinstance(world, str) else world
    out = []
    for o in m["objects"]:
        cells = np.array([[_CHARS[ch] for ch in row] for row in o["rows"]], dtype=np.int64)
        out.append(Placement(cells, o["x"], o["y"], o["kind"], o["name"]))
    return out


def task_world(world, body, cell: tuple[int, int] | None = None) -> World:
    """The world of map ``world`` (a dict from :func:`load_map`, or a built-in map's name) with ``body``
    placed at the map's robot cell (or at ``cell``)."""
    m = load_map(world) if isinstance(world, str) else world
    x, y = m["robot_cell"] if cell is None else cell
    robot = Placement(np.asarray(body), int(x), int(y), KIND_ROBOT, "robot")
    return build_world(m["width"], m["height"], [robot] + map_placements(m))


def walker_world(body) -> World:
    """Walker-v0's flat ground with ``body`` at cell (1, 1)."""
    return task_world("Walker-v0", body)
