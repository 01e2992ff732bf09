"""A world: voxel objects (the robot, boxes, beams, terrain) turned into point masses and springs.

Any number of objects, each a grid of EvoGym's voxel types (1 rigid, 2 soft, 5 fixed; the robot's
also 3 and 4, the actuators), each with a name. An object of fixed voxels only is static terrain: its
points never move and it is found through a grid for contact. Every other object moves; the points
of its fixed voxels (a bridge's or a pipe's anchored ends, a pivot) are pinned: the integrator puts
them back where each substep found them (cuco_bench/sim/kernels.py says when they yield), while its
other points move as any object's do.

The construction follows EvoGym's object creator (docs/design.md, "The simulator"): one point mass per voxel corner, shared
between voxels that share a side (and, through them, around a corner); four side springs per voxel
(shared with a side neighbour) and two diagonal springs (never shared). Points are numbered in the
order EvoGym creates them (voxels in row-major order, corners TL, TR, BL, BR), springs likewise
(all sides first, then the diagonals), so that flat observations list points in EvoGym's order.

A :class:`World` holds plain numpy arrays for one world; :class:`cuco_bench.sim.batch.BatchSim`
concatenates many of them and steps them in one compiled call.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import constants as C
from .body import EMPTY, FIXED, H_ACT, RIGID, SOFT, V_ACT, as_body_array, validate_body

# corner slots of a voxel, in the order the kernels use: TL, TR, BR, BL (EvoGym's Boxel::points)
TL, TR, BR, BL = 0, 1, 2, 3
# side slots, in EvoGym's Boxel::edges order: top, right, bottom, left
S_TOP, S_RIGHT, S_BOT, S_LEFT = 0, 1, 2, 3
# the two sides of a voxel that meet at each corner slot
CORNER_SIDES = np.array([[S_TOP, S_LEFT], [S_TOP, S_RIGHT], [S_BOT, S_RIGHT], [S_BOT, S_LEFT]], dtype=np.int64)

KIND_ROBOT, KIND_BOX, KIND_TERRAIN, KIND_OBJECT = "robot", "box", "terrain", "object"
KINDS = (KIND_ROBOT, KIND_OBJECT, KIND_BOX, KIND_TERRAIN)


@dataclass(frozen=True)
class Placement:
    """One object of a world: ``cells[row][col]`` (row 0 = top) with its bottom-left cell at (x, y).

    ``kind``: ``"robot"`` (the one object with actuators), ``"object"`` (any other: static when all its
    voxels are fixed, moving otherwise), or the project map format's ``"box"`` (a moving object without
    fixed voxels) and ``"terrain"`` (fixed voxels only)."""

    cells: np.ndarray
    x: int
    y: int
    kind: str = KIND_BOX
    name: str = ""


@dataclass
class ObjectArrays:
    """Points, springs and voxels of one object, indices local to the object."""

    pos: np.ndarray  # (n, 2) initial point positions
    spring_ab: np.ndarray  # (s, 2) endpoint indices
    spring_L0: np.ndarray  # (s,) rest lengths
    spring_k: np.ndarray  # (s,) spring constants
    vox_pts: np.ndarray  # (v, 4) corner points TL, TR, BR, BL
    vox_sides: np.ndarray  # (v, 4) side springs top, right, bottom, left
    vox_side_surf: np.ndarray  # (v, 4) bool: that side is on the object's surface
    vox_side_ab: np.ndarray  # (v, 4, 2) endpoints of each side, oriented for the contact normal
    vox_rc: np.ndarray  # (v, 2) (row, col) in the object's grid
    vox_type: np.ndarray  # (v,) voxel type
    shape: tuple[int, int]


def build_object(cells: np.ndarray, x: int, y: int) -> ObjectArrays:
    """Points, springs and voxels of one object placed with its bottom-left cell at (x, y)."""
    cells = np.asarray(cells, dtype=np.int64)
    h, w = cells.shape
    filled = cells != EMPTY
    vox = [(r, c) for r in range(h) for c in range(w) if filled[r, c]]
    index_of = {rc: i for i, rc in enumerate(vox)}

    # --- corner points: union the corners that side-adjacent voxels share -------------------------
    # corner (voxel i, slot) sits on grid vertex (r + dr, c + dc)
    offsets = {TL: (0, 0), TR: (0, 1), BR: (1, 1), BL: (1, 0)}
    parent: dict = {}

    def find(k):
        while parent[k] != k:
            parent[k] = parent[parent[k]]
            k = parent[k]
        return k

    for i, _ in enumerate(vox):
        for s in range(4):
            parent[(i, s)] = (i, s)
    # right neighbour shares our TR/BR as its TL/BL; bottom neighbour shares our BL/BR as its TL/TR
    for i, (r, c) in enumerate(vox):
        j = index_of.get((r, c + 1))
        if j is not None:
            for a, b in ((TR, TL), (BR, BL)):
                parent[find((i, a))] = find((j, b))
        j = index_of.get((r + 1, c))
        if j is not None:
            for a, b in ((BL, TL), (BR, TR)):
                parent[find((i, a))] = find((j, b))

    start_x, start_y = x * C.CELL, y * C.CELL
    max_y = start_y + h * C.CELL
    point_of_root: dict = {}
    pos: list = []
    vox_pts = np.zeros((len(vox), 4), dtype=np.int64)
    for i, (r, c) in enumerate(vox):
        for s in (TL, TR, BL, BR):  # EvoGym's creation order
            root = find((i, s))
            if root not in point_of_root:
                dr, dc = offsets[s]
                point_of_root[root] = len(pos)
                pos.append((start_x + (c + dc) * C.CELL, max_y - (r + dr) * C.CELL))
            vox_pts[i, s] = point_of_root[root]

    # --- springs: sides (shared with the top/left neighbour), then diagonals -----------------------
    ab: list = []
    L0: list = []
    k: list = []
    vox_sides = np.full((len(vox), 4), -1, dtype=np.int64)

    def spring(a, b, rest, const):
        ab.append((a, b))
        L0.append(rest)
        k.append(const)
        return len(ab) - 1

    for i, (r, c) in enumerate(vox):
        p = vox_pts[i]
        top, left = index_of.get((r - 1, c)), index_of.get((r, c - 1))
        vox_sides[i, S_TOP] = vox_sides[top, S_BOT] if top is not None else spring(p[TL], p[TR], C.CELL, C.K_RIGID_SIDE)
        vox_sides[i, S_BOT] = spring(p[BL], p[BR], C.CELL, C.K_RIGID_SIDE)
        vox_sides[i, S_LEFT] = (
            vox_sides[left, S_RIGHT] if left is not None else spring(p[TL], p[BL], C.CELL, C.K_RIGID_SIDE)
        )
        vox_sides[i, S_RIGHT] = spring(p[TR], p[BR], C.CELL, C.K_RIGID_SIDE)

    diag = math.sqrt(C.CELL * C.CELL + C.CELL * C.CELL)
    for i, (r, c) in enumerate(vox):
        t, p = cells[r, c], vox_pts[i]
        if t in (RIGID, FIXED):
            side_k, diag_k = None, C.K_RIGID_DIAG
        elif t == SOFT:
            side_k, diag_k = C.K_SOFT_SIDE, C.K_SOFT_DIAG
        else:  # actuators
            side_k, diag_k = C.K_ACT_SIDE, C.K_ACT_DIAG
        if side_k is not None:  # a later non-rigid voxel sets the constant of a shared side
            for s in range(4):
                k[vox_sides[i, s]] = side_k
        spring(p[TR], p[BL], diag, diag_k)
        spring(p[TL], p[BR], diag, diag_k)

    # --- surface sides and their orientation -------------------------------------------------------
    # EvoGym reverses the bottom and left surface sides after building an object, so that every
    # contact normal (the side's direction rotated +90 degrees) points out of the voxel (docs/design.md,
    # "The simulator"); the drop tests and the walker trajectories of tests/data match EvoGym only this way.
    side_surf = np.zeros((len(vox), 4), dtype=bool)
    side_ab = np.zeros((len(vox), 4, 2), dtype=np.int64)
    for i, (r, c) in enumerate(vox):
        side_surf[i, S_TOP] = (r - 1, c) not in index_of
        side_surf[i, S_RIGHT] = (r, c + 1) not in index_of
        side_surf[i, S_BOT] = (r + 1, c) not in index_of
        side_surf[i, S_LEFT] = (r, c - 1) not in index_of
        for s in range(4):
            side_ab[i, s] = ab[vox_sides[i, s]]
            if s in (S_BOT, S_LEFT):
                side_ab[i, s] = side_ab[i, s][::-1]

    return ObjectArrays(
        pos=np.array(pos, dtype=np.float64).reshape(-1, 2),
        spring_ab=np.array(ab, dtype=np.int64).reshape(-1, 2),
        spring_L0=np.array(L0, dtype=np.float64),
        spring_k=np.array(k, dtype=np.float64),
        vox_pts=vox_pts,
        vox_sides=vox_sides,
        vox_side_surf=side_surf,
        vox_side_ab=side_ab,
        vox_rc=np.array(vox, dtype=np.int64).reshape(-1, 2),
        vox_type=np.array([cells[r, c] for r, c in vox], dtype=np.int64),
        shape=(h, w),
    )


@dataclass
class World:
    """One world's arrays, indices local to the world. Built by :func:`build_world`."""

    width: int
    height: int
    placements: list
    # moving points (robot first, then the other moving objects, in the order of the placements)
    pos0: np.ndarray
    pinned: np.ndarray  # (n,) bool: a point of a fixed voxel of a moving object (held in place)
    # springs between moving points
    spring_ab: np.ndarray
    spring_L0: np.ndarray
    spring_k: np.ndarray
    # moving voxels
    vox_pts: np.ndarray
    vox_sides: np.ndarray  # (v, 4) side springs top, right, bottom, left
    vox_side_surf: np.ndarray
    vox_side_ab: np.ndarray
    vox_rc: np.ndarray
    vox_type: np.ndarray
    vox_surface: np.ndarray
    # moving objects
    obj_names: list  # (m,) names, the robot's "robot"
    obj_vox: np.ndarray  # (m, 2) voxel range [start, end)
    obj_points: np.ndarray  # (m, 2) point range [start, end)
    obj_is_robot: np.ndarray
    obj_n_surface: np.ndarray
    # actuation: springs driven by each actuator (robot), in actuator order
    act_springs: np.ndarray  # (n_act, 2)
    act_cells: np.ndarray  # (n_act, 2) (row, col) in the robot's body
    # rigid sides, projected one after another to within ±3 %
    rigid_sides: np.ndarray
    # terrain: fixed points and surface voxels
    static_names: list  # names of the static objects, in the order of the placements
    static_points: np.ndarray  # (k, 2) each one's range of terrain points [start, end) in tpos
    tpos: np.ndarray
    tvox_pts: np.ndarray
    tvox_side_surf: np.ndarray
    tvox_side_ab: np.ndarray
    cell_tvox: np.ndarray  # (height, width): terrain surface voxel in that cell, or -1
    vert_start: np.ndarray  # ((height+1)*(width+1) + 1,) CSR over grid vertices
    vert_items: np.ndarray  # (n, 2): (terrain surface voxel, corner slot) at that vertex

    @property
    def n_points(self) -> int:
        return len(self.pos0)

    @property
    def n_actuators(self) -> int:
        return len(self.act_springs)

    def object_points(self, i: int) -> slice:
        a, b = self.obj_points[i]
        return slice(int(a), int(b))

    @property
    def names(self) -> list:
        """Every object's name: the moving ones (robot first), then the static ones."""
        return list(self.obj_names) + list(self.static_names)

    def point_range(self, name: str) -> tuple[int, int]:
        """The points [start, end) of the object ``name`` among the world's points, the moving ones
        first and then the terrain's (the order of :class:`~cuco_bench.sim.batch.BatchSim`)."""
        if name in self.obj_names:
            a, b = self.obj_points[self.obj_names.index(name)]
        elif name in self.static_names:
            a, b = self.static_points[self.static_names.index(name)] + self.n_points
        else:
            raise KeyError(f"the world has no object {name!r}; its objects: {', '.join(self.names)}")
        return int(a), int(b)


def pinned_points(a: ObjectArrays) -> np.ndarray:
    """(n,) bool: the points of an object's fixed voxels, which a moving object holds in place."""
    pins = np.zeros(len(a.pos), dtype=bool)
    pins[a.vox_pts[a.vox_type == FIXED].ravel()] = True
    return pins


def is_static(p: Placement) -> bool:
    """Is the object all fixed voxels (terrain that never moves)?"""
    cells = np.asarray(p.cells)
    filled = cells != EMPTY
    return bool(filled.any() and np.all(cells[filled] == FIXED))


def build_world(width: int, height: int, placements: list[Placement]) -> World:
    """Build a world of ``width`` x ``height`` cells from its placements (terrain, robot, boxes).

    Raises ``ValueError`` when an object lies outside the world, overlaps another, or when the robot's
    body is invalid. Moving objects are ordered robot first (as EvoGym orders them).
    """
    if int(width) <= 0 or int(height) <= 0:
        raise ValueError(f"world size must be positive, got {width} x {height}")
    for p in placements:
        if p.x < 0 or p.y < 0:
            raise ValueError(
                f"{p.name or p.kind} at cell ({p.x}, {p.y}) lies outside the world "
                "(cells start at (0, 0), the bottom-left)"
            )
    # like EvoGym's world, the grid grows to hold every object (a robot above a one-row floor)
    for p in placements:
        h, w = np.shape(p.cells)[:2] if np.ndim(p.cells) >= 2 else (0, 0)
        width, height = max(int(width), p.x + w), max(int(height), p.y + h)
    occupied = np.full((height, width), -1, dtype=np.int64)
    robots = [p for p in placements if p.kind == KIND_ROBOT]
    if len(robots) > 1:
        raise ValueError(f"a world holds at most one robot, got {len(robots)}")
    for p in placements:
        if p.kind not in KINDS:
            raise ValueError(f"unknown object kind {p.kind!r}; valid kinds: {', '.join(KINDS)}")
    moving = robots + [p for p in placements if p.kind == KIND_BOX or (p.kind == KIND_OBJECT and not is_static(p))]
    terrain = [p for p in placements if p.kind == KIND_TERRAIN or (p.kind == KIND_OBJECT and is_static(p))]

    checked = []
    for n, p in enumerate(moving + terrain):
        what = p.name or p.kind
        if p.kind == KIND_ROBOT:
            cells = validate_body(p.cells)
        else:
            cells = as_body_array(p.cells, allow_fixed=True)
            if p.kind == KIND_TERRAIN and np.any((cells != EMPTY) & (cells != FIXED)):
                raise ValueError(f"terrain {what!r} may hold only fixed voxels (5)")
            if p.kind == KIND_BOX and np.any(cells == FIXED):
                raise ValueError(f"box {what!r} may not hold fixed voxels (5)")
            if np.any((cells == H_ACT) | (cells == V_ACT)):
                raise ValueError(f"object {what!r} holds actuators (3, 4): only the robot has them")
        h, w = cells.shape
        for r, c in np.argwhere(cells != EMPTY):
            gx, gy = p.x + c, p.y + h - 1 - r
            if occupied[gy, gx] >= 0:
                raise ValueError(f"{what} overlaps another object at cell ({gx}, {gy})")
            occupied[gy, gx] = n
        checked.append(Placement(cells, p.x, p.y, p.kind, p.name))
    moving, terrain = checked[: len(moving)], checked[len(moving) :]
    names = [p.name or ("robot" if p.kind == KIND_ROBOT else f"object_{i}") for i, p in enumerate(moving + terrain)]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ValueError(f"two objects of a world are named {dup[0]!r}: names are unique")

    # --- moving objects ---------------------------------------------------------------------------
    parts = [build_object(p.cells, p.x, p.y) for p in moving]
    pos0, pinned, spring_ab, L0, K = [], [], [], [], []
    vox_fields = {k: [] for k in ("pts", "sides", "surf", "ab", "rc", "type")}
    obj_vox, obj_points, obj_is_robot, obj_n_surface = [], [], [], []
    act_springs, act_cells, rigid_sides = [], [], []
    np_, ns_, nv_ = 0, 0, 0
    for p, a in zip(moving, parts):
        pos0.append(a.pos)
        pinned.append(pinned_points(a))
        spring_ab.append(a.spring_ab + np_)
        L0.append(a.spring_L0)
        K.append(a.spring_k)
        vox_fields["pts"].append(a.vox_pts + np_)
        vox_fields["sides"].append(a.vox_sides + ns_)
        vox_fields["surf"].append(a.vox_side_surf)
        vox_fields["ab"].append(a.vox_side_ab + np_)
        vox_fields["rc"].append(a.vox_rc)
        vox_fields["type"].append(a.vox_type)
        obj_vox.append((nv_, nv_ + len(a.vox_type)))
        obj_points.append((np_, np_ + len(a.pos)))
        obj_is_robot.append(p.kind == KIND_ROBOT)
        obj_n_surface.append(int(a.vox_side_surf.any(axis=1).sum()))
        for v, t in enumerate(a.vox_type):
            if p.kind == KIND_ROBOT and t == H_ACT:
                act_springs.append((a.vox_sides[v, S_TOP] + ns_, a.vox_sides[v, S_BOT] + ns_))
                act_cells.append(a.vox_rc[v])
            elif p.kind == KIND_ROBOT and t == V_ACT:
                act_springs.append((a.vox_sides[v, S_LEFT] + ns_, a.vox_sides[v, S_RIGHT] + ns_))
                act_cells.append(a.vox_rc[v])
            if t == RIGID:
                rigid_sides.extend(int(s) + ns_ for s in a.vox_sides[v])
        np_ += len(a.pos)
        ns_ += len(a.spring_L0)
        nv_ += len(a.vox_type)

    def cat(xs, shape, dtype):
        return np.concatenate(xs).astype(dtype) if xs else np.zeros(shape, dtype=dtype)

    vox_surf = cat(vox_fields["surf"], (0, 4), bool)

    # --- terrain ----------------------------------------------------------------------------------
    tparts = [build_object(p.cells, p.x, p.y) for p in terrain]
    tpos, tvox_pts, tvox_surf, tvox_ab, static_points = [], [], [], [], []
    cell_tvox = np.full((height, width), -1, dtype=np.int64)
    incid: dict = {}
    ntp, ntv = 0, 0
    for p, a in zip(terrain, tparts):
        h = a.shape[0]
        surf_rows = np.flatnonzero(a.vox_side_surf.any(axis=1))
        tpos.append(a.pos)
        static_points.append((ntp, ntp + len(a.pos)))
        for v in surf_rows:  # only surface voxels take part in contact
            r, c = a.vox_rc[v]
            gx, gy = p.x + c, p.y + h - 1 - r
            cell_tvox[gy, gx] = ntv
            for slot, (dr, dc) in ((TL, (0, 0)), (TR, (0, 1)), (BR, (1, 1)), (BL, (1, 0))):
                vx, vy = p.x + c + dc, p.y + h - (r + dr)
                incid.setdefault(vy * (width + 1) + vx, []).append((ntv, slot))
            tvox_pts.append(a.vox_pts[v] + ntp)
            tvox_surf.append(a.vox_side_surf[v])
            tvox_ab.append(a.vox_side_ab[v] + ntp)
            ntv += 1
        ntp += len(a.pos)
    n_vert = (height + 1) * (width + 1)
    counts = np.zeros(n_vert + 1, dtype=np.int64)
    for key, items in incid.items():
        counts[key + 1] = len(items)
    vert_start = np.cumsum(counts)
    vert_items = np.zeros((max(int(vert_start[-1]), 0), 2), dtype=np.int64)
    for key, items in incid.items():
        vert_items[vert_start[key] : vert_start[key] + len(items)] = items

    return World(
        width=int(width),
        height=int(height),
        placements=checked,
        pos0=cat(pos0, (0, 2), np.float64),
        pinned=cat(pinned, (0,), bool),
        spring_ab=cat(spring_ab, (0, 2), np.int64),
        spring_L0=cat(L0, (0,), np.float64),
        spring_k=cat(K, (0,), np.float64),
        vox_pts=cat(vox_fields["pts"], (0, 4), np.int64),
        vox_sides=cat(vox_fields["sides"], (0, 4), np.int64),
        vox_side_surf=vox_surf,
        vox_side_ab=cat(vox_fields["ab"], (0, 4, 2), np.int64),
        vox_rc=cat(vox_fields["rc"], (0, 2), np.int64),
        vox_type=cat(vox_fields["type"], (0,), np.int64),
        vox_surface=vox_surf.any(axis=1) if len(vox_surf) else np.zeros(0, bool),
        obj_names=names[: len(moving)],
        obj_vox=np.array(obj_vox, dtype=np.int64).reshape(-1, 2),
        obj_points=np.array(obj_points, dtype=np.int64).reshape(-1, 2),
        obj_is_robot=np.array(obj_is_robot, dtype=bool),
        obj_n_surface=np.array(obj_n_surface, dtype=np.int64),
        act_springs=np.array(act_springs, dtype=np.int64).reshape(-1, 2),
        act_cells=np.array(act_cells, dtype=np.int64).reshape(-1, 2),
        rigid_sides=np.array(rigid_sides, dtype=np.int64),
        static_names=names[len(moving) :],
        static_points=np.array(static_points, dtype=np.int64).reshape(-1, 2),
        tpos=cat(tpos, (0, 2), np.float64),
        tvox_pts=np.array(tvox_pts, dtype=np.int64).reshape(-1, 4),
        tvox_side_surf=np.array(tvox_surf, dtype=bool).reshape(-1, 4),
        tvox_side_ab=np.array(tvox_ab, dtype=np.int64).reshape(-1, 4, 2),
        cell_tvox=cell_tvox,
        vert_start=vert_start,
        vert_items=vert_items,
    )
