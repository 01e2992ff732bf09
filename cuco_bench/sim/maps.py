"""The task worlds as simulator worlds: the project's maps (``tasks/worlds/*.json``; a third-party task's
beside its own module) and EvoGym's own world files (:mod:`cuco_bench.sim.evogym_files`), told apart by
their content."""

from __future__ import annotations

import importlib
from functools import cache
from importlib import resources
from pathlib import Path

import numpy as np

from .body import EMPTY, FIXED, RIGID, SOFT
from .evogym_files import evogym_map, is_evogym_world, parse_json_file
from .world import KIND_OBJECT, KIND_ROBOT, Placement, World, build_world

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
    beside its module (:func:`world_path`). The file is in the project's map format or is one of EvoGym's
    world files (read by :func:`cuco_bench.sim.evogym_files.evogym_map`; its ``robot_cell`` is None)."""
    path = world_path(name, module, file)
    if not path.is_file():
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
        )
    return read_map_file(path, name)


def read_map_file(path, name: str = "") -> dict:
    """The map in the JSON file at ``path``: the project's map format or an EvoGym world file."""
    data = parse_json_file(path)
    if is_evogym_world(data):
        return evogym_map(data, f"world file {str(path)!r}", name or Path(str(path)).stem)
    return data


def is_map_path(world) -> bool:
    """Does ``world`` name a file (a path, or a string ending in .json or holding a folder) rather than a
    built-in map's name?"""
    if isinstance(world, Path):
        return True
    return isinstance(world, str) and (world.endswith(".json") or "/" in world or "\\" in world)


def as_map(world) -> dict:
    """A map from a map dict, a built-in map's name or a path to a map or EvoGym world file."""
    if isinstance(world, dict):
        return world
    if is_map_path(world):
        return read_map_file(world)
    return load_map(world)


def object_cells(o: dict, where: str = "map") -> np.ndarray:
    """The cells (row 0 = top) of a map object: its ``rows`` (characters) or its ``cells`` (voxel types)."""
    if "cells" in o:
        return np.asarray(o["cells"], dtype=np.int64)
    try:
        return np.array([[_CHARS[ch] for ch in row] for row in o["rows"]], dtype=np.int64)
    except KeyError as exc:
        raise ValueError(
            f"{where}: object {o.get('name', '?')!r} has the character {exc.args[0]!r} in its rows; "
            f"valid: {', '.join(repr(c) for c in _CHARS)}"
        ) from None


def map_placements(world) -> list[Placement]:
    """The objects of a map (see :func:`as_map`) as placements (cells row 0 = top), in the map's order."""
    m = as_map(world)
    return [
        Placement(object_cells(o), int(o["x"]), int(o["y"]), o.get("kind", KIND_OBJECT), o["name"])
        for o in m["objects"]
    ]


def task_world(world, body, cell: tuple[int, int] | None = None) -> World:
    """The world of map ``world`` (a map dict, a built-in map's name, or the path of a map or of an EvoGym
    world file) with ``body`` placed at the map's robot cell (or at ``cell``: an EvoGym file has none)."""
    m = as_map(world)
    if cell is None and m.get("robot_cell") is None:
        raise ValueError(
            f"world {m.get('name') or world!r} has no robot cell (EvoGym's world files have none): give "
            "cell=(x, y), the robot's bottom-left cell"
        )
    x, y = m["robot_cell"] if cell is None else cell
    robot = Placement(np.asarray(body), int(x), int(y), KIND_ROBOT, "robot")
    return build_world(m["width"], m["height"], [robot] + map_placements(m))


def walker_world(body) -> World:
    """Walker-v0's flat ground with ``body`` at cell (1, 1)."""
    return task_world("Walker-v0", body)
