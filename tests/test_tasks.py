"""The eight tasks: gymnasium's contract, observation layouts, rewards and terminations."""

import json
from pathlib import Path

import gymnasium
import numpy as np
import pytest

from cuco_bench.envs import ObjectState, State, TaskBatch, VoxelVectorEnv
from cuco_bench.registry import gym_id, resolve_task, task_names

W3 = np.array([[1, 1, 1], [3, 2, 3], [4, 0, 4]])
W5 = np.array([[1, 1, 1, 1, 1], [3, 3, 2, 3, 3], [3, 3, 2, 3, 3], [4, 4, 0, 4, 4], [4, 4, 0, 4, 4]])
# EvoGym's flat observation size for W5 in each of its tasks (the recordings of tests/data/evogym-tasks)
EVOGYM_INDEX = json.loads((Path(__file__).parent / "data" / "evogym-tasks" / "index.json").read_text())
EVOGYM_FLAT_W5 = {t: EVOGYM_INDEX["tasks"][t]["obs_shape"]["W5"][0] for t in EVOGYM_INDEX["task_order"]}


@pytest.mark.parametrize("task", task_names())
def test_check_env(task):
    """The conformance kit's task checks: gymnasium's check_env in both views, rendering, the map and
    the observation and action sizes at every curriculum size, step counts, the episode limit."""
    from cuco_bench.testing import check_task

    check_task(task)


def test_the_built_in_tasks_are_evogym_s_32():
    built_in = [
        resolve_task(t).world for t in task_names() if resolve_task(t).__module__.startswith("cuco_bench.tasks.")
    ]
    assert len(built_in) == 32 and set(built_in) == set(EVOGYM_FLAT_W5)


@pytest.mark.parametrize("task", sorted(EVOGYM_FLAT_W5))  # (a task plugin installed beside has no EvoGym size)
def test_flat_sizes_are_evogym_s(task):
    env = gymnasium.make(f"cuco_bench/{task}", body=W5)
    assert env.observation_space.shape == (EVOGYM_FLAT_W5[task],)
    obs, _ = env.reset()
    assert obs.shape == (EVOGYM_FLAT_W5[task],)


def test_names_resolve_to_the_same_task():
    cls = resolve_task("platform_jumper")
    for name in ("PlatformJumper", "PlatformJumper-v0", "cuco_bench/PlatformJumper-v0", "platform-jumper"):
        assert resolve_task(name) is cls
    with pytest.raises(ValueError, match="unknown task 'flyer'; valid tasks: walker, pusher"):
        resolve_task("flyer")


def test_flat_observation_layout():
    batch = TaskBatch(resolve_task("up_stepper"), [W5])
    obs = batch.observations()[0]
    s = batch.state
    assert np.allclose(obs[:2], s.vel[0]) and np.isclose(obs[2], s.theta[0])
    rel = batch.sim.positions(0, 0) - s.com[0]
    assert np.allclose(obs[3 : 3 + 36], rel[:, 0]) and np.allclose(obs[39:75], rel[:, 1])
    assert np.allclose(obs[75:], s.floor[0])
    # at rest on the first step: the COM is 0.25 above the floor at y = 0.1, beyond sight (0.5)? no: 0.25
    assert np.allclose(s.floor[0][5], s.com[0, 1] - 0.1, atol=1e-9)


def test_modular_observation_layout():
    body = np.array([[0, 3], [4, 1]])
    batch = TaskBatch(resolve_task("walker"), [body], obs_view="modular", design_shape=(3, 3))
    obs = batch.observations()
    tok, mask = obs["tokens"][0], obs["mask"][0]
    assert mask.tolist() == [1, 0, 1, 0, 0, 1, 1, 1, 1]  # cells (0,1), (1,0), (1,1) hold voxels
    assert np.all(tok[mask == 1] == 0)
    com = batch.state.com[0]
    corners = batch.sim.voxel_corners(0, 0)[0]  # voxel at (0, 1): TL, TR, BR, BL
    assert np.allclose(tok[1, :4], corners[[0, 1, 3, 2], 0] - com[0])
    assert np.allclose(tok[1, 4:8], corners[[0, 1, 3, 2], 1] - com[1])
    assert tok[1, 8] == 3 and tok[3, 8] == 4 and tok[4, 8] == 1
    assert np.allclose(obs["task"][0], batch.state.vel[0])


def test_modular_actions_drive_their_own_cells():
    body = np.array([[3, 1], [1, 4]])
    batch = TaskBatch(resolve_task("walker"), [body], obs_view="modular")
    a = np.zeros((1, 4))
    a[0, 0], a[0, 3], a[0, 1] = 0.5, -0.3, 0.9  # cell 1 is rigid: ignored
    assert np.allclose(batch.ratios(a), [1.5, 0.7])
    assert np.allclose(batch.ratios(np.full((1, 4), 5.0)), [1.6, 1.6])


def state(com=(0, 0), theta=0.0, box=(0, 0), n=1):
    package = ObjectState(np.tile(np.array(box, float), (n, 1)), np.zeros((n, 2)), np.zeros(n))
    return State(np.tile(np.array(com, float), (n, 1)), np.zeros((n, 2)), np.full(n, theta), {"package": package})


def test_rewards_on_constructed_situations():
    walker = resolve_task("walker")
    r, d = walker.reward(state((9.85, 0.3)), state((9.95, 0.3)), {})
    assert r[0] == pytest.approx(0.1 + 1.0) and d[0]
    r, d = walker.reward(state((5.0, 0.3)), state((5.1, 0.3)), {})
    assert r[0] == pytest.approx(0.1) and not d[0]
    pj = resolve_task("platform_jumper")
    r, d = pj.reward(state((3.0, 0.5)), state((3.1, 0.35)), {})
    assert r[0] == pytest.approx(0.1 - 3.0) and d[0]
    r, d = pj.reward(state((3.0, 0.5)), state((3.0, 0.35), theta=np.pi), {})
    assert r[0] == pytest.approx(-6.0) and d[0]
    up = resolve_task("up_stepper")
    r, d = up.reward(state((6.8, 1)), state((7.0, 1)), {"flip_termination": False})
    assert r[0] == pytest.approx(0.2 + 2.0) and d[0]
    r, d = up.reward(state((3, 1)), state((3, 1), theta=np.pi), {"flip_termination": False})
    assert r[0] == 0 and not d[0]
    r, d = up.reward(state((3, 1)), state((3, 1), theta=np.pi), {"flip_termination": True})
    assert r[0] == -3 and d[0]
    climber = resolve_task("climber")
    r, d = climber.reward(state((0.3, 8.55)), state((0.3, 8.65)), {})
    assert r[0] == pytest.approx(1.1) and d[0]
    jumper = resolve_task("jumper")
    r, d = jumper.reward(state((1, 1)), state((1.1, 1.2)), {})
    assert r[0] == pytest.approx(10 * 0.2 - 5 * 0.1) and not d[0]
    thrower = resolve_task("thrower")
    r, _ = thrower.reward(state((0.5, 0), box=(1, 0)), state((0.6, 0), box=(1.5, 0)), {})
    assert r[0] == pytest.approx(0.5 - 0.025)
    r, _ = thrower.reward(state((-0.5, 0), box=(1, 0)), state((-0.6, 0), box=(1.5, 0)), {})
    assert r[0] == pytest.approx(0.5 - 0.025)
    pusher = resolve_task("pusher")
    r, _ = pusher.reward(state((1, 0.3), box=(2, 0.1)), state((1.1, 0.3), box=(2.2, -0.1)), {})
    assert r[0] == pytest.approx(0.5 * 0.1 + 0.75 * 0.2 - 0.1 + 10 * -0.2)
    lifter = resolve_task("lifter")
    r, _ = lifter.reward(state((0.5, 0.25), box=(0.6, 0.2)), state((0.5, 0.35), box=(0.55, 0.3)), {})
    assert r[0] == pytest.approx(10 * 0.1 + 10 * 0.05)  # robot rose above 0.3: no robot term
    r, _ = lifter.reward(state((0.5, 0.2), box=(0.55, 0.2)), state((0.5, 0.25), box=(0.55, 0.2)), {})
    assert r[0] == pytest.approx(20 * 0.05)


def test_walker_goal_in_the_simulator(ref):
    env = gymnasium.make(gym_id("walker"), body=W5).unwrapped
    env.reset()
    sl = env.sim.object_slice(0, 0)
    env.sim.pos[sl, 0] += 9.7 - env.batch.state.com[0, 0]  # carried to just short of the line
    env.batch.state = env.batch._observe()
    phases = np.array(ref["behaviour"]["Walker-v0/W5/sine_rng27"]["phases"])
    total, done, n = 0.0, False, 0
    while not done and n < 300:  # EvoGym's best sine gait walks right at about 0.01 per step
        a = np.clip(1.1 + 0.5 * np.sin(2 * np.pi * n / 20 + phases), 0.6, 1.6) - 1.0
        _, r, done, trunc, _ = env.step(a)
        total, n = total + r, n + 1
    assert done and not trunc
    assert total == pytest.approx(env.batch.state.com[0, 0] - 9.7 + 1.0)  # the +1 comes once


def test_unstable_step_costs_exactly_three():
    env = gymnasium.make(gym_id("pusher"), body=W5).unwrapped
    env.reset()
    env.step(np.zeros(16))
    sl = env.sim.object_slice(0, 0)
    env.sim.pos[sl] = env.sim.pos[sl] * 0.2 + env.sim.com(0, 0) * 0.8  # fold the robot onto itself
    env.batch.state = env.batch._observe()
    _, r, term, trunc, info = env.step(np.zeros(16))
    assert r == -3.0 and term and not trunc and info["unstable"]


def test_truncation_at_the_episode_limit():
    env = gymnasium.make(gym_id("thrower"), body=W3)
    env.reset()
    for k in range(300):
        _, _, term, trunc, _ = env.step(np.zeros(4, dtype=np.float32))
        assert not term
        assert trunc == (k == 299)


def test_vector_env_autoreset_same_step():
    bodies = [W3, np.array([[3, 3, 3], [1, 0, 1], [4, 4, 4]]), np.array([[0, 3, 0], [3, 2, 3], [4, 4, 4]])]
    venv = VoxelVectorEnv("thrower", bodies, obs_view="modular")
    obs, _ = venv.reset()
    first = obs["tokens"].copy()
    rng = np.random.default_rng(0)
    for _k in range(300):
        obs, r, term, trunc, info = venv.step(rng.uniform(-1, 1, (3, 9)))
    assert trunc.all() and not term.any()
    assert info["_final_obs"].all()
    assert not np.allclose(info["final_obs"][0]["tokens"], first[0])  # the robot had moved
    assert np.allclose(obs["tokens"], first)  # and is back at the start
    assert venv.env_steps == 900
    obs, r, term, trunc, info = venv.step(np.zeros((3, 9)))
    assert "final_obs" not in info


def test_vector_env_matches_single_envs():
    bodies = [W3, np.array([[3, 3, 3], [1, 0, 1], [4, 4, 4]])]
    venv = VoxelVectorEnv("walker", bodies, obs_view="modular")
    singles = [gymnasium.make(gym_id("walker"), body=b, obs_view="modular").unwrapped for b in bodies]
    venv.reset()
    for s in singles:
        s.reset()
    rng = np.random.default_rng(1)
    for _ in range(40):
        a = rng.uniform(-1, 1, (2, 9))
        obs, r, *_ = venv.step(a)
        for i, s in enumerate(singles):
            o, ri, *_ = s.step(a[i])
            assert ri == r[i] and np.array_equal(o["tokens"], obs["tokens"][i])


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(body=np.full((7, 7), 3)), r"larger than the 5x5"),
        (dict(body=[[3, 0, 3]]), "disconnected"),
        (dict(body=[[1, 2]]), "no actuator"),
        (dict(body=W3, obs_view="pixels"), "obs_view 'pixels' is not valid; valid views: flat, modular"),
        (dict(body=W3, jump=True), "has no option 'jump'"),
    ],
)
def test_bad_env_arguments(kwargs, message):
    with pytest.raises(ValueError, match=message):
        gymnasium.make(gym_id("climber"), **kwargs)


def test_wrong_action_shape():
    env = gymnasium.make(gym_id("walker"), body=W3).unwrapped
    env.reset()
    with pytest.raises(ValueError, match=r"expected actions of shape \(1, 4\), got \(1, 5\)"):
        env.step(np.zeros(5))


def test_a_third_party_task_brings_its_own_world(tmp_path, monkeypatch):
    """A task outside this repository names its world, and its map is read from its own package."""
    import json
    import sys

    pkg = tmp_path / "my_tasks"
    (pkg / "worlds").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    world = {
        "name": "Hopper-v0",
        "width": 30,
        "height": 3,
        "robot_cell": [2, 1],
        "legend": {},
        "objects": [{"name": "ground", "kind": "terrain", "x": 0, "y": 0, "rows": ["#" * 30]}],
    }
    (pkg / "worlds" / "Hopper-v0.json").write_text(json.dumps(world))
    (pkg / "hopper.py").write_text(
        "from cuco_bench.tasks.walker import Walker\n\nclass Hopper(Walker):\n    world = 'Hopper-v0'\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    from my_tasks.hopper import Hopper

    env = VoxelVectorEnv(Hopper, [W3])
    assert env.batch.sim.worlds[0].width == 30  # its own map, not Walker's 100 cells
    obs, _ = env.reset(seed=0)
    obs, r, *_ = env.step(np.zeros(env.action_space.shape))
    assert np.isfinite(r).all()
    monkeypatch.setattr(Hopper, "world", "Nowhere-v0")
    with pytest.raises(ValueError, match="world 'Nowhere-v0' has no map file .*Nowhere-v0.json"):
        VoxelVectorEnv(Hopper, [W3])
    sys.modules.pop("my_tasks.hopper", None)
    sys.modules.pop("my_tasks", None)


def test_the_state_holds_every_object_by_its_name():
    batch = TaskBatch(resolve_task("pusher"), [W5, W3], obs_view="modular", design_shape=(5, 5))
    s = batch.state
    assert list(s.objects) == ["package", "ground"] and resolve_task("pusher").moving_objects() == ["package"]
    for i in range(2):
        assert np.array_equal(s.objects["package"].com[i], batch.sim.com(i, "package"))
        assert np.array_equal(s.objects["package"].points(i), batch.sim.positions(i, "package"))
        assert np.array_equal(s.robot.points(i), batch.sim.positions(i, 0))
        assert np.array_equal(s.objects["ground"].vel[i], [0.0, 0.0])
    assert np.isclose(s.objects["ground"].com[0, 1], 0.05)
