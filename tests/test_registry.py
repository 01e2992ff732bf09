"""The registry as a plugin's author meets it: a third-party package's entry points (a task under a
hyphenated name, a task whose map was not shipped, an entry point that cannot be imported, the suite's
loops over every plugin with a third-party algorithm and task beside the built-ins), made as a package
with its dist-info in a temporary folder on ``sys.path``, as pip would install it."""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

import pytest
from cli_calls import one_error_line
from small_runs import plan

from cuco_bench import registry
from cuco_bench.cli import main
from cuco_bench.jobs import Job, RunOptions, job_config, plan_jobs
from cuco_bench.runner import run_job
from cuco_bench.scales import SCALES
from cuco_bench.testing import check_task

WALKER_MAP = Path(__file__).resolve().parents[1] / "tasks" / "worlds" / "Walker-v0.json"

HURDLES = '''
from dataclasses import dataclass

from cuco_bench.algorithm import AlgoConfig, Algorithm
from cuco_bench.tasks.walker import Walker


class LowHurdler(Walker):
    """Walker's world under another name: a third-party task."""

    world = "LowHurdler-v0"


@dataclass
class CoinConfig(AlgoConfig):
    flips: int = 2  # bodies drawn a step


class CoinFlipper(Algorithm):
    """A third-party algorithm of settings of its own (no population, no PPO)."""

    Config = CoinConfig
'''


def install_fake(root: Path, tasks: dict, algorithms: dict = None, with_map: bool = True) -> None:
    """A package ``fakepkg`` (module ``fakepkg.hurdles``) with entry points, installed into ``root``."""
    pkg = root / "fakepkg"
    pkg.mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "hurdles.py").write_text(HURDLES)
    if with_map:
        (pkg / "worlds").mkdir()
        shutil.copy(WALKER_MAP, pkg / "worlds" / "LowHurdler-v0.json")
    info = root / "fakepkg-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: fakepkg\nVersion: 0.1\n")
    groups = [("cuco_bench.tasks", tasks), ("cuco_bench.algorithms", algorithms or {})]
    (info / "entry_points.txt").write_text(
        "".join(
            f"[{g}]\n" + "".join(f"{k} = {v}\n" for k, v in entries.items()) + "\n" for g, entries in groups if entries
        )
    )


@pytest.fixture
def fake_plugin(tmp_path, monkeypatch):
    """``install(tasks, algorithms, with_map)``: the fake package on the path, the registry's caches
    cleared before and after (and its warnings forgotten)."""

    def install(tasks, algorithms=None, with_map=True):
        install_fake(tmp_path / "site", tasks, algorithms, with_map)
        monkeypatch.syspath_prepend(str(tmp_path / "site"))
        registry.task_specs.cache_clear()
        registry.algorithm_specs.cache_clear()
        registry.WARNED.clear()

    yield install
    registry.task_specs.cache_clear()
    registry.algorithm_specs.cache_clear()
    registry.WARNED.clear()
    for name in [m for m in sys.modules if m == "fakepkg" or m.startswith("fakepkg.")]:
        del sys.modules[name]
    from cuco_bench.sim.maps import load_map

    load_map.cache_clear()


def test_a_hyphenated_task_name_is_the_name_of_its_jobs_and_run_directory(fake_plugin, tmp_path):
    fake_plugin({"low-hurdles": "fakepkg.hurdles:LowHurdler"})
    assert "low-hurdles" in registry.task_names()
    (job,) = plan_jobs(["random-search"], ["Low_Hurdles"], [0], RunOptions(scale="smoke", results=tmp_path / "r"))
    assert (
        job.task == "low-hurdles" and job.path == tmp_path / "r" / "smoke" / "low-hurdles" / "random-search" / "seed-0"
    )
    assert job_config(job)["task"] == "low-hurdles" and job_config(job)["task_id"] == "cuco_bench/LowHurdler-v0"
    for spelling in (
        "low-hurdles",
        "Low_Hurdles",
        "lowhurdles",
        "LowHurdler",
        "LowHurdler-v0",
        "cuco_bench/LowHurdler-v0",
    ):
        assert registry.task_name(spelling) == "low-hurdles", spelling
    # the job runs under that name (one generation of two robots is enough to see it)
    job.overrides, job.stop_after = {"pop_size": "2"}, 1
    out = run_job(job)
    assert out.status == "paused", out
    assert (job.path / "config.json").exists()


def test_the_registry_sets_nothing_on_the_classes_it_returns():
    from cuco_bench.algorithms.ga import GA

    assert registry.resolve_algorithm("GA") is GA and "name" not in GA.__dict__
    assert registry.algorithm_name("Random_Search") == "random-search"
    assert registry.algorithm_name("CPPN-NEAT") == "cppn_neat"
    assert registry.algorithm_name("Cuco+Corrected") == "cuco+corrected"
    assert registry.task_name("PlatformJumper") == "platform_jumper" == registry.task_name("platform-jumper-v0")


def test_a_task_whose_map_was_not_shipped_is_an_error_about_that_task_alone(fake_plugin, tmp_path, capsys):
    fake_plugin({"low-hurdles": "fakepkg.hurdles:LowHurdler"}, with_map=False)
    assert main(["tasks"]) == 1
    out, err = capsys.readouterr()
    assert "walker" in out and "pusher" in out and "low-hurdles" not in out  # the others are listed
    (line,) = err.strip().splitlines()
    assert "low-hurdles" in line and "LowHurdler-v0.json" in line and "package data" in line
    with pytest.raises(ValueError, match="task 'low-hurdles'.*no map file"):
        plan_jobs(["ga"], ["low-hurdles"], [0], RunOptions(scale="smoke", results=tmp_path / "r"))
    assert len(plan_jobs(["ga"], ["walker"], [0], RunOptions(scale="smoke", results=tmp_path / "r"))) == 1


def test_a_broken_entry_point_is_skipped_with_one_warning(fake_plugin, tmp_path, capsys):
    fake_plugin(
        {"broken-task": "fakepkg.missing:Nope", "low-hurdles": "fakepkg.hurdles:LowHurdler"},
        {"broken-algo": "no_such_module_anywhere:Algo"},
    )
    assert main(["algorithms"]) == 0
    out, err = capsys.readouterr()
    assert "ga" in out and "hill-climber" in out and "broken-algo" not in out
    (line,) = err.strip().splitlines()
    assert "broken-algo" in line and "no_such_module_anywhere" in line and "skipped" in line
    assert main(["tasks"]) == 0
    out, err = capsys.readouterr()
    assert "low-hurdles" in out and "broken-task" not in out
    (line,) = err.strip().splitlines()
    assert "broken-task" in line and "fakepkg.missing" in line
    # runs of the others go on; asking for the broken one is one line
    assert (
        len(
            plan_jobs(
                ["ga", "hill-climber"],
                ["walker", "low-hurdles"],
                [0],
                RunOptions(scale="smoke", results=tmp_path / "r"),
            )
        )
        == 4
    )
    with pytest.raises(ValueError, match="'broken-algo'.*cannot be imported: ModuleNotFoundError"):
        plan_jobs(["broken-algo"], ["walker"], [0], RunOptions(scale="smoke", results=tmp_path / "r"))
    assert (
        main(["run", "--algo", "broken-algo", "--task", "walker", "--scale", "smoke", "--results", str(tmp_path / "r")])
        == 2
    )
    assert "cannot be imported" in capsys.readouterr().err


def test_the_tests_over_every_installed_plugin_take_a_third_party_algorithm_and_task(fake_plugin, tmp_path):
    """With a third-party algorithm (settings of its own) and task (a world EvoGym does not have)
    installed beside the built-ins, the suite's loops over every plugin still hold: a small run's plan
    leaves the algorithm its own settings, every algorithm's jobs plan on every task, the task passes
    the kit's checks, and the built-in tasks are still EvoGym's 32."""
    fake_plugin({"low-hurdles": "fakepkg.hurdles:LowHurdler"}, {"coin-flipper": "fakepkg.hurdles:CoinFlipper"})
    assert {"coin-flipper"} <= set(registry.algorithm_names()) and "low-hurdles" in registry.task_names()
    assert plan("coin-flipper") == ({}, None)
    for scale in SCALES:
        options = RunOptions(scale=scale, results=str(tmp_path))
        assert plan_jobs(registry.algorithm_names(), registry.task_names(), [0], options)
    check_task("low-hurdles")
    built_in = [
        registry.resolve_task(t).world
        for t in registry.task_names()
        if registry.resolve_task(t).__module__.startswith("cuco_bench.tasks.")
    ]
    assert len(built_in) == 32 and "LowHurdler-v0" not in built_in


def test_an_entry_point_taking_a_known_name_is_skipped(fake_plugin):
    fake_plugin({"Walker": "fakepkg.hurdles:LowHurdler"})
    from cuco_bench.tasks.walker import Walker

    assert registry.resolve_task("walker") is Walker
    assert list(registry.task_specs()).count("walker") == 1


def test_committed_run_directories_keep_their_paths():
    """The names of the runs committed under campaign/ are the registry's own names."""
    for task, algo in [
        ("pusher", "cuco+corrected"),
        ("walker", "cuco-ncu+corrected"),
        ("up_stepper", "cppn_neat+corrected"),
        ("platform_jumper", "bo+corrected"),
    ]:
        job = Job(registry.task_name(task), registry.algorithm_name(algo), 0, scale="paper", results="campaign")
        assert str(job.path) == f"campaign/paper/{task}/{algo}/seed-0"
    import gymnasium
    import numpy as np

    env = gymnasium.make("cuco_bench/PlatformJumper-v0", body=np.array([[3, 3], [3, 3]]))
    env.reset(seed=0)


PYPROJECT = '''
[build-system]
requires = ["setuptools>=68"]
build-backend = "setuptools.build_meta"

[project]
name = "fakepkg"
version = "0.1"

[project.entry-points."cuco_bench.tasks"]
low-hurdles = "fakepkg.hurdles:LowHurdler"

[tool.setuptools.packages.find]
include = ["fakepkg*"]

[tool.setuptools.package-data]
fakepkg = ["worlds/*.json"]
'''


def test_a_task_packaged_as_the_docs_say_finds_its_map_where_pip_installed_it(tmp_path, monkeypatch):
    """docs/plugins.md's pyproject.toml (package data), built and installed with pip: the map is read
    from the installed package, not from the source folder."""
    import subprocess

    src = tmp_path / "src"
    install_fake(src, {})
    shutil.rmtree(src / "fakepkg-0.1.dist-info")
    (src / "pyproject.toml").write_text(PYPROJECT)
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "install",
            "--quiet",
            "--no-deps",
            "--no-build-isolation",
            "--no-index",
            "--target",
            str(tmp_path / "site"),
            str(src),
        ],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stderr
    shutil.rmtree(src)  # only the installed copy is left
    monkeypatch.syspath_prepend(str(tmp_path / "site"))
    registry.task_specs.cache_clear()
    try:
        cls = registry.resolve_task("low-hurdles")
        from cuco_bench.sim.maps import world_path

        assert str(world_path(cls.world, cls.__module__)).startswith(str(tmp_path / "site"))
        assert cls.world_map()["objects"]
    finally:
        registry.task_specs.cache_clear()
        for name in [m for m in sys.modules if m == "fakepkg" or m.startswith("fakepkg.")]:
            del sys.modules[name]


def test_a_suite_names_its_tasks_wherever_a_task_list_is_taken(tmp_path, capsys):
    suites = registry.suites()
    assert set(suites["paper"]) == {"walker", "pusher", "up_stepper", "jumper", "platform_jumper"} | {
        "thrower",
        "climber",
        "lifter",
    }
    assert len(suites["evogym"]) == 32 and set(suites["paper"]) < set(suites["evogym"])
    assert registry.expand_tasks(["walker", "Suite:Paper"])[1:] == suites["paper"]
    jobs = plan_jobs(["ga"], ["walker", "suite:evogym"], [0], RunOptions(scale="smoke", results=str(tmp_path)))
    assert [j.task for j in jobs] == suites["evogym"]  # each task once, in the registry's order
    for args in (["run", "--algo", "ga", "--task", "suite:nope"], ["train", "--task", "suite:paper", "--body", "b"]):
        assert main(args) == 2
        line = one_error_line(capsys.readouterr().err)
        assert ("valid suites: suite:paper, suite:evogym" in line) or ("is a suite of tasks; give one task" in line)
