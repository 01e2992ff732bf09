"""Lifter: lift a box out of a hole (EvoGym's Lifter-v0)."""

import numpy as np

from cuco_bench.envs import VoxelTaskEnv


class Lifter(VoxelTaskEnv):
    """
    ## Description
    A rigid 1×2 box lies in a narrow hole in the ground; the robot, starting at cell (2, 3) above the
    hole, lifts it up and keeps it over x = 0.55 (EvoGym's Lifter-v0, paper Appendix A).

    ## Action Space
    ``Box(-1, 1)`` per actuator (flat) or per grid cell (modular); the simulator gets clip(1 + a, 0.6, 1.6).

    ## Observation Space
    | part | size | meaning |
    |---|---|---|
    | v_robot | 2 | robot mean velocity |
    | p_box − p_robot | 2 | box COM relative to the robot COM |
    | v_box | 2 | box mean velocity |
    | θ_box | 1 | box orientation in [0, 2π) |
    | P | 2N | robot points relative to its COM (flat view only) |

    ## Rewards
    10·Δy_box − 10·Δ|0.55 − x_box|, plus 20·Δy_robot while the robot COM is below y = 0.3;
    −3 for an unstable step.

    ## Starting State
    Robot and box at rest; deterministic.

    ## Episode End
    Terminates only at an unstable step; truncates after 300 steps.

    ## Arguments
    ``body`` (up to 7×7), ``obs_view``, ``design_shape``, ``render_mode``.

    ## Example
    >>> import gymnasium, numpy as np
    >>> env = gymnasium.make("cuco_bench/Lifter-v0", body=np.array([[3, 3], [3, 3]]))
    """

    world = "Lifter-v0"
    suites = ("paper", "evogym")
    design_space = (7, 7)
    curriculum = ((3, 3), (5, 5), (7, 7))
    max_steps = 300

    @classmethod
    def task_obs(cls, s):
        return [
            s.vel,
            s.objects["package"].com - s.com,
            s.objects["package"].vel,
            s.objects["package"].theta[:, None],
        ], []

    @classmethod
    def reward(cls, prev, cur, options):
        r = 10.0 * (cur.objects["package"].com[:, 1] - prev.objects["package"].com[:, 1])
        r = r - 10.0 * (
            np.abs(0.55 - cur.objects["package"].com[:, 0]) - np.abs(0.55 - prev.objects["package"].com[:, 0])
        )
        low = cur.com[:, 1] < 0.3
        r = r + np.where(low, 20.0 * (cur.com[:, 1] - prev.com[:, 1]), 0.0)
        return r, np.zeros(len(r), dtype=bool)
