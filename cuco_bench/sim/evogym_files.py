"""EvoGym's own world files (its "sim files": ``evogym/envs/sim_files/*.json``) read as simulator maps.

An EvoGym world file holds ``grid_width`` W, ``grid_height`` H and ``objects``, a mapping from each
object's name to its ``indices`` (cell i lies at column i mod W, row i div W counted from the bottom),
its ``types`` (parallel to the indices: 1 rigid, 2 soft, 5 fixed) and its ``neighbors`` (per cell,
keyed by the index as a decimal string, the cells of the same object it is joined to). An object's
position is the bottom-left corner of its bounding box. tools/evogym_reference/README.md describes the
format as EvoGym reads it.

:func:`read_evogym_world` turns such a file into a map of the project's own kind (the dict
:func:`cuco_bench.sim.maps.load_map` returns): ``width``, ``height``, ``robot_cell`` (None: EvoGym's
files hold no robot; the task places it) and ``objects``, each with its ``name``, ``kind``
(``"object"``), bottom-left ``x``, ``y`` and ``cells`` (rows, row 0 = top, as a list of lists), in the
file's order. A malformed file is a one-line ``ValueError`` naming the file and the field.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .body import EMPTY, FIXED, H_ACT, RIGID, SOFT, V_ACT, components

KIND_OBJECT = "object"
FILE_TYPES = (RIGID, SOFT, FIXED)  # the voxel types a world file may hold: robots are placed by the task


def is_evogym_world(data) -> bool:
    """Does this parsed JSON look like an EvoGym world file (``grid_width`` and an ``objects`` mapping)?"""
    return isinstance(data, dict) and "grid_width" in data and isinstance(data.get("objects"), dict)


def _pairs_without_duplicates(where):
    def hook(pairs):
        seen = set()
        for key, _ in pairs:
            if key in seen:
                raise ValueError(f"{where}: the key {key!r} appears twice in one JSON object")
            seen.add(key)
        return dict(pairs)

    return hook


def parse_json_file(path) -> dict:
    """The JSON of ``path`` (a duplicated key in one object is an error, as EvoGym's names must be unique)."""
    where = f"world file {str(path)!r}"
    try:
        text = Path(path).read_text() if not hasattr(path, "read_text") else path.read_text()
    except (FileNotFoundError, NotADirectoryError, IsADirectoryError):
        raise ValueError(f"{where} does not exist") from None
    try:
        return json.loads(text, object_pairs_hook=_pairs_without_duplicates(where))
    except json.JSONDecodeError as exc:
        raise ValueError(f"{where} is not valid JSON: {exc.msg} at line {exc.lineno}, column {exc.colno}") from None


def _int(value, where: str, field: str, low: int = 0) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise ValueError(f"{where}: {field} must be an integer >= {low}, got {value!r}")
    return value


def evogym_object_cells(obj, width: int, height: int, where: str, name: str) -> tuple[np.ndarray, int, int]:
    """One object of a world file as (cells row 0 = top, x, y of its bottom-left cell)."""
    field = f"objects[{name!r}]"
    if not isinstance(obj, dict):
        raise ValueError(f"{where}: {field} must be an object with indices, types and neighbors")
    for key in ("indices", "types", "neighbors"):
        if key not in obj:
            raise ValueError(f"{where}: {field} has no {key!r}")
    indices, types, neighbors = obj["indices"], obj["types"], obj["neighbors"]
    if not isinstance(indices, list) or not indices:
        raise ValueError(f"{where}: {field}.indices must be a non-empty list of cell indices")
    if not isinstance(types, list) or len(types) != len(indices):
        raise ValueError(
            f"{where}: {field}.types must be a list as long as its indices ({len(indices)}), got "
            f"{len(types) if isinstance(types, list) else type(types).__name__}"
        )
    if not isinstance(neighbors, dict):
        raise ValueError(f"{where}: {field}.neighbors must map each cell index (a string) to a list of indices")
    cells = {}
    for k, (i, t) in enumerate(zip(indices, types)):
        i = _int(i, where, f"{field}.indices[{k}]")
        if i >= width * height:
            raise ValueError(
                f"{where}: {field}.indices[{k}] = {i} lies outside the {width} x {height} grid "
                f"(indices run from 0 to {width * height - 1})"
            )
        if isinstance(t, bool) or t not in FILE_TYPES:
            what = "an actuator: a world file holds no robot" if t in (H_ACT, V_ACT) else "not a voxel type"
            raise ValueError(
                f"{where}: {field}.types[{k}] = {t!r} is {what} (valid: 1 rigid, 2 soft, 5 fixed)"
                if t != EMPTY
                else f"{where}: {field}.types[{k}] = 0 is empty: list only the object's voxels"
            )
        if i in cells:
            raise ValueError(f"{where}: {field}.indices lists cell {i} twice")
        cells[i] = t
    # the simulator joins every two side-adjacent voxels of one object (as every shipped file does)
    for i in cells:
        key = str(i)
        if key not in neighbors:
            raise ValueError(f"{where}: {field}.neighbors has no entry for cell {i}")
        listed = neighbors[key]
        if not isinstance(listed, list) or any(isinstance(j, bool) or not isinstance(j, int) for j in listed):
            raise ValueError(f"{where}: {field}.neighbors[{key!r}] must be a list of cell indices")
        x, y = i % width, i // width
        adjacent = {
            j for j, ok in ((i - 1, x > 0), (i + 1, x < width - 1), (i - width, y > 0), (i + width, True)) if ok
        }
        want = {j for j in adjacent if j in cells}
        if len(listed) != len(set(listed)) or set(listed) != want:
            raise ValueError(
                f"{where}: {field}.neighbors[{key!r}] = {sorted(listed)} must list exactly the object's cells "
                f"beside cell {i}, {sorted(want)} (the simulator joins every two side-adjacent voxels of an object)"
            )
    extra = sorted(set(neighbors) - {str(i) for i in cells})
    if extra:
        raise ValueError(f"{where}: {field}.neighbors has an entry for {extra[0]!r}, which is not one of its cells")
    xs = np.array([i % width for i in cells])
    ys = np.array([i // width for i in cells])
    x0, y0, x1, y1 = int(xs.min()), int(ys.min()), int(xs.max()), int(ys.max())
    grid = np.zeros((y1 - y0 + 1, x1 - x0 + 1), dtype=np.int64)
    for t, x, y in zip(cells.values(), xs, ys):
        grid[y1 - y, x - x0] = t
    pieces = int(components(grid).max()) + 1
    if pieces > 1:
        raise ValueError(
            f"{where}: {field}'s cells form {pieces} separate pieces; an object is one connected piece "
            "(EvoGym's simulator refuses another)"
        )
    return grid, x0, y0


def evogym_map(data: dict, where: str, name: str = "") -> dict:
    """A parsed EvoGym world file as a project map (see the module docstring); ``where`` names it in errors."""
    if not isinstance(data, dict):
        raise ValueError(f"{where}: an EvoGym world file is a JSON object with grid_width, grid_height and objects")
    for key in ("grid_width", "grid_height", "objects"):
        if key not in data:
            raise ValueError(f"{where} has no {key!r} (an EvoGym world file has grid_width, grid_height and objects)")
    width = _int(data["grid_width"], where, "grid_width", 1)
    height = _int(data["grid_height"], where, "grid_height", 1)
    if not isinstance(data["objects"], dict) or not data["objects"]:
        raise ValueError(f"{where}: objects must map each object's name to the object, and hold at least one")
    objects, owner = [], {}
    for oname, obj in data["objects"].items():
        grid, x, y = evogym_object_cells(obj, width, height, where, oname)
        for r, c in np.argwhere(grid != EMPTY):
            cell = (x + int(c), y + grid.shape[0] - 1 - int(r))
            if cell in owner:
                raise ValueError(f"{where}: objects {owner[cell]!r} and {oname!r} overlap at cell {cell}")
            owner[cell] = oname
        objects.append({"name": oname, "kind": KIND_OBJECT, "x": x, "y": y, "cells": grid.tolist()})
    return {"name": name, "format": "evogym", "width": width, "height": height, "robot_cell": None, "objects": objects}


def read_evogym_world(path, name: str = "") -> dict:
    """The EvoGym world file at ``path`` as a project map (see the module docstring)."""
    return evogym_map(parse_json_file(path), f"world file {str(path)!r}", name or Path(str(path)).stem)


def read_evogym_object(path, name: str | None = None, x: int | None = None, y: int | None = None) -> dict:
    """The one object of an EvoGym template file (``package.json``, ``rigid_2x2.json``, ...) as a map
    object, renamed to ``name`` and moved (its bottom-left cell) to (``x``, ``y``) when given, as EvoGym's
    tasks place them."""
    m = read_evogym_world(path)
    if len(m["objects"]) != 1:
        raise ValueError(
            f"world file {str(path)!r} holds {len(m['objects'])} objects; a template holds one "
            f"({', '.join(o['name'] for o in m['objects'])})"
        )
    obj = dict(m["objects"][0])
    if name is not None:
        obj["name"] = name
    if x is not None:
        obj["x"] = int(x)
    if y is not None:
        obj["y"] = int(y)
    return obj
