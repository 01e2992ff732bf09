"""The task worlds (EvoGym's maps, transcribed into ``tasks/worlds/*.json``) as simulator worlds."""

from __future__ import annotations

import json
from functools import lru_cache
from importlib import resources

import numpy as np

from .body import EMPTY, FIXED, RIGID, SOFT
from .world import KIND_ROBOT, Placement, World, build_world

_CHARS = {".": EMPTY, "#": FIXED, "S": SOFT, "R": RIGID}


@lru_cache(maxsize=None)
def load_map(name: str) -> dict:
    """The JSON map of a task world, e.g. ``load_map("Walker-v0")``."""
    try:
        text = resources.files("tasks").joinpath("worlds", f"{name}.json").read_text()
    except FileNotFoundError:
        known = sorted(p.name[:-5] for p in resources.files("tasks").joinpath("worlds").iterdir()
                       if p.name.endswith(".json"))
        raise ValueError(f"unknown world {name!r}; known worlds: {', '.join(known)}") from None
    return json.loads(text)


def map_placements(name: str) -> list[Placement]:
    """The terrain and boxes of a map as placements (cells row 0 = top)."""
    m = load_map(name)
    out = []
    for o in m["objects"]:
        cells = np.array([[_CHARS[ch] for ch in row] for row in o["rows"]], dtype=np.int64)
        out.append(Placement(cells, o["x"], o["y"], o["kind"], o["name"]))
    return out


def task_world(name: str, body, cell: tuple[int, int] | None = None) -> World:
    """The world of map ``name`` with ``body`` placed at the map's robot cell (or at ``cell``)."""
    m = load_map(name)
    x, y = m["robot_cell"] if cell is None else cell
    robot = Placement(np.asarray(body), int(x), int(y), KIND_ROBOT, "robot")
    return build_world(m["width"], m["height"], [robot] + map_placements(name))


def walker_world(body) -> World:
    """Walker-v0's flat ground with ``body`` at cell (1, 1)."""
    return task_world("Walker-v0", body)
