"""Thrower: throw a box as far right as possible while staying near the start (EvoGym's Thrower-v0)."""

import numpy as np

from cuco_bench.envs import VoxelTaskEnv


class Thrower(VoxelTaskEnv):
    """
    ## Description
    The robot starts at cell (1, 1) with a soft 3×2 box resting on top of it (EvoGym's Thrower-v0,
    paper Appendix A) and throws the box right.

    ## Action Space
    ``Box(-1, 1)`` per actuator (flat) or per grid cell (modular); the simulator gets clip(1 + a, 0.6, 1.6).

    ## Observation Space
    | part | size | meaning |
    |---|---|---|
    | v_robot | 2 | robot mean velocity |
    | p_box − p_robot | 2 | box COM relative to the robot COM |
    | v_box | 2 | box mean velocity |
    | P | 2N | robot points relative to its COM (flat view only) |

    ## Rewards
    Δx_box − 0.25·Δx_robot while the robot COM is at x ≥ 0, else Δx_box + 0.25·Δx_robot (EvoGym's
    code; the paper's Appendix A omits the 0.25); −3 for an unstable step.

    ## Starting State
    Robot and box at rest; deterministic.

    ## Episode End
    Terminates only at an unstable step; truncates after 300 steps.

    ## Arguments
    ``body`` (up to 5×5), ``obs_view``, ``design_shape``, ``render_mode``.

    ## Example
    >>> import gymnasium, numpy as np
    >>> env = gymnasium.make("cuco_bench/Thrower-v0", body=np.array([[3, 3], [3, 3]]))
    """

    world = "Thrower-v0"
    suites = ("paper", "evogym")
    design_space = (5, 5)
    curriculum = ((3, 3), (5, 5))
    max_steps = 300
    # what CuCo does on this task (the official code's settings for Thrower: docs/plugins.md, "CuCo's hints")
    cuco_hints = {"task_mlp": True}

    @classmethod
    def task_obs(cls, s):
        return [s.vel, s.objects["package"].com - s.com, s.objects["package"].vel], []

    @classmethod
    def reward(cls, prev, cur, options):
        dxr = cur.com[:, 0] - prev.com[:, 0]
        penalty = np.where(cur.com[:, 0] < 0, 0.25 * dxr, -0.25 * dxr)
        return cur.objects["package"].com[:, 0] - prev.objects["package"].com[:, 0] + penalty, np.zeros(
            len(dxr), dtype=bool
        )
