"""Carrier: carry a box on top of the robot to the right (EvoGym's Carrier-v0)."""

import numpy as np

from cuco_bench.envs import VoxelTaskEnv


class Carrier(VoxelTaskEnv):
    """
    ## Description
    A soft 3×2 box rests on top of the robot, which carries it right along flat ground without
    dropping it (EvoGym's Carrier-v0, ``CarrySmallRect``; its world file ``Carrier-v0.json``); the robot
    starts at cell (1, 1).

    ## Action Space
    ``Box(-1, 1)`` per actuator (flat) or per grid cell (modular); the simulator gets clip(1 + a, 0.6, 1.6).

    ## Observation Space
    | part | size | meaning |
    |---|---|---|
    | v_robot | 2 | robot mean velocity |
    | p_box − p_robot | 2 | the box's COM relative to the robot COM |
    | v_box | 2 | the box's mean velocity |
    | P | 2N | robot points relative to its COM (flat view only) |

    ## Rewards
    0.5·Δx_box + 0.5·Δx_robot, plus 10·Δy_box while the box is below y = 0.3; +1 once when the
    robot COM passes x = 9.9; −3 for an unstable step.

    ## Starting State
    Robot and box at rest; deterministic.

    ## Episode End
    Terminates past x = 9.9 or at an unstable step; truncates after 500 steps.

    ## Arguments
    ``body`` (up to 5×5), ``obs_view``, ``design_shape``, ``render_mode``.

    ## Example
    >>> import gymnasium, numpy as np
    >>> env = gymnasium.make("cuco_bench/Carrier-v0", body=np.array([[3, 3], [3, 3]]))
    """

    world = "Carrier-v0"
    suites = ("evogym",)
    world_file = "worlds/evogym/Carrier-v0.json"
    robot_cell = (1, 1)
    design_space = (5, 5)
    curriculum = ((3, 3), (5, 5))
    max_steps = 500

    @classmethod
    def task_obs(cls, s):
        return [s.vel, cls.relative(s, "package"), s.objects["package"].vel], []

    @classmethod
    def reward(cls, prev, cur, options):
        r = 0.5 * cls.moved(prev, cur, "package") + 0.5 * cls.moved(prev, cur)
        low = cur.objects["package"].com[:, 1] < 0.3
        r = r + np.where(low, 10.0 * cls.moved(prev, cur, "package", axis=1), 0.0)
        done = cur.com[:, 0] > 9.9
        return r + done, done
