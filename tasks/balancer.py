"""Balancer: balance on a narrow pole (EvoGym's Balancer-v0)."""

import numpy as np

from cuco_bench.envs import VoxelTaskEnv


class Balancer(VoxelTaskEnv):
    """
    ## Description
    The robot starts at cell (15, 3) on top of a narrow pole and keeps its COM near (1.7, 0.5)
    (EvoGym's Balancer-v0, ``Balance``; its world file ``Balancer-v0.json``).

    ## Action Space
    ``Box(-1, 1)`` per actuator (flat) or per grid cell (modular); the simulator gets clip(1 + a, 0.6, 1.6).

    ## Observation Space
    | part | size | meaning |
    |---|---|---|
    | θ_robot | 1 | robot orientation in [0, 2π) |
    | P | 2N | robot points relative to its COM (flat view only) |

    ## Rewards
    Δ(−|1.7 − x_robot|) + Δ(−|0.5 − y_robot|); −3 for an unstable step.

    ## Starting State
    The robot at rest; deterministic.

    ## Episode End
    Terminates only at an unstable step; truncates after 600 steps.

    ## Arguments
    ``body`` (up to 5×5), ``obs_view``, ``design_shape``, ``render_mode``.

    ## Example
    >>> import gymnasium, numpy as np
    >>> env = gymnasium.make("cuco_bench/Balancer-v0", body=np.array([[3, 3], [3, 3]]))
    """

    world = "Balancer-v0"
    suites = ("evogym",)
    world_file = "worlds/evogym/Balancer-v0.json"
    robot_cell = (15, 3)
    design_space = (5, 5)
    curriculum = ((3, 3), (5, 5))
    max_steps = 600

    @classmethod
    def task_obs(cls, s):
        return [cls.column(s.theta)], []

    @classmethod
    def reward(cls, prev, cur, options):
        r = cls.closer(prev, cur, 1.7) + cls.closer(prev, cur, 0.5, axis=1)
        return r, np.zeros(len(r), dtype=bool)
