"""Scales: the one place that says what ``smoke``, ``small``, ``medium`` and ``paper`` mean.

Every algorithm gets the same budget of training env steps at a scale (docs/design.md, "Budgets and scales"): the paper's CuCo
budget scaled down, ``iterations_per_stage`` CuCo iterations of :data:`ITERATION_STEPS` steps for each
stage of the task's curriculum (``paper``: 1000 per stage, 24.6 M steps for three stages, 16.4 M for
two). Besides the budget a scale sets the few things that must shrink with it, all in :data:`TABLE`:
CuCo's evaluation interval, and the inner PPO of the population baselines (GA, CPPN-NEAT, BO, random
search), which ``cuco-bench train`` uses too. Everything else a scale changes in one algorithm only
(CuCo's lighter updates at ``small``) is that algorithm's preset. ``cuco-bench scales`` prints it all.
"""

from __future__ import annotations

from dataclasses import dataclass

from .errors import UserError
from .registry import resolve_task

SCALES = ("smoke", "small", "medium", "paper")
DEFAULT_SCALE = "small"  # of every command and report that takes a scale
# the budget's unit: one CuCo iteration at Table 2's settings (4 envs x 2048 steps); CuCo's own config
# holds the same numbers (tests/test_scales.py checks that they agree)
ITERATION_STEPS = 4 * 2048


@dataclass(frozen=True)
class Scale:
    iterations_per_stage: int  # CuCo iterations per curriculum stage: the budget, for every algorithm
    cuco_eval_interval: int  # CuCo: a deterministic evaluation every this many iterations
    controller_updates: int  # population baselines: PPO updates (4 envs x 128 steps) per robot
    controller_eval_interval: int  # ... evaluated by EvoGym's rule every this many updates
    controller_final_eval: bool  # ... and also after the last update


# calibrated on a 2-core machine (README, "Scales"): Table 1 (8 tasks x 5 methods x 3 seeds) takes some
# hours at small and about a day at medium; at small a run's budget trains about 24 robots (two
# generations of 12), at medium about 48; paper: EvoGym's loop, which runs updates j = 0..1000 (its
# termination test, j >= 1000, comes after the update and the evaluation of j): 1001 updates per robot,
# the last one evaluated
TABLE = {
    "smoke": Scale(
        iterations_per_stage=1,
        cuco_eval_interval=4,
        controller_updates=4,
        controller_eval_interval=5,
        controller_final_eval=True,
    ),
    "small": Scale(
        iterations_per_stage=5,
        cuco_eval_interval=2,
        controller_updates=10,
        controller_eval_interval=6,
        controller_final_eval=True,
    ),
    "medium": Scale(
        iterations_per_stage=40,
        cuco_eval_interval=5,
        controller_updates=40,
        controller_eval_interval=10,
        controller_final_eval=True,
    ),
    "paper": Scale(
        iterations_per_stage=1000,
        cuco_eval_interval=10,
        controller_updates=1001,
        controller_eval_interval=50,
        controller_final_eval=False,
    ),
}


def check_scale(scale: str) -> str:
    """``scale``, or a one-line ``ValueError`` naming the valid ones."""
    if scale not in SCALES:
        raise UserError(f"unknown scale {scale!r}; valid scales: {', '.join(SCALES)}")
    return scale


def settings(scale: str) -> Scale:
    """What ``scale`` sets (a row of :data:`TABLE`)."""
    return TABLE[check_scale(scale)]


def budget(task, scale: str) -> int:
    """Training env steps a run of ``task`` gets at ``scale``."""
    return len(resolve_task(task).curriculum) * settings(scale).iterations_per_stage * ITERATION_STEPS
