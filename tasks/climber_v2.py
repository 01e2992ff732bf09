"""Climber-v2: climb a pipe that bends, seeing the ceiling above (EvoGym's Climber-v2)."""

import numpy as np

from cuco_bench.envs import VoxelTaskEnv


class ClimberV2(VoxelTaskEnv):
    """
    ## Description
    The robot climbs a staircase-shaped pipe that rises to the right (EvoGym's Climber-v2, ``Climb2``;
    its world file ``Climber-v2.json``), starting at cell (1, 1).

    ## Action Space
    ``Box(-1, 1)`` per actuator (flat) or per grid cell (modular); the simulator gets clip(1 + a, 0.6, 1.6).

    ## Observation Space
    | part | size | meaning |
    |---|---|---|
    | v_robot | 2 | robot mean velocity |
    | θ_robot | 1 | robot orientation in [0, 2π) |
    | P | 2N | robot points relative to its COM (flat view only) |
    | c(3) | 7 | ceiling view: distance from the COM up to the pipe in 7 windows, clipped to [0, 0.5] |

    ## Rewards
    Δy + 0.2·Δx of the robot COM; −3 for an unstable step.

    ## Starting State
    The robot at rest; deterministic.

    ## Episode End
    Terminates only at an unstable step; truncates after 1000 steps.

    ## Arguments
    ``body`` (up to 5×5), ``obs_view``, ``design_shape``, ``render_mode``.

    ## Example
    >>> import gymnasium, numpy as np
    >>> env = gymnasium.make("cuco_bench/Climber-v2", body=np.array([[3, 3], [3, 3]]))
    """

    world = "Climber-v2"
    suites = ("evogym",)
    world_file = "worlds/evogym/Climber-v2.json"
    robot_cell = (1, 1)
    design_space = (5, 5)
    curriculum = ((3, 3), (5, 5))
    max_steps = 1000
    ceiling_sight = 3
    ceiling_objects = ("pipe",)

    @classmethod
    def task_obs(cls, s):
        return [s.vel, cls.column(s.theta)], [s.ceiling]

    @classmethod
    def reward(cls, prev, cur, options):
        r = cls.moved(prev, cur, axis=1) + 0.2 * cls.moved(prev, cur)
        return r, np.zeros(len(r), dtype=bool)
