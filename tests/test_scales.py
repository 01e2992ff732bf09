"""One answer to "what does a scale mean": cuco_bench.scales, read by every preset and command."""

from __future__ import annotations

import pytest

from cuco_bench.registry import resolve_algorithm
from cuco_bench.rl.controller import ControllerConfig, controller_config
from cuco_bench.scales import DEFAULT_SCALE, ITERATION_STEPS, SCALES, TABLE, budget


def test_the_budget_unit_is_one_cuco_iteration_at_table_2():
    cfg = resolve_algorithm("cuco").Config.preset("paper")
    assert cfg.num_envs * cfg.num_steps == ITERATION_STEPS
    assert budget("pusher", "paper") == 3 * 1000 * 8192 and budget("climber", "paper") == 2 * 1000 * 8192


@pytest.mark.parametrize("scale", SCALES)
def test_the_population_and_cuco_bench_train_train_a_robot_alike(scale):
    ga = resolve_algorithm("ga").Config.preset(scale).ppo()
    train = controller_config(scale)
    assert ga == train == ControllerConfig.preset(scale)
    assert train.num_updates == TABLE[scale].controller_updates
    assert train.eval_interval == TABLE[scale].controller_eval_interval
    assert resolve_algorithm("cuco").Config.preset(scale).eval_interval == TABLE[scale].cuco_eval_interval


def test_one_default_scale_for_commands_and_reports():
    from cuco_bench.reports.figures import report_parser

    from cuco_bench.cli import build_parser

    parser = build_parser()
    assert parser.parse_args(["run", "--algo", "ga", "--task", "walker"]).scale == DEFAULT_SCALE
    assert parser.parse_args(["train", "--task", "walker", "--body", "b.json"]).scale == DEFAULT_SCALE
    assert report_parser("a report").parse_args([]).scale == DEFAULT_SCALE


def test_a_config_goes_to_a_dict_and_back():
    cls = resolve_algorithm("cuco").Config
    cfg = cls.preset("small")
    assert cls.from_dict(cfg.to_dict()) == cfg
    with pytest.raises(ValueError, match="has no setting 'epochz'"):
        cls.from_dict({**cfg.to_dict(), "epochz": 3})


def test_cuco_bench_scales_says_how_many_cuco_iterations_of_how_many_steps_a_run_makes(capsys):
    """At smoke it said "1 CuCo iterations of 8192 steps per curriculum stage", where a smoke run makes 8
    iterations of 1,024 steps (the budget's unit is one iteration at Table 2's size; smoke's are smaller)."""
    from cuco_bench.cli import main

    assert main(["scales"]) == 0
    lines = {line.split(":", 1)[0]: line for line in capsys.readouterr().out.splitlines() if not line.startswith(" ")}
    assert "8 CuCo iterations of 1,024 steps per curriculum stage" in lines["smoke"], lines["smoke"]
    assert "1,000 CuCo iterations of 8,192 steps per curriculum stage" in lines["paper"], lines["paper"]
    assert "5 CuCo iterations of 8,192 steps per curriculum stage" in lines["small"], lines["small"]
