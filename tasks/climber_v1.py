"""Climber-v1: climb up a pipe whose walls are partly soft (EvoGym's Climber-v1)."""

from cuco_bench.envs import VoxelTaskEnv


class ClimberV1(VoxelTaskEnv):
    """
    ## Description
    The robot climbs up a vertical pipe five voxels wide whose walls mix fixed and soft voxels, so they
    give under it (EvoGym's Climber-v1, ``Climb1``; its world file ``Climber-v1.json``), starting at
    cell (1, 1) at its bottom.

    ## Action Space
    ``Box(-1, 1)`` per actuator (flat) or per grid cell (modular); the simulator gets clip(1 + a, 0.6, 1.6).

    ## Observation Space
    | part | size | meaning |
    |---|---|---|
    | v_robot | 2 | robot mean velocity |
    | P | 2N | robot points relative to its COM (flat view only) |

    ## Rewards
    Δy of the robot COM; +1 once when it passes y = 6.5; −3 for an unstable step.

    ## Starting State
    The robot and the pipe at rest; deterministic.

    ## Episode End
    Terminates past y = 6.5 or at an unstable step; truncates after 600 steps.

    ## Arguments
    ``body`` (up to 5×5), ``obs_view``, ``design_shape``, ``render_mode``.

    ## Example
    >>> import gymnasium, numpy as np
    >>> env = gymnasium.make("cuco_bench/Climber-v1", body=np.array([[3, 3], [3, 3]]))
    """

    world = "Climber-v1"
    suites = ("evogym",)
    world_file = "worlds/evogym/Climber-v1.json"
    robot_cell = (1, 1)
    design_space = (5, 5)
    curriculum = ((3, 3), (5, 5))
    max_steps = 600

    @classmethod
    def task_obs(cls, s):
        return [s.vel], []

    @classmethod
    def reward(cls, prev, cur, options):
        done = cur.com[:, 1] > 6.5
        return cls.moved(prev, cur, axis=1) + done, done
