"""Physics invariants of the simulator, independent of EvoGym's numbers."""

import numpy as np
import pytest

from cuco_bench.sim import BatchSim, Placement, build_world, map_placements, walker_world
from cuco_bench.sim import constants as C
from cuco_bench.sim.kernels import BIN_MIN_PAIRS

STEP = C.DT * C.SUBSTEPS
W5 = [[1, 1, 1, 1, 1], [3, 3, 2, 3, 3], [3, 3, 2, 3, 3], [4, 4, 0, 4, 4], [4, 4, 0, 4, 4]]


def box_world(material=1, y=30, terrain=True, x=10):
    objs = [Placement(np.full((2, 2), material), x, y, "box")]
    return build_world(40, 1, objs + (map_placements("Walker-v0") if terrain else []))


def test_free_fall_accelerates_at_g_less_drag():
    sim = BatchSim([box_world(y=40)])
    y0 = sim.com(0)[1]
    for _ in range(10):
        sim.step([np.zeros(0)])
    t = 10 * STEP
    c = C.DRAG / C.MASS  # v' = -g - c v: y(t) = y0 - g/c (t - (1 - exp(-c t)) / c)
    expected = y0 - C.GRAVITY / c * (t - (1 - np.exp(-c * t)) / c)
    assert sim.com(0)[1] == pytest.approx(expected, abs=1e-9)
    assert sim.com_velocity(0)[1] == pytest.approx(-C.GRAVITY / c * (1 - np.exp(-c * t)), rel=1e-9)


@pytest.mark.parametrize("material", [1, 2])
def test_dropped_passive_body_comes_to_rest(material):
    sim = BatchSim([box_world(material, y=3)])
    speeds = []  # COM speed over windows of 10 steps (contact chatters at the point level, as in EvoGym)
    for _ in range(60):
        c0 = sim.com(0)
        sim.step([np.zeros(0)], n_steps=10)
        speeds.append(np.linalg.norm(sim.com(0) - c0) / (10 * STEP))
    assert max(speeds[-10:]) < 0.02 * max(speeds)
    assert sim.positions(0)[:, 1].min() == pytest.approx(0.1, abs=0.005)


@pytest.mark.parametrize("terrain", [True, False])
def test_hard_drop_does_not_tunnel(terrain):
    # from 6 units up (impact at about 36 units/s) onto the one-voxel floor, or onto the ground plane
    sim = BatchSim([box_world(1, y=60, terrain=terrain, x=50)])
    floor = 0.1 if terrain else 0.0
    lowest = np.inf
    for _ in range(1500):
        sim.step([np.zeros(0)])
        lowest = min(lowest, sim.positions(0)[:, 1].min())
    assert lowest > floor - 0.05
    assert sim.positions(0)[:, 1].min() == pytest.approx(floor, abs=0.01)


def actions(k, n):
    return 1.1 + 0.5 * np.sin(2 * np.pi * k / 20 + np.arange(n))


def test_same_actions_same_trajectory_bit_for_bit():
    runs = []
    for _ in range(2):
        sim = BatchSim([walker_world(W5)])
        for k in range(100):
            sim.step([actions(k, 16)])
        runs.append((sim.pos.copy(), sim.vel.copy()))
    assert np.array_equal(runs[0][0], runs[1][0]) and np.array_equal(runs[0][1], runs[1][1])


def test_reset_restores_the_initial_state():
    sim = BatchSim([walker_world(W5)])
    first = []
    for k in range(30):
        sim.step([actions(k, 16)])
        first.append(sim.com(0))
    sim.reset()
    for k in range(30):
        sim.step([actions(k, 16)])
        assert np.array_equal(sim.com(0), first[k])


def test_batched_equals_one_at_a_time():
    bodies = [W5, [[3, 3], [4, 4]], [[1, 3, 1], [4, 0, 4]]]
    worlds = [walker_world(b) for b in bodies] + [box_world(2, y=3)]
    batch = BatchSim(worlds)
    singles = [BatchSim([w]) for w in worlds]
    for k in range(60):
        acts = [actions(k, batch.n_actuators(i)) for i in range(batch.n_worlds)]
        batch.step(acts)
        for i, s in enumerate(singles):
            s.step([acts[i]])
    for i, s in enumerate(singles):
        assert np.array_equal(batch.positions(i), s.positions(0))
        assert np.array_equal(batch.velocities(i), s.velocities(0))


def test_threads_are_chosen_from_the_work_and_change_no_number():
    import numba

    from cuco_bench.sim.batch import PARALLEL_MIN_WORK

    worlds = [walker_world(W5), walker_world([[3, 3], [4, 4]]), box_world(2, y=3)]
    small = BatchSim(worlds)
    assert not small.uses_threads(1)  # an environment step of three worlds: the calling thread
    assert small.uses_threads(PARALLEL_MIN_WORK) == (numba.get_num_threads() > 1)
    runs = []
    for parallel in (False, True, None):
        sim = BatchSim(worlds)
        sim.parallel = parallel
        for k in range(40):
            sim.step([actions(k, sim.n_actuators(i)) for i in range(sim.n_worlds)], n_steps=1 + k % 3)
        runs.append((sim.pos.copy(), sim.vel.copy(), sim.vtrue.copy()))
    for other in runs[1:]:
        for a, b in zip(runs[0], other):
            assert np.array_equal(a, b)


def test_bad_actions_get_clear_errors():
    sim = BatchSim([walker_world(W5)])
    with pytest.raises(ValueError, match=r"shape \(16,\)"):
        sim.step([np.ones(3)])
    with pytest.raises(ValueError, match="one action array per world"):
        sim.step([np.ones(16), np.ones(16)])
    with pytest.raises(ValueError, match="finite"):
        sim.step([np.full(16, np.nan)])


def test_instability_reverts_the_step():
    sim = BatchSim([walker_world(W5)])
    sim.step([np.ones(16)])
    # fold the body onto itself: every voxel's box now overlaps every other's
    a, b = sim._point_range(0)
    sim.pos[a:b] = sim.pos[a:b] * 0.2 + sim.com(0) * 0.8
    before = sim.positions(0)
    assert sim.step([np.ones(16)])[0]
    assert np.array_equal(sim.positions(0), before)


def test_replace_world_keeps_the_others():
    sim = BatchSim([walker_world(W5), walker_world([[3, 3]])])
    for k in range(10):
        sim.step([actions(k, 16), actions(k, 2)])
    keep = sim.positions(0)
    sim.replace_world(1, walker_world([[4, 4, 4]]))
    assert np.array_equal(sim.positions(0), keep)
    assert sim.n_actuators(1) == 3
    sim.step([actions(0, 16), actions(0, 3)])


@pytest.mark.parametrize("angle", [0.3, 1.0, 2.5])
def test_orientation_reads_rotations(angle):
    from cuco_bench.sim import orientation

    p0 = walker_world(W5).pos0
    c = p0.mean(axis=0)
    for a, expected in ((angle, angle), (-angle, 2 * np.pi - angle)):  # counter-clockwise, clockwise
        rot = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
        p = (p0 - c) @ rot.T + c + 0.7
        assert orientation(p, p0) == pytest.approx(expected, abs=1e-5)


def slab_world():
    """Two soft slabs big enough to be binned, dropped on each other and on the Walker's ground, and a robot."""
    slabs = [
        Placement(np.full((3, 30), 2), 5, 8, "object", "low"),
        Placement(np.full((3, 30), 2), 12, 14, "object", "high"),
    ]
    robot = Placement(np.array(W5), 60, 1, "robot")
    return build_world(100, 20, slabs + [robot] + map_placements("Walker-v0"))


@pytest.mark.parametrize("nan_at", [None, 80])
def test_binning_the_voxels_of_big_objects_changes_no_number(nan_at):

    binned, every_pair = BatchSim([slab_world()]), BatchSim([slab_world()])
    every_pair.contact_bins = np.zeros(0, dtype=np.int64)  # no scratch: every pair of voxels is tested
    nsurf = binned.obj_nsurf
    assert nsurf[1] * nsurf[2] >= BIN_MIN_PAIRS and nsurf[0] * nsurf[1] < BIN_MIN_PAIRS  # both kinds run
    touched = False
    for k in range(120):
        if k == nan_at:  # a NaN point: its boxes cannot be binned, and the pairs are tested one by one
            for sim in (binned, every_pair):
                sim.pos[sim.object_slice(0, 1).start + 7] = np.nan
        a = [actions(k, binned.n_actuators(0))]
        assert np.array_equal(binned.step(a), every_pair.step(a))
        assert np.array_equal(binned.pos, every_pair.pos, equal_nan=True)
        assert np.array_equal(binned.vel, every_pair.vel, equal_nan=True)
        low, high = binned.positions(0, 1), binned.positions(0, 2)
        touched = touched or high[:, 1].min() < low[:, 1].max()
    assert touched  # the upper slab came down onto the lower one
