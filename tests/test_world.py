import math

import numpy as np
import pytest

from cuco_bench.sim import Placement, build_object, build_world, walker_world
from cuco_bench.sim import constants as C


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
