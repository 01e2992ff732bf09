"""WingspanMazimizer: spread the robot as wide as it can (EvoGym's WingspanMazimizer-v0, sic)."""

import numpy as np

from cuco_bench.envs import VoxelTaskEnv


class WingspanMazimizer(VoxelTaskEnv):
    """
    ## Description
    The robot spreads out sideways: the distance between its leftmost and rightmost points grows. The robot starts at cell (7, 1) on a flat floor (EvoGym's WingspanMazimizer-v0,
    ``MaximizeXShape``; its world file ``ShapeChange.json``).

    ## Action Space
    ``Box(-1, 1)`` per actuator (flat) or per grid cell (modular); the simulator gets clip(1 + a, 0.6, 1.6).

    ## Observation Space
    | part | size | meaning |
    |---|---|---|
    | P | 2N | robot points relative to its COM (flat view only; the modular view's ``task`` is empty) |

    ## Rewards
    Δ(width: the largest minus the smallest x of the robot's points); −3 for an unstable step.

    ## Starting State
    The robot at rest; deterministic.

    ## Episode End
    Terminates only at an unstable step; truncates after 600 steps.

    ## Arguments
    ``body`` (up to 5×5), ``obs_view``, ``design_shape``, ``render_mode``.

    ## Example
    >>> import gymnasium, numpy as np
    >>> env = gymnasium.make("cuco_bench/WingspanMazimizer-v0", body=np.array([[3, 3], [3, 3]]))
    """

    world = "WingspanMazimizer-v0"
    suites = ("evogym",)
    world_file = "worlds/evogym/ShapeChange.json"
    robot_cell = (7, 1)
    design_space = (5, 5)
    curriculum = ((3, 3), (5, 5))
    max_steps = 600

    @classmethod
    def task_obs(cls, s):
        return [], []

    @classmethod
    def reward(cls, prev, cur, options):
        r = cls.span(cur, 0) - cls.span(prev, 0)
        return r, np.zeros(len(r), dtype=bool)
