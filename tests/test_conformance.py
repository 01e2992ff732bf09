"""The conformance kit (cuco_bench.testing) on every registered algorithm, the example plugins
included; its run checks are called from tests/test_runner.py (the smoke run) and
tests/test_resume.py (kill and resume), its task checks from tests/test_tasks.py."""

import pytest

from cuco_bench.registry import algorithm_names
from cuco_bench.testing import bad_settings, check_bad_settings


@pytest.mark.parametrize("algo", algorithm_names())
def test_every_algorithm_refuses_bad_settings_in_one_line(algo):
    check_bad_settings(algo)


def test_the_kit_covers_the_settings_of_each_kind():
    found = [msg for _, _, msg in bad_settings("ga")]
    assert "setting 'mutation_rate' must be" in found and "has no setting 'no_such_setting'" in found
    assert "setting 'pop_size' needs a value of type int" in found
    assert any("must be one of" in m for k, _, m in bad_settings("cuco") if k == "time_limit")


def test_a_check_that_fails_says_what_broke(monkeypatch):
    """A config whose limits are not enforced fails the kit's check, naming the setting."""
    import cuco_bench.settings as settings

    monkeypatch.setattr(settings, "check_settings", lambda obj, limits, choices: None)
    with pytest.raises(AssertionError, match="--set pop_size=2 was accepted"):
        check_bad_settings("ga")


def test_the_kit_needs_no_clone_of_the_repository():
    """It ships in the package (pyproject's packages: cuco_bench*), and reads nothing from tests/."""
    import inspect

    import cuco_bench.testing as kit

    src = inspect.getsource(kit)
    assert "tests/" not in src.replace("tests/test_", "") and "conftest" not in src


def test_the_whole_kit_as_a_plugin_author_calls_it():
    """check_algorithm on the MAP-Elites example (installed by tests/conftest.py), at tiny settings:
    bad settings, a smoke run, kill and resume, a mid-step resume."""
    from cuco_bench.testing import check_algorithm

    check_algorithm(
        "map-elites",
        task="climber",
        overrides={"batch_size": "2", "cma_popsize": "2", "cma_generations": "1"},
        budget=4 * 2 * 400,
    )


def test_a_third_party_task_class_passes_the_task_checks(tmp_path, monkeypatch):
    """check_task on a task class of another package, not declared under an entry point: the kit
    registers it with gymnasium for check_env."""
    import json
    import sys

    from cuco_bench.testing import check_task

    pkg = tmp_path / "kit_tasks"
    (pkg / "worlds").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    world = {
        "name": "Flat-v0",
        "width": 60,
        "height": 3,
        "robot_cell": [2, 1],
        "legend": {},
        "objects": [{"name": "ground", "kind": "terrain", "x": 0, "y": 0, "rows": ["#" * 60]}],
    }
    (pkg / "worlds" / "Flat-v0.json").write_text(json.dumps(world))
    (pkg / "flat.py").write_text(
        "from cuco_bench.tasks.walker import Walker\n\nclass Flat(Walker):\n    world = 'Flat-v0'\n    max_steps = 50\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    from kit_tasks.flat import Flat

    try:
        check_task(Flat)
    finally:
        sys.modules.pop("kit_tasks.flat", None)
        sys.modules.pop("kit_tasks", None)
