"""Every task of EvoGym 2.0 against episodes recorded by running EvoGym itself (tests/data/evogym-tasks,
tools/evogym_reference/README.md): the same bodies under the same sine controllers, step by step.

Per recorded task and body: the reward, the robot's and every moving object's centre of mass agree
with EvoGym's to 1e-6 at every step before the step PARITY names (the whole episode where it names the
episode's length), the observations too (where they can: see ``observations_differ``), the episode ends
at the same step, and the total reward lies within 1 % of EvoGym's (or within the bound PARITY states,
with the reason). docs/validation.md, "All of EvoGym's tasks", has the table and the reasons.
"""

import json
from dataclasses import replace
from functools import cache
from pathlib import Path

import numpy as np
import pytest

from cuco_bench.envs import State, TaskBatch, VoxelTaskEnv, VoxelVectorEnv
from cuco_bench.registry import resolve_task

DATA = Path(__file__).parent / "data"
TASKS = DATA / "evogym-tasks"
TOL = 1e-6
REWARD_TOL = 0.01

# EvoGym's behaviour where a task leaves it to an option: UpStepper's flip termination (EvoGym's own
# rule; the paper's task has it off), the offset Catcher's random draw gave (0, 3), the goals
# BidirectionalWalker's drew (the recorder seeds Python's random with 0: README, "Randomness")
OPTIONS = {
    "UpStepper-v0": {"flip_termination": True},
    "Catcher-v0": {"offset": (0, 3)},
    "BidirectionalWalker-v0": {"goals": (47, 32, 44, 48, 33, 21, 28, 36, 35, 32, 49)},
}

# Why 1e-6 stops holding where it does, and why a total differs by more than 1 %
CHAOS = "chaos: an error of ~1e-15 grows step by step until it passes 1e-6"
EDGE = (
    "a point lands exactly on the edge between two voxels in EvoGym (voxel units, where the grid is exact) "
    "and a rounding error away from it here (0.1 length units): one contact here, two there"
)
START_THETA = (
    "EvoGym's orientation estimate of an object at rest at its start (t = 0) is not ours "
    "(up to 2e-3 rad; within 4e-6 from t = 1 on): Flipper's first reward reads it"
)

# env id -> {body: (how many steps from the start 1e-6 holds for, total reward bound or None for 1 %, reason)}
PARITY = {
    "Walker-v0": {"W5": (500, None, ""), "S100": (312, None, CHAOS)},
    "BridgeWalker-v0": {
        "W5": (25, None, EDGE + " (the sagging bridge's middle on its floor)"),
        "S101": (25, None, EDGE),
    },
    "BidirectionalWalker-v0": {
        "W5": (420, 0.16, CHAOS + "; after it the robot reaches a goal at another step, and the rest differs"),
        "S102": (920, None, CHAOS),
    },
    "Carrier-v0": {"W5": (500, None, ""), "S103": (237, None, CHAOS)},
    "Carrier-v1": {"W5": (253, None, CHAOS), "S104": (681, 0.025, CHAOS)},
    "Pusher-v0": {"W5": (500, None, ""), "S105": (500, None, "")},
    "Pusher-v1": {"W5": (600, None, ""), "S106": (600, None, "")},
    "Thrower-v0": {"W5": (300, None, ""), "S107": (88, None, CHAOS)},
    "Catcher-v0": {"W5": (400, None, ""), "S108": (400, None, "")},
    "BeamToppler-v0": {"W5": (614, 0.02, CHAOS), "S109": (1000, None, "")},
    "BeamSlider-v0": {"W5": (754, None, CHAOS), "S110": (324, None, CHAOS)},
    "Lifter-v0": {"W5": (300, None, ""), "S111": (300, None, "")},
    "Climber-v0": {"W5": (400, None, ""), "S112": (400, None, "")},
    "Climber-v1": {"W5": (600, None, ""), "S113": (600, None, "")},
    "Climber-v2": {"W5": (1000, None, ""), "S114": (281, 0.035, CHAOS)},
    "UpStepper-v0": {"W5": (216, None, ""), "S115": (174, None, CHAOS)},
    "DownStepper-v0": {"W5": (326, None, ""), "S116": (500, None, "")},
    "ObstacleTraverser-v0": {"W5": (265, None, ""), "S117": (503, 0.06, CHAOS)},
    "ObstacleTraverser-v1": {
        "W5": (502, None, CHAOS),
        "S118": (638, 1.7, CHAOS + "; after it the robot gets over an obstacle here that it does not get over there"),
    },
    "Hurdler-v0": {"W5": (239, None, ""), "S119": (355, None, CHAOS)},
    "PlatformJumper-v0": {"W5": (934, None, CHAOS), "S120": (410, None, "")},
    "GapJumper-v0": {"W5": (480, None, ""), "S121": (247, None, "")},
    "Traverser-v0": {
        "W5": (8, 0.1, EDGE + " (a loose block landing back on the pit's floor)"),
        "S122": (8, 0.015, EDGE + " (a loose block landing back on the pit's floor)"),
    },
    "CaveCrawler-v0": {"W5": (786, None, CHAOS), "S123": (158, None, CHAOS)},
    "AreaMaximizer-v0": {"W5": (600, None, ""), "S124": (600, None, "")},
    "AreaMinimizer-v0": {"W5": (600, None, ""), "S125": (600, None, "")},
    "WingspanMazimizer-v0": {"W5": (600, None, ""), "S126": (600, None, "")},
    "HeightMaximizer-v0": {"W5": (500, None, ""), "S127": (457, 0.05, CHAOS)},
    "Flipper-v0": {"W5": (197, 0.025, CHAOS + "; the total: " + START_THETA), "S128": (600, None, "")},
    "Jumper-v0": {"W5": (500, None, ""), "S129": (488, None, CHAOS)},
    "Balancer-v0": {"W5": (600, None, ""), "S130": (579, None, CHAOS)},
    "Balancer-v1": {"W5": (600, None, ""), "S131": (600, None, "")},
}
# tasks whose comparison starts after step 0, and the reason
FROM_STEP = {"Flipper-v0": (1, START_THETA)}


@cache
def recording(env_id):
    return json.loads((TASKS / f"{env_id}.json").read_text())


def cases():
    index = json.loads((TASKS / "index.json").read_text())
    return [(t, b) for t in index["task_order"] for b in index["tasks"][t]["bodies"]]


def sine(k, phases):
    return np.clip(1.1 + 0.5 * np.sin(2 * np.pi * k / 20.0 + phases), 0.6, 1.6)


@cache
def replay(env_id, body_name):
    """Our episode of the recorded one: per step the largest difference of reward and centres of mass,
    the total reward, the flags, and the observations at the steps EvoGym's full vectors were kept."""
    d = recording(env_id)
    ep = next(e for e in d["episodes"] if e["body"] == body_name)
    body = next(b for b in d["bodies"] if b["name"] == body_name)["matrix"]
    batch = TaskBatch(resolve_task(env_id), [body], **OPTIONS.get(env_id, {}))
    phases = np.array(ep["controller"]["phases"])
    moving = [n for n, o in ep["objects_com"].items() if not o["static"]]
    errors, rewards, obs = [], [], {0: batch.observations()[0]}
    for k in range(ep["steps"]):
        o, r, term, trunc, _ = batch.step(sine(k, phases)[None] - 1.0)  # the env gets a ratio minus 1
        e = max(abs(r[0] - ep["reward"][k]), np.abs(batch.state.com[0] - ep["robot_com"][k + 1]).max())
        for n in moving:
            e = max(e, np.abs(batch.state.objects[n].com[0] - ep["objects_com"][n]["com"][k + 1]).max())
        errors.append(e)
        rewards.append(r[0])
        if str(k + 1) in ep["observations"]["full"]:
            obs[k + 1] = o[0]
        if term[0] or trunc[0]:
            break
    return np.array(errors), float(sum(rewards)), (bool(term[0]), bool(trunc[0])), obs


def test_every_recorded_task_and_body_has_its_row():
    assert {(t, b) for t, rows in PARITY.items() for b in rows} == set(cases())
    for t in PARITY:
        assert resolve_task(t).world == t  # EvoGym's id is the task's gymnasium id, cuco_bench/<id>


@pytest.mark.parametrize("env_id, body", cases())
def test_the_task_follows_evogym(env_id, body):
    hold, bound, why = PARITY[env_id][body]
    first = FROM_STEP.get(env_id, (0, ""))[0]
    ep = next(e for e in recording(env_id)["episodes"] if e["body"] == body)
    errors, total, (term, trunc), _ = replay(env_id, body)
    # 1e-6 through the stated step, and the stated step is where it stops holding (or the episode's end)
    assert errors[first:hold].max(initial=0.0) < TOL, f"{env_id} {body}: {errors[first:hold].max()}"
    if hold < ep["steps"]:
        assert errors[hold] >= TOL, f"{env_id} {body}: 1e-6 holds past step {hold}; update PARITY"
        assert why, f"{env_id} {body}: PARITY names no reason"
    assert len(errors) == ep["steps"] and (term, trunc) == (ep["terminated"], ep["truncated"])
    rel = abs(total - ep["total_reward"]) / abs(ep["total_reward"])
    assert rel <= (bound or REWARD_TOL), f"{env_id} {body}: total {total} vs EvoGym's {ep['total_reward']}"
    if bound is not None:
        assert rel > REWARD_TOL, f"{env_id} {body}: within 1 % now ({rel:.2e}); drop the bound"
    check_observations(env_id, body, ep, errors)


def check_observations(env_id, body, ep, errors):
    """The flat observation has EvoGym's size, and EvoGym's values (to 1e-5: ours are float32) at every
    step EvoGym's full vector was kept, from t = 1 (t = 0: the orientation at rest) while the centres of
    mass agree to 1e-8 (velocities amplify an error of the positions)."""
    body_matrix = next(b for b in recording(env_id)["bodies"] if b["name"] == body)
    obs = replay(env_id, body)[3]
    batch = TaskBatch(resolve_task(env_id), [body_matrix["matrix"]], **OPTIONS.get(env_id, {}))
    assert obs[0].shape == tuple(body_matrix["obs_shape"])
    close = int(np.argmax(errors > 1e-8)) if (errors > 1e-8).any() else len(errors)
    for t, o in obs.items():
        if 1 <= t <= close:
            diff = observations_differ(env_id, batch, o, ep["observations"]["full"][str(t)])
            assert diff < 1e-5, f"{env_id} {body} t={t}: observations differ by {diff}"


def angle_parts(env_id, batch):
    """Which entries of the flat observation are orientations (those task_obs takes from a theta)."""
    st = batch.state
    nan = np.full_like(st.theta, np.nan)
    objects = {k: replace(o, theta=nan) for k, o in st.objects.items()}
    before, after = resolve_task(env_id).task_obs(replace(st, theta=nan, objects=objects))
    flags = (
        [np.isnan(a[0]) for a in before] + [np.zeros(2 * int(batch.n_pts[0]), bool)] + [np.isnan(a[0]) for a in after]
    )
    return np.concatenate(flags)


def observations_differ(env_id, batch, ours, theirs):
    """The largest difference of two flat observations but for the floor and ceiling views, whose windows'
    edges fall on terrain points while a symmetric body stands still (a rounding error decides there);
    an orientation counts modulo 2 pi, and not at all while the object has barely turned (both within
    0.01 of 0): EvoGym's estimate of an object at rest is not ours (up to 5e-3)."""
    cls = resolve_task(env_id)
    views = (2 * cls.floor_sight + 1 if cls.floor_sight else 0) + (
        2 * cls.ceiling_sight + 1 if cls.ceiling_sight else 0
    )
    n = len(theirs) - views
    a, b = np.asarray(ours[:n], dtype=np.float64), np.asarray(theirs[:n])
    d = np.abs(a - b)
    angle = angle_parts(env_id, batch)[:n]
    d[angle] = np.minimum(d[angle], np.abs(d[angle] - 2 * np.pi))
    at_rest = angle & (np.minimum(a % (2 * np.pi), 2 * np.pi - a % (2 * np.pi)) < 0.01)
    at_rest &= np.minimum(b % (2 * np.pi), 2 * np.pi - b % (2 * np.pi)) < 0.01
    d[at_rest] = 0.0
    return d.max(initial=0.0)


def test_the_task_world_files_are_evogym_s():
    """tasks/worlds/evogym holds EvoGym's world files byte for byte (the copy in tests/data is the record)."""
    ours = Path(__file__).resolve().parents[1] / "tasks" / "worlds" / "evogym"
    for f in (DATA / "evogym-worlds").glob("*.json"):
        assert (ours / f.name).read_bytes() == f.read_bytes(), f.name
    assert (ours / "LICENSE").read_bytes() == (DATA / "evogym-worlds" / "LICENSE").read_bytes()


def test_evogym_s_ids_name_their_own_versions():
    assert resolve_task("Pusher-v1").world == "Pusher-v1" and resolve_task("pusher-v0").world == "Pusher-v0"
    assert resolve_task("cuco_bench/Climber-v2").world == "Climber-v2" and resolve_task("climber").world == "Climber-v0"
    assert resolve_task("carrier_v1").world == "Carrier-v1" and resolve_task("Balancer-v1").world == "Balancer-v1"
    with pytest.raises(ValueError, match="unknown version of task walker in 'walker-v9'"):
        resolve_task("walker-v9")


W3 = np.array([[1, 1, 1], [3, 2, 3], [4, 0, 4]])


def test_catcher_draws_its_box_s_offset_at_every_reset():
    env = VoxelVectorEnv("catcher", [W3, W3])
    seen = set()
    for seed in range(6):
        env.reset(seed=seed)
        for i in range(2):
            p = next(p for p in env.batch.sim.worlds[i].placements if p.name == "package")
            assert -6 <= p.x - 21 <= 4 and 0 <= p.y - 41 <= 5
            seen.add((p.x, p.y))
    assert len(seen) > 3  # drawn, not fixed
    a, b = (VoxelVectorEnv("catcher", [W3]) for _ in range(2))
    a.reset(seed=7), b.reset(seed=7)
    assert np.array_equal(a.batch.sim.pos, b.batch.sim.pos)  # a seed gives the same episode
    fixed = TaskBatch(resolve_task("catcher"), [W3], offset=(0, 3))
    fixed.reset(seed=3)
    assert next(p for p in fixed.sim.worlds[0].placements if p.name == "package").y == 44
    with pytest.raises(ValueError, match=r"offset \(9, 0\) lies outside"):
        TaskBatch(resolve_task("catcher"), [W3], offset=(9, 0))
    assert issubclass(resolve_task("catcher"), VoxelTaskEnv)


def test_bidirectional_walker_draws_goals_as_evogym_does_and_resumes_with_them():
    batch = TaskBatch(resolve_task("bidirectional_walker"), [W3, W3])
    for _ in range(3):
        batch.reset(seed=11)
        m = batch.memory
        for i in range(2):
            goals = m["goals"][i, : m["count"][i]]
            walked = np.abs(np.diff(np.concatenate([[35], goals]))).cumsum()
            assert ((20 <= goals) & (goals < 50)).all() and walked[-1] >= 100 and (len(goals) == 1 or walked[-2] < 100)
    for _ in range(5):
        batch.step(np.zeros((2, 4)))
    saved = batch.state_dict()
    again = TaskBatch(resolve_task("bidirectional_walker"), [W3, W3])
    again.load_state_dict(saved)
    assert np.array_equal(again.observations(), batch.observations())
    assert all(np.array_equal(again.memory[k], batch.memory[k]) for k in batch.memory)


def test_flipper_counts_whole_turns():
    flipper = resolve_task("flipper")

    def s(theta, turns=0):
        st = State(np.array([[3.0, 0.3]]), np.zeros((1, 2)), np.array([theta]))
        st.memory = {"turns": np.array([turns])}
        return st

    prev, cur = s(6.2), s(0.1)  # counter-clockwise across 2 pi: one more turn
    r, _ = flipper.reward(prev, cur, {})
    assert cur.memory["turns"][0] == 1 and r[0] == pytest.approx(0.1 + 2 * np.pi - 6.2)
    prev, cur = s(0.1, 1), s(6.2, 1)
    r, _ = flipper.reward(prev, cur, {})
    assert cur.memory["turns"][0] == 0 and r[0] == pytest.approx(6.2 - 2 * np.pi - 0.1)
