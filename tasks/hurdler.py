"""Hurdler: cross tall barriers without flipping over (EvoGym's Hurdler-v0)."""

from cuco_bench.envs import VoxelTaskEnv


class Hurdler(VoxelTaskEnv):
    """
    ## Description
    The robot walks right over vertical barriers (EvoGym's Hurdler-v0, ``VerticalBarrier``; its world
    file ``Hurdler-v0.json``), starting at cell (2, 4).

    ## Action Space
    ``Box(-1, 1)`` per actuator (flat) or per grid cell (modular); the simulator gets clip(1 + a, 0.6, 1.6).

    ## Observation Space
    | part | size | meaning |
    |---|---|---|
    | v_robot | 2 | robot mean velocity |
    | θ_robot | 1 | robot orientation in [0, 2π) |
    | P | 2N | robot points relative to its COM (flat view only) |
    | h(5) | 11 | floor view: height of the COM above the ground in 11 windows, clipped to [0, 0.5] |

    ## Rewards
    Δx of the robot COM; −3 when the robot is upside down (θ ∈ (π/2, 3π/2)); −3 for an unstable step.

    ## Starting State
    The robot at rest; deterministic.

    ## Episode End
    Terminates when upside down or at an unstable step; truncates after 1000 steps.

    ## Arguments
    ``body`` (up to 5×5), ``obs_view``, ``design_shape``, ``render_mode``.

    ## Example
    >>> import gymnasium, numpy as np
    >>> env = gymnasium.make("cuco_bench/Hurdler-v0", body=np.array([[3, 3], [3, 3]]))
    """

    world = "Hurdler-v0"
    suites = ("evogym",)
    world_file = "worlds/evogym/Hurdler-v0.json"
    robot_cell = (2, 4)
    design_space = (5, 5)
    curriculum = ((3, 3), (5, 5))
    max_steps = 1000
    floor_sight = 5

    @classmethod
    def task_obs(cls, s):
        return [s.vel, cls.column(s.theta)], [s.floor]

    @classmethod
    def reward(cls, prev, cur, options):
        flipped = cls.upside_down(cur.theta)
        return cls.moved(prev, cur) - 3.0 * flipped, flipped
