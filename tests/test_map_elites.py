"""The second example plugin, examples/map_elites (installed by tests/conftest.py): MAP-Elites over
bodies with CMA-ES-tuned open-loop sine controllers; and the episode-start hook it needs."""

import numpy as np
import pytest

from cuco_bench import runner
from cuco_bench.algorithm import Context
from cuco_bench.registry import algorithm_names, resolve_algorithm

W3 = np.array([[1, 1, 1], [3, 2, 3], [4, 0, 4]])


class Clock:
    """An open-loop controller: its action depends on the step of the episode only."""

    obs_view = "flat"

    def __init__(self):
        self.t, self.resets = 0, 0

    def reset(self):
        self.t, self.resets = 0, self.resets + 1

    def __call__(self, obs):
        self.t += 1
        return np.full((1, 4), np.sin(self.t / 7.0))


def test_each_test_episode_tells_the_controller_that_it_starts():
    """runner.test_controller's episodes call reset() as each starts: an open-loop controller plays the
    same episode 5 times (without it, its clock ran on and each episode was another)."""
    clock = Clock()
    returns = runner.test_controller("walker", W3, clock)
    assert clock.resets == 5 and len(set(returns)) == 1, returns


def test_map_elites_is_installed_and_registered():
    assert "map-elites" in algorithm_names()
    cls = resolve_algorithm("map-elites")
    assert cls.__module__ == "map_elites.algorithm" and cls.Config.preset("smoke").batch_size == 4


def test_the_descriptors():
    from map_elites import measures

    assert measures(W3) == [4 / 8, 8.0]
    assert measures([[3, 4], [0, 1]]) == [2 / 3, 3.0]


def test_a_tuning_counts_its_steps_and_its_best_controller_replays_its_score():
    from map_elites import SineController, tune_body

    kw = dict(task="walker", body=W3.tolist(), seed=3, popsize=3, generations=2, sigma=0.3, period_range=[10, 40])
    r = tune_body(**kw)
    assert r == tune_body(**kw)  # same seed, same tuning
    assert 0 < r["env_steps"] <= 3 * 2 * 500 and r["env_steps"] % 3 == 0
    ctrl = SineController.from_x(r["x"], (10, 40), body=W3)
    assert np.all(np.abs(ctrl(np.zeros((1, 10)))) <= 1)  # within the action range
    assert runner.test_controller("walker", W3, ctrl) == [r["fitness"]] * 5
    # a child starts from its parent's controller on the actuator cells they share
    child = W3.copy()
    child[0, 0] = 3
    r2 = tune_body(**{**kw, "body": child.tolist(), "generations": 1, "parent": {"cells": r["cells"], "x": r["x"]}})
    assert len(r2["x"]) == 2 * 5 + 1 and r2 != tune_body(**{**kw, "body": child.tolist(), "generations": 1})


def test_its_controller_file_loads_without_pickle(tmp_path):
    from map_elites import SineController

    from cuco_bench.rl.controller import load_any_controller

    ctrl = SineController([0.5, 1.0], [0.0, 1.5], 20.0, body=W3[:2], task="Walker-v0")
    ctrl.save(tmp_path / "c.pt")
    back = load_any_controller(tmp_path / "c.pt")
    assert isinstance(back, SineController) and back.period == 20.0 and back.data["body"] == W3[:2].tolist()
    (tmp_path / "bad.pt").write_bytes(b"not a torch file")
    with pytest.raises(ValueError, match="could not be read"):
        SineController.load(tmp_path / "bad.pt")


def test_a_step_state_round_trip_and_the_archive_figure(tmp_path):
    from map_elites.figure import archive_figure

    cls = resolve_algorithm("map-elites")
    cfg = cls.Config.preset("smoke").with_overrides({"batch_size": 3, "cma_popsize": 2, "cma_generations": 1})

    def algo():
        return cls("climber", cfg, 0, Context("climber", 10**6, "smoke"))

    a = algo()
    rec = a.step()
    assert rec["robots_evaluated"] == 3 and 1 <= rec["archive_size"] <= 3 and rec["best_body"] is not None
    b = algo()
    b.load_state_dict(a.state_dict())
    assert b.state_dict() == a.state_dict() and b.archive_stats() == a.archive_stats()
    assert b.step() == a.step()  # the same next step
    body, ctrl = a.best()
    assert runner.test_controller("climber", body, ctrl) == [a.best_elite()["objective"]] * 5
    png = archive_figure(a, tmp_path / "archive.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_figure_command_says_a_bad_run_directory_in_one_line_and_keeps_a_bugs_traceback(
    tmp_path, capsys, monkeypatch
):
    from map_elites import figure

    assert figure.main([str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("map-elites-figure: error:") and "not a run directory" in err and "\n" not in err
    monkeypatch.setattr(figure, "algorithm_of_run", lambda run_dir: (_ for _ in ()).throw(ValueError("boom")))
    with pytest.raises(ValueError, match="boom"):
        figure.main([str(tmp_path)])
