"""Climber: climb up a vertical pipe (EvoGym's Climber-v0)."""

from cuco_bench.envs import VoxelTaskEnv


class Climber(VoxelTaskEnv):
    """
    ## Description
    The robot climbs up inside a vertical pipe five voxels wide (EvoGym's Climber-v0, paper Appendix
    A), starting at cell (1, 1) at its bottom.

    ## Action Space
    ``Box(-1, 1)`` per actuator (flat) or per grid cell (modular); the simulator gets clip(1 + a, 0.6, 1.6).

    ## Observation Space
    | part | size | meaning |
    |---|---|---|
    | v_robot | 2 | robot mean velocity |
    | P | 2N | robot points relative to its COM (flat view only) |

    ## Rewards
    Δy of the robot COM; +1 once when it passes y = 8.6; −3 for an unstable step.

    ## Starting State
    The robot at rest; deterministic.

    ## Episode End
    Terminates past y = 8.6 or at an unstable step; truncates after 400 steps.

    ## Arguments
    ``body`` (up to 5×5), ``obs_view``, ``design_shape``, ``render_mode``.

    ## Example
    >>> import gymnasium, numpy as np
    >>> env = gymnasium.make("cuco_bench/Climber-v0", body=np.array([[3, 3], [3, 3]]))
    """

    world = "Climber-v0"
    suites = ("paper", "evogym")
    design_space = (5, 5)
    curriculum = ((3, 3), (5, 5))
    max_steps = 400

    @classmethod
    def task_obs(cls, s):
        return [s.vel], []

    @classmethod
    def reward(cls, prev, cur, options):
        r = cur.com[:, 1] - prev.com[:, 1]
        done = cur.com[:, 1] > 8.6
        return r + done, done
