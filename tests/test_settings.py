"""Algorithm settings as a user finds and sets them: the listing (``cuco-bench algorithms NAME``), a
``--set`` scoped to one algorithm of a run of several, CuCo's PPO settings (PPO's own, by name); CuCo's
per-task hints read from the tasks;
every docs/design.md section the code cites."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from cuco_bench.cli import main
from cuco_bench.jobs import RunOptions, job_config, plan_jobs
from cuco_bench.registry import algorithm_names, resolve_algorithm, resolve_task, task_names
from cuco_bench.settings import field_comments


def test_a_set_scoped_to_one_algorithm_applies_to_it_alone(tmp_path):
    jobs = plan_jobs(
        ["cuco", "ga"],
        ["walker"],
        [0],
        RunOptions(
            scale="smoke",
            results=tmp_path,
            overrides={"cuco.adam_eps": "1e-6", "GA.pop_size": "4", "time_limit": "bootstrap"},
        ),
    )
    by = {j.algo: j for j in jobs}
    assert by["cuco"].overrides == {"time_limit": "bootstrap", "adam_eps": "1e-6"}
    assert by["ga"].overrides == {"time_limit": "bootstrap", "pop_size": "4"}
    assert job_config(by["cuco"])["algo_config"]["adam_eps"] == 1e-6
    assert job_config(by["ga"])["algo_config"]["pop_size"] == 4


def test_a_plain_set_must_be_a_setting_of_every_algorithm_of_the_run(tmp_path):
    plan_jobs(
        ["cuco", "cuco+corrected"],
        ["walker"],
        [0],
        RunOptions(scale="smoke", results=tmp_path, overrides={"adam_eps": "1e-6"}),
    )
    with pytest.raises(ValueError, match=r"ga has no setting 'adam_eps' \(cuco has\); .*--set cuco.adam_eps="):
        plan_jobs(
            ["cuco", "ga"], ["walker"], [0], RunOptions(scale="smoke", results=tmp_path, overrides={"adam_eps": "1e-6"})
        )
    with pytest.raises(ValueError, match="cuco-ncu is not an algorithm of this run"):
        plan_jobs(
            ["cuco", "ga"],
            ["walker"],
            [0],
            RunOptions(scale="smoke", results=tmp_path, overrides={"cuco-ncu.lr": "1e-3"}),
        )
    with pytest.raises(ValueError, match="has no setting 'nope'; valid settings: .*cuco-bench algorithms ga"):
        plan_jobs(
            ["cuco", "ga"], ["walker"], [0], RunOptions(scale="smoke", results=tmp_path, overrides={"ga.nope": "1"})
        )


def test_cucos_ppo_settings_are_ppos_own(tmp_path):
    from cuco_bench.rl.ppo import PPOConfig

    cfg = resolve_algorithm("cuco").Config.preset("paper")
    assert {f.name for f in dataclasses.fields(PPOConfig)} <= {f.name for f in dataclasses.fields(cfg)}
    tuned = cfg.with_overrides({"adam_eps": "1e-7", "norm_clip": "5", "lr": "1e-4", "clip_coef": "0.2"})
    ppo = tuned.ppo()
    assert (ppo.adam_eps, ppo.norm_clip, ppo.lr, ppo.clip_coef) == (1e-7, 5.0, 1e-4, 0.2)
    # Table 2's values where they differ from PPO's defaults; the official code's time-limit rule
    assert (ppo.num_steps, ppo.epochs, ppo.minibatches, ppo.lr_decay_updates, ppo.time_limit) == (
        2048,
        8,
        8,
        4880,
        "zero",
    )


def test_the_listing_shows_each_setting_with_type_default_limits_and_meaning(capsys):
    assert main(["algorithms", "cuco", "--scale", "smoke"]) == 0
    out = capsys.readouterr().out
    rows = {line.split()[0]: line for line in out.splitlines()[2:]}
    assert rows["adam_eps"].split()[1:4] == ["float", "1e-05", "[0.0,"] and "Adam's epsilon" in rows["adam_eps"]
    assert rows["num_steps"].split()[1:3] == ["int", "256"]  # the smoke preset's
    assert "nonempty_first|grid" in rows["token_order"]
    for old in (
        "lr",
        "clip_coef",
        "num_envs",
        "epochs",
        "minibatches",
        "lr_decay_updates",
        "ent_coef",
        "vf_coef",
        "gamma",
        "gae_lambda",
        "max_grad_norm",
        "time_limit",
        "eval_interval",
        "stage_sizes",
    ):
        assert old in rows
    assert main(["algorithms", "ga+corrected", "--scale", "paper"]) == 0
    out = capsys.readouterr().out
    assert "pop_size" in out and "bootstrap" in out
    assert main(["algorithms", "--settings"]) == 0
    assert main(["algorithms", "nope"]) == 2


def test_every_built_in_setting_says_what_it_means():
    from cuco_bench.rl.controller import ControllerConfig

    configs = [resolve_algorithm(n).Config for n in algorithm_names()] + [ControllerConfig]
    missing = [f"{c.__name__}.{k}" for c in configs for k, v in field_comments(c).items() if not v]
    assert not missing, missing


# ---- CuCo's per-task hints --------------------------------------------------------------------------
def test_cucos_task_settings_come_from_the_tasks_hints_and_are_what_they_were():
    from cuco_bench.algorithms.cuco.algorithm import TaskSettings

    # the table algorithms/cuco/algorithm.py kept before the tasks said it themselves
    before = {
        "Jumper-v0": TaskSettings(learn_std=True, init_std=1.0, task_mlp=True, inherit_morphology=False),
        "Thrower-v0": TaskSettings(task_mlp=True),
    }
    assert len(task_names()) >= 8
    for name in task_names():
        task = resolve_task(name)
        if task.__module__.startswith("tasks."):
            assert TaskSettings.of(task) == before.get(task.world, TaskSettings()), name


def test_a_bad_hint_is_an_error_naming_the_task():
    from cuco_bench.algorithms.cuco.algorithm import TaskSettings
    from cuco_bench.tasks.walker import Walker

    class Hinted(Walker):
        cuco_hints = {"learn_sdt": True}

    with pytest.raises(ValueError, match="task Hinted: unknown cuco_hints 'learn_sdt'; valid hints: learn_std"):
        TaskSettings.of(Hinted)
    Hinted.cuco_hints = {"init_std": "big"}
    with pytest.raises(ValueError, match=r"cuco_hints\['init_std'\] must be a float"):
        TaskSettings.of(Hinted)
    Hinted.cuco_hints = {"init_std": 1, "learn_std": True}
    assert TaskSettings.of(Hinted) == TaskSettings(init_std=1.0, learn_std=True)


def test_every_reference_to_docs_design_md_names_one_of_its_sections():
    import re

    root = Path(__file__).resolve().parents[1]
    sections = set(re.findall(r"^## (.+)$", (root / "docs" / "design.md").read_text(), re.M))
    cited = []
    for folder in ("cuco_bench", "algorithms", "tasks", "reports", "tests"):
        for path in (root / folder).rglob("*"):
            if path.suffix in (".py", ".cfg") and path.is_file():
                text = " ".join(path.read_text().replace("#", " ").split())
                cited += [(path.name, m) for m in re.findall(r'docs/design\.md,? "([^"]+)"', text)]
                assert "DESIGN " + "§" not in text, path  # (spelt so, this file does not cite it)
    assert cited and all(name in sections for _, name in cited), [c for c in cited if c[1] not in sections]
