"""Flipper: turn somersaults to the left (EvoGym's Flipper-v0)."""

import numpy as np

from cuco_bench.envs import VoxelTaskEnv


class Flipper(VoxelTaskEnv):
    """
    ## Description
    The robot, starting at cell (60, 1) on flat ground, rotates counter-clockwise as far as it can, one
    somersault after another (EvoGym's Flipper-v0, ``Flipping``; its world file ``Flipper-v0.json``).

    ## Action Space
    ``Box(-1, 1)`` per actuator (flat) or per grid cell (modular); the simulator gets clip(1 + a, 0.6, 1.6).

    ## Observation Space
    | part | size | meaning |
    |---|---|---|
    | θ_robot | 1 | robot orientation in [0, 2π) |
    | P | 2N | robot points relative to its COM (flat view only) |

    ## Rewards
    The change of the robot's unwrapped orientation: θ plus 2π per whole turn counted so far (a step from
    above 5π/3 to below π/3 counts one more turn, the reverse one less); −3 for an unstable step.

    ## Starting State
    The robot at rest, no turns counted; deterministic.

    ## Episode End
    Terminates when the robot COM passes x = 0.1 leftwards or at an unstable step; truncates after 600
    steps.

    ## Arguments
    ``body`` (up to 5×5), ``obs_view``, ``design_shape``, ``render_mode``.

    ## Example
    >>> import gymnasium, numpy as np
    >>> env = gymnasium.make("cuco_bench/Flipper-v0", body=np.array([[3, 3], [3, 3]]))
    """

    world = "Flipper-v0"
    suites = ("evogym",)
    world_file = "worlds/evogym/Flipper-v0.json"
    robot_cell = (60, 1)
    design_space = (5, 5)
    curriculum = ((3, 3), (5, 5))
    max_steps = 600

    @classmethod
    def memory(cls, n, options, rng):
        return {"turns": np.zeros(n, dtype=np.int64)}  # whole counter-clockwise turns so far

    @classmethod
    def task_obs(cls, s):
        return [cls.column(s.theta)], []

    @classmethod
    def reward(cls, prev, cur, options):
        turns = cur.memory["turns"]
        before = turns * 2 * np.pi + prev.theta
        turns -= (prev.theta < np.pi / 3) & (cur.theta > 5 * np.pi / 3)
        turns += (prev.theta > 5 * np.pi / 3) & (cur.theta < np.pi / 3)
        after = turns * 2 * np.pi + cur.theta
        return after - before, cur.com[:, 0] < 0.1
