"""ObstacleTraverser-v1: walk over rougher ground (EvoGym's ObstacleTraverser-v1)."""

from cuco_bench.envs import VoxelTaskEnv


class ObstacleTraverserV1(VoxelTaskEnv):
    """
    ## Description
    The robot walks right over rough ground with steps and pits (EvoGym's ObstacleTraverser-v1,
    ``WalkingBumpy2``; its world file ``ObstacleTraverser-v1.json``), starting at cell (2, 4).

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
    Δx of the robot COM; +2 once when it passes x = 5.9; −3 for an unstable step.

    ## Starting State
    The robot at rest; deterministic.

    ## Episode End
    Terminates past x = 5.9 or at an unstable step; truncates after 1000 steps.

    ## Arguments
    ``body`` (up to 5×5), ``obs_view``, ``design_shape``, ``render_mode``.

    ## Example
    >>> import gymnasium, numpy as np
    >>> env = gymnasium.make("cuco_bench/ObstacleTraverser-v1", body=np.array([[3, 3], [3, 3]]))
    """

    world = "ObstacleTraverser-v1"
    suites = ("evogym",)
    world_file = "worlds/evogym/ObstacleTraverser-v1.json"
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
        goal = cur.com[:, 0] > 5.9
        return cls.moved(prev, cur) + 2.0 * goal, goal
