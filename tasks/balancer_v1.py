"""Balancer-v1: jump onto a narrow pole and balance there (EvoGym's Balancer-v1)."""

import numpy as np

from cuco_bench.envs import VoxelTaskEnv


class BalancerV1(VoxelTaskEnv):
    """
    ## Description
    The robot starts on the ground at cell (10, 1) beside a narrow pole, gets on top of it and
    keeps its COM near (1.75, 0.6) (EvoGym's Balancer-v1, ``BalanceJump``; its world file ``Balancer-v1.json``).

    ## Action Space
    ``Box(-1, 1)`` per actuator (flat) or per grid cell (modular); the simulator gets clip(1 + a, 0.6, 1.6).

    ## Observation Space
    | part | size | meaning |
    |---|---|---|
    | θ_robot | 1 | robot orientation in [0, 2π) |
    | P | 2N | robot points relative to its COM (flat view only) |

    ## Rewards
    Δ(−|1.75 − x_robot|) + Δ(−|0.6 − y_robot|); −3 for an unstable step.

    ## Starting State
    The robot at rest; deterministic.

    ## Episode End
    Terminates only at an unstable step; truncates after 600 steps.

    ## Arguments
    ``body`` (up to 5×5), ``obs_view``, ``design_shape``, ``render_mode``.

    ## Example
    >>> import gymnasium, numpy as np
    >>> env = gymnasium.make("cuco_bench/Balancer-v1", body=np.array([[3, 3], [3, 3]]))
    """

    world = "Balancer-v1"
    suites = ("evogym",)
    world_file = "worlds/evogym/Balancer-v1.json"
    robot_cell = (10, 1)
    design_space = (5, 5)
    curriculum = ((3, 3), (5, 5))
    max_steps = 600

    @classmethod
    def task_obs(cls, s):
        return [cls.column(s.theta)], []

    @classmethod
    def reward(cls, prev, cur, options):
        r = cls.closer(prev, cur, 1.75) + cls.closer(prev, cur, 0.6, axis=1)
        return r, np.zeros(len(r), dtype=bool)
