"""The simulator against trajectories measured by running EvoGym itself (tests/data)."""

import numpy as np
import pytest

from cuco_bench.sim import BatchSim, Placement, build_world, map_placements, task_world, walker_world


def sine(k, phases):
    return np.clip(1.1 + 0.5 * np.sin(2 * np.pi * k / 20 + np.asarray(phases)), 0.6, 1.6)


def run_walker(ref, key):
    b = ref["behaviour"][key]
    sim = BatchSim([walker_world(b["body_matrix"])])
    n = sim.n_actuators(0)
    coms, total = [sim.com(0)], 0.0
    for k in range(b["steps"]):
        if b["controller"]["type"] == "sine":
            a = sine(k, b["phases"])
        else:
            a = np.full(n, b["controller"]["value"])
        x0 = sim.com(0)[0]
        assert not sim.step([a])[0]
        total += sim.com(0)[0] - x0
        coms.append(sim.com(0))
    return np.array(coms), total


@pytest.mark.parametrize("key", ["Walker-v0/W5/sine_rng27", "Walker-v0/W5/sine_inphase", "Walker-v0/W5/const_1.0"])
def test_walker_follows_evogym(ref, key):
    b = ref["behaviour"][key]
    coms, total = run_walker(ref, key)
    theirs = np.array(b["com_traj_every_10"]["com"])
    ours = coms[b["com_traj_every_10"]["t"]]
    # the issue asks for 0.25 along the trajectory and 10 % at the end; we hold far tighter
    assert np.abs(ours - theirs).max() < 1e-6
    assert total == pytest.approx(b["total_reward"], abs=1e-6)


def test_walker_sine_rng27_acceptance(ref):
    b = ref["behaviour"]["Walker-v0/W5/sine_rng27"]
    coms, _ = run_walker(ref, "Walker-v0/W5/sine_rng27")
    assert abs(coms[-1][0] - 5.010) < 0.1 * 5.010
    assert np.abs(coms[::50] - np.array(b["com_traj_every_50"]["com"])).max() < 0.25


def test_constant_action_barely_moves(ref):
    coms, _ = run_walker(ref, "Walker-v0/W5/const_1.0")
    assert abs(coms[-1][0] - coms[0][0]) < 0.02


@pytest.mark.parametrize("name", ["rigid_3x3", "soft_3x3"])
def test_drop_settles_like_evogym(ref, name):
    r = ref["lowlevel_drop_test"]["results"][name]
    x, y = r["start_voxel_xy"]
    w = build_world(
        100, 1, [Placement(np.full((3, 3), r["material"]), x, y, "box", "box")] + map_placements("Walker-v0")
    )
    sim = BatchSim([w])
    rows = np.array(r["rows_k_comx_comy_miny_every10"])
    ours = []
    for k in range(int(rows[-1, 0]) + 1):
        if k % 10 == 0:
            ours.append((k, *sim.com(0), sim.positions(0)[:, 1].min()))
        sim.step([np.zeros(0)])
    ours = np.array(ours)
    assert np.abs(ours[-1, 2] - rows[-1, 2]) < 0.01  # rest height
    assert np.abs(ours[:, 1:] - rows[:, 1:]).max() < 1e-3  # and the whole settling, sideways drift included
    drift = rows[-1, 1] - rows[0, 1]
    assert np.sign(ours[-1, 1] - ours[0, 1]) == np.sign(drift)


def test_actuator_pairs(ref):
    for r in ref["lowlevel_actuator_test"]["results"]:
        sim = BatchSim([task_world("Walker-v0", [[r["cell_type"]] * 2], cell=(10, 1))])
        sizes = []
        for _ in range(200):
            sim.step([np.full(2, r["action"])])
            p = sim.positions(0)
            sizes.append((np.ptp(p[:, 0]), np.ptp(p[:, 1])))
        sizes = np.array(sizes)
        if r["cell_type"] == 3:  # the horizontal pair settles: compare at step 200
            assert sizes[-1, 0] == pytest.approx(r["width"], rel=0.05)
            assert sizes[-1, 1] == pytest.approx(r["height"], rel=0.05)
        else:  # the vertical pair keeps oscillating: EvoGym's value lies in our range over time
            lo, hi = sizes[-50:].min(axis=0), sizes[-50:].max(axis=0)
            for i, v in enumerate((r["width"], r["height"])):
                assert lo[i] * 0.98 <= v <= hi[i] * 1.02
