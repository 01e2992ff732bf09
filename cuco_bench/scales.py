"""Scales and budgets (DESIGN §7): every algorithm gets the same budget of training env steps.

The budget is CuCo's at that scale: iterations per curriculum stage x 8192 steps (2048 steps x 4
envs) x the task's number of stages. ``paper`` is the paper's (24.6 M steps for three stages, 16.4 M
for two); ``small`` and ``smoke`` are fixed fractions of it.
"""

from __future__ import annotations

from .algorithm import SCALES, check_scale
from .registry import resolve_task

ITERATION_STEPS = 2048 * 4
# calibrated on a 2-core machine (README, "Scales"): Table 1 (8 tasks x 5 methods x 3 seeds) takes
# about 2 hours at small and about a day at medium
ITERATIONS_PER_STAGE = {"smoke": 1, "small": 5, "medium": 40, "paper": 1000}


def budget(task, scale: str) -> int:
    """Training env steps a run of ``task`` gets at ``scale``."""
    check_scale(scale)
    return len(resolve_task(task).curriculum) * ITERATIONS_PER_STAGE[scale] * ITERATION_STEPS


__all__ = ["SCALES", "budget", "ITERATION_STEPS", "ITERATIONS_PER_STAGE"]
