import json
import math
from pathlib import Path

import numpy as np
import pytest

from cuco_bench.sim import BatchSim, Placement, build_object, build_world, walker_world
from cuco_bench.sim import constants as C

DATA = Path(__file__).parent / "data"


def test_corner_sharing_matches_evogym():
    # an example of docs/design.md, "The simulator" (shared corners): diagonal neighbours without a bridge keep two coincident points
    obj = build_object(np.array([[3, 3, 3], [3, 0, 3], [3, 3, 0]]), 0, 0)
    assert len(obj.pos) == 16
    coincident = len(obj.pos) - len(np.unique(obj.pos.round(9), axis=0))
    assert coincident == 1  # one grid vertex holds two points
    # W5 has EvoGym's 36 points (its flat observations are 2 * 36 + task obs long)
    w5 = [[1, 1, 1, 1, 1], [3, 3, 2, 3, 3], [3, 3, 2, 3, 3], [4, 4, 0, 4, 4], [4, 4, 0, 4, 4]]
    assert walker_world(w5).n_points == 36


@pytest.mark.parametrize("cells", [[[1]], [[3, 3]], [[2], [2]], [[1, 1], [1, 1]], [[3, 3, 3], [3, 0, 3], [3, 3, 3]]])
def test_spring_counts(cells):
    cells = np.array(cells)
    obj = build_object(cells, 0, 0)
    n = int((cells != 0).sum())
    shared = int(((cells[:, 1:] != 0) & (cells[:, :-1] != 0)).sum() + ((cells[1:] != 0) & (cells[:-1] != 0)).sum())
    assert len(obj.spring_L0) == 4 * n - shared + 2 * n
    assert np.allclose(sorted(set(np.round(obj.spring_L0, 12))), sorted({0.1, round(math.sqrt(0.02), 12)}))


def test_shared_side_takes_the_later_non_rigid_constant():
    obj = build_object(np.array([[2, 1]]), 0, 0)  # soft then rigid: the shared side stays soft
    assert obj.spring_k[obj.vox_sides[0, 1]] == C.K_SOFT_SIDE
    obj = build_object(np.array([[2, 3]]), 0, 0)  # soft then actuator: the actuator wins
    assert obj.spring_k[obj.vox_sides[0, 1]] == C.K_ACT_SIDE
    obj = build_object(np.array([[1, 1]]), 0, 0)
    assert obj.spring_k[obj.vox_sides[0, 1]] == C.K_RIGID_SIDE


def test_actuators_drive_their_sides():
    w = walker_world([[3, 4]])
    assert w.n_actuators == 2
    top, bot = w.vox_sides[0, 0], w.vox_sides[0, 2]
    left, right = w.vox_sides[1, 3], w.vox_sides[1, 1]
    assert w.act_springs.tolist() == [[top, bot], [left, right]]


def test_bottom_left_cell_goes_at_the_spawn_cell():
    w = walker_world([[3, 3], [0, 0]])  # empty bottom row: the robot starts one voxel up
    assert w.pos0[:, 1].min() == pytest.approx(0.2)
    assert w.pos0[:, 0].min() == pytest.approx(0.1)


def test_world_errors_name_the_problem():
    with pytest.raises(ValueError, match="overlaps"):
        build_world(10, 3, [Placement(np.array([[3, 3]]), 0, 0, "robot"), Placement(np.array([[5]]), 1, 0, "terrain")])
    with pytest.raises(ValueError, match="outside the world"):
        build_world(10, 3, [Placement(np.array([[3]]), -1, 0, "robot")])
    with pytest.raises(ValueError, match="disconnected"):
        walker_world([[3, 0, 3]])
    with pytest.raises(ValueError, match="at most one robot"):
        build_world(10, 3, [Placement(np.array([[3]]), 0, 0, "robot"), Placement(np.array([[3]]), 3, 0, "robot")])
    with pytest.raises(ValueError, match="only fixed"):
        build_world(10, 3, [Placement(np.array([[1]]), 0, 0, "terrain")])


def test_any_objects_by_name_static_or_moving_with_pinned_points():
    """A world of named objects: all-fixed ones are static terrain; the others move, their fixed voxels'
    points pinned; every object's points are found by its name."""
    bridge = np.array([[5, 2, 2, 5], [5, 0, 0, 5]])  # a soft bridge on two fixed pillars
    w = build_world(
        12,
        4,
        [
            Placement(np.array([[3, 3]]), 6, 2, "robot", "robot"),
            Placement(bridge, 0, 1, "object", "bridge"),
            Placement(np.array([[1]]), 9, 1, "object", "block"),
            Placement(np.full((1, 12), 5), 0, 0, "object", "ground"),
        ],
    )
    assert w.obj_names == ["robot", "bridge", "block"] and w.static_names == ["ground"]
    assert w.names == ["robot", "bridge", "block", "ground"]
    a, b = w.point_range("bridge")
    # the pillars' 12 points are pinned (those they share with the soft voxels too); the 2 points the
    # soft voxels share only with each other are not
    assert (b - a, w.pinned[a:b].sum()) == (14, 12) and not w.pinned[slice(*w.point_range("robot"))].any()
    assert w.point_range("ground") == (w.n_points, w.n_points + 26)
    with pytest.raises(KeyError, match="the world has no object 'beam'; its objects: robot, bridge, block, ground"):
        w.point_range("beam")
    with pytest.raises(ValueError, match="two objects of a world are named 'block'"):
        build_world(
            10,
            3,
            [Placement(np.array([[1]]), 0, 1, "object", "block"), Placement(np.array([[1]]), 3, 1, "object", "block")],
        )
    with pytest.raises(ValueError, match=r"object 'arm' holds actuators \(3, 4\): only the robot has them"):
        build_world(10, 3, [Placement(np.array([[3]]), 0, 1, "object", "arm")])


@pytest.mark.parametrize("case", sorted(json.loads((DATA / "evogym-pinned.json").read_text())["cases"]))
def test_objects_with_fixed_voxels_move_as_evogym_s(case):
    """Cantilevers and bridges anchored by fixed voxels, sagging onto their own or another object's floor,
    as EvoGym's simulator moved them (tools/evogym_reference/record_pinned.py): every point at every
    recorded step to 1e-9 (pinned points go back each substep; the rigid limits move them, the strain
    limits do not)."""
    ref = json.loads((DATA / "evogym-pinned.json").read_text())["cases"][case]
    objs = [Placement(np.array(o["structure_row0_top"]), o["x"], o["y"], "object", o["name"]) for o in ref["objects"]]
    sim = BatchSim([build_world(1, 1, objs)])
    last = max(int(t) for t in ref["points"])
    for t in range(last + 1):
        if t:
            sim.step([np.zeros(0)])
        for name, pts in ref["points"].get(str(t), {}).items():
            if name in sim.worlds[0].obj_names:
                assert np.abs(sim.positions(0, name) - np.array(pts).T).max() < 1e-9, f"{case} {name} at step {t}"
