"""EvoGym's own world files read directly (cuco_bench.sim.evogym_files), checked against what EvoGym built
in the recordings of tests/data/evogym-tasks."""

import dataclasses
import json
import shutil
import sys
from functools import cache
from pathlib import Path

import numpy as np
import pytest

from cuco_bench.envs import VoxelVectorEnv
from cuco_bench.sim import build_object, load_map, task_world
from cuco_bench.sim.evogym_files import read_evogym_object, read_evogym_world
from cuco_bench.sim.maps import map_placements

DATA = Path(__file__).parent / "data"
WORLDS = DATA / "evogym-worlds"
TASKS = DATA / "evogym-tasks"
WORLD_FILES = sorted(p.name for p in WORLDS.glob("*.json"))
RECORDED = sorted(p.stem for p in TASKS.glob("*-v*.json"))
PAPER = [
    "Walker-v0",
    "Pusher-v0",
    "UpStepper-v0",
    "Jumper-v0",
    "PlatformJumper-v0",
    "Thrower-v0",
    "Climber-v0",
    "Lifter-v0",
]
W5 = [[1, 1, 1, 1, 1], [3, 3, 2, 3, 3], [3, 3, 2, 3, 3], [4, 4, 0, 4, 4], [4, 4, 0, 4, 4]]


@cache
def recording(env_id):
    return json.loads((TASKS / f"{env_id}.json").read_text())


def test_every_world_file_is_here():
    assert len(WORLD_FILES) == 33 and len(RECORDED) == 32


@pytest.mark.parametrize("name", WORLD_FILES)
def test_each_world_file_parses(name):
    raw = json.loads((WORLDS / name).read_text())
    m = read_evogym_world(WORLDS / name)
    assert [o["name"] for o in m["objects"]] == list(raw["objects"])  # the file's order
    assert (m["width"], m["height"], m["robot_cell"]) == (raw["grid_width"], raw["grid_height"], None)
    for o in m["objects"]:
        cells = np.array(o["cells"])
        assert int((cells != 0).sum()) == len(raw["objects"][o["name"]]["indices"])
        # the bounding box is tight: its first and last rows and columns hold voxels
        assert cells[0].any() and cells[-1].any() and cells[:, 0].any() and cells[:, -1].any()


def world_objects(env_id, episode) -> dict:
    """name -> (cells, x, y) of every object of the recorded episode's world, read from EvoGym's files:
    the task's world file, plus the templates its code places (matched by their structure) and the robot."""
    d = recording(env_id)
    built = episode["world_built"]["objects"]
    objs = {
        o["name"]: (np.array(o["cells"]), o["x"], o["y"])
        for o in read_evogym_world(WORLDS / d["world_file"])["objects"]
    }
    templates = [WORLDS / f for f in d["json_files"] if f != d["world_file"]]
    for o in built:
        if o["name"] in objs:
            cells, x, y = objs[o["name"]]
            assert [x, y] == o["pos_bottom_left_voxel"] and cells.tolist() == o["structure_row0_top"]
        elif o["name"] == "robot":
            objs["robot"] = (np.array(o["structure_row0_top"]), *o["pos_bottom_left_voxel"])
        else:
            x, y = o["pos_bottom_left_voxel"]
            found = [read_evogym_object(t, o["name"], x, y) for t in templates]
            found = [t for t in found if t["cells"] == o["structure_row0_top"]]
            assert found, f"{env_id}: no template file holds {o['name']}'s structure"
            objs[o["name"]] = (np.array(found[0]["cells"]), found[0]["x"], found[0]["y"])
    return objs


@pytest.mark.parametrize("env_id", RECORDED)
def test_starting_points_are_evogym_s(env_id):
    """Every object's points (positions and order) at t = 0, as EvoGym's simulator returned them."""
    for episode in recording(env_id)["episodes"]:
        objs = world_objects(env_id, episode)
        assert set(episode["initial_points"]) == set(objs)
        for name, pts in episode["initial_points"].items():
            ours = build_object(*objs[name]).pos
            ref = np.array(pts).T
            assert ours.shape == ref.shape, f"{env_id} {name}: {len(ours)} points, EvoGym {len(ref)}"
            assert np.abs(ours - ref).max() < 1e-9, f"{env_id} {name}"


def assert_same_world(a, b, what):
    for f in dataclasses.fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if f.name == "placements":
            assert [(p.name, p.x, p.y, p.cells.tolist()) for p in x] == [
                (p.name, p.x, p.y, p.cells.tolist()) for p in y
            ]
        elif isinstance(x, np.ndarray):
            assert x.dtype == y.dtype and x.shape == y.shape and np.array_equal(x, y), f"{what}: {f.name} differs"
        else:
            assert x == y, f"{what}: {f.name} {x} != {y}"


@pytest.mark.parametrize("name", PAPER)
def test_the_paper_s_worlds_from_evogym_s_files_are_the_project_s(name):
    """The eight worlds of the project's maps (tasks/worlds) and of EvoGym's files build the same arrays."""
    cell = load_map(name)["robot_cell"]
    bodies = [W5] + [b["matrix"] for b in recording(name)["bodies"]] + [[[3, 3], [0, 4]]]
    for body in bodies:
        ours = task_world(name, body)
        theirs = task_world(str(WORLDS / f"{name}.json"), body, cell=cell)
        assert_same_world(ours, theirs, name)
        assert_same_world(ours, task_world(WORLDS / f"{name}.json", body, cell=cell), name)


def test_a_path_without_a_robot_cell_asks_for_one():
    with pytest.raises(ValueError, match=r"has no robot cell .*give cell=\(x, y\)"):
        task_world(str(WORLDS / "Walker-v0.json"), W5)


def test_a_template_is_placed_and_renamed():
    o = read_evogym_object(WORLDS / "rigid_2x2.json", "block_7", 24, 4)
    assert (o["name"], o["x"], o["y"], o["cells"]) == ("block_7", 24, 4, [[1, 1], [1, 1]])
    with pytest.raises(ValueError, match="holds 2 objects; a template holds one"):
        read_evogym_object(WORLDS / "Pusher-v0.json")


def write(tmp_path, data, name="Bad.json"):
    path = tmp_path / name
    path.write_text(data if isinstance(data, str) else json.dumps(data))
    return path


def good():
    return {
        "grid_width": 3,
        "grid_height": 2,
        "objects": {"a": {"indices": [0, 1], "types": [5, 5], "neighbors": {"0": [1], "1": [0]}}},
    }


def broken(change):
    d = good()
    change(d)
    return d


@pytest.mark.parametrize(
    "data, message",
    [
        ("{", "is not valid JSON: Expecting property name .* at line 1, column 2"),
        (broken(lambda d: d.pop("grid_width")), "has no 'grid_width'"),
        (broken(lambda d: d.update(grid_height=0)), "grid_height must be an integer >= 1, got 0"),
        (broken(lambda d: d.update(objects={})), "objects must map each object's name"),
        (broken(lambda d: d["objects"]["a"].pop("types")), r"objects\['a'\] has no 'types'"),
        (broken(lambda d: d["objects"]["a"].update(types=[5])), r"objects\['a'\].types must be a list as long"),
        (broken(lambda d: d["objects"]["a"].update(indices=[0, 6])), r"objects\['a'\].indices\[1\] = 6 lies outside"),
        (broken(lambda d: d["objects"]["a"].update(indices=[0, 0])), r"objects\['a'\].indices lists cell 0 twice"),
        (broken(lambda d: d["objects"]["a"].update(types=[5, 3])), r"types\[1\] = 3 is an actuator"),
        (broken(lambda d: d["objects"]["a"].update(types=[5, 7])), r"types\[1\] = 7 is not a voxel type"),
        (broken(lambda d: d["objects"]["a"]["neighbors"].pop("1")), r"neighbors has no entry for cell 1"),
        (
            broken(lambda d: d["objects"]["a"]["neighbors"].update({"0": []})),
            r"neighbors\['0'\] = \[\] must list exactly the object's cells beside cell 0, \[1\]",
        ),
        (
            broken(lambda d: d["objects"].update(b={"indices": [1], "types": [2], "neighbors": {"1": []}})),
            r"objects 'a' and 'b' overlap at cell \(1, 0\)",
        ),
        ('{"grid_width": 3, "grid_height": 2, "objects": {"a": {}, "a": {}}}', "the key 'a' appears twice"),
        (
            broken(lambda d: d["objects"]["a"].update(indices=[0, 2], neighbors={"0": [], "2": []})),
            r"objects\['a'\]'s cells form 2 separate pieces",
        ),
    ],
)
def test_a_malformed_world_file_is_one_line_naming_the_file_and_field(tmp_path, data, message):
    path = write(tmp_path, data)
    with pytest.raises(ValueError, match=message) as exc:
        read_evogym_world(path)
    assert str(path) in str(exc.value) and "\n" not in str(exc.value)


def test_a_task_reads_an_evogym_world_file_beside_its_module(tmp_path, monkeypatch):
    """A third-party task names an EvoGym world file as its world_file and its robot cell."""
    pkg = tmp_path / "my_evogym_tasks"
    (pkg / "worlds").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    shutil.copy(WORLDS / "Hurdler-v0.json", pkg / "worlds" / "Hurdler-v0.json")
    (pkg / "hurdles.py").write_text(
        "from cuco_bench.tasks.walker import Walker\n\n"
        "class Hurdles(Walker):\n    world = 'Hurdles-v0'\n    world_file = 'worlds/Hurdler-v0.json'\n"
        "    robot_cell = (2, 4)\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    from my_evogym_tasks.hurdles import Hurdles

    env = VoxelVectorEnv(Hurdles, [W5])
    assert (env.batch.sim.worlds[0].width, env.batch.sim.worlds[0].height) == (70, 9)
    assert [p.name for p in map_placements(Hurdles.world_map())] == ["ground"]
    env.reset(seed=0)
    _, r, *_ = env.step(np.zeros(env.action_space.shape))
    assert np.isfinite(r).all()
    monkeypatch.setattr(Hurdles, "robot_cell", None)
    with pytest.raises(ValueError, match=r"names no robot cell .* set the task's robot_cell"):
        VoxelVectorEnv(Hurdles, [W5])
    sys.modules.pop("my_evogym_tasks.hurdles", None)
    sys.modules.pop("my_evogym_tasks", None)
