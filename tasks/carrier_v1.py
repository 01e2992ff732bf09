"""Carrier-v1: carry a box over a gap onto a table (EvoGym's Carrier-v1)."""

import numpy as np

from cuco_bench.envs import VoxelTaskEnv


class CarrierV1(VoxelTaskEnv):
    """
    ## Description
    A rigid 3×2 box rests on top of the robot, which carries it right towards a table beyond a drop
    (EvoGym's Carrier-v1, ``CarrySmallRectToTable``; its world file ``Carrier-v1.json``); the robot starts
    at cell (1, 4).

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
    Δ(−|4.0 − x_robot|) (the robot closing on x = 4.0), plus 10·Δy_box while the box is below
    y = 0.6 (0.4 once the box is past x = 2.0); −3 for an unstable step. (EvoGym's code also computes a term
    for the box's distance to x = 4.85 and overwrites it: it does not count.)

    ## Starting State
    Robot and box at rest; deterministic.

    ## Episode End
    Terminates only at an unstable step; truncates after 1000 steps.

    ## Arguments
    ``body`` (up to 5×5), ``obs_view``, ``design_shape``, ``render_mode``.

    ## Example
    >>> import gymnasium, numpy as np
    >>> env = gymnasium.make("cuco_bench/Carrier-v1", body=np.array([[3, 3], [3, 3]]))
    """

    world = "Carrier-v1"
    suites = ("evogym",)
    world_file = "worlds/evogym/Carrier-v1.json"
    robot_cell = (1, 4)
    design_space = (5, 5)
    curriculum = ((3, 3), (5, 5))
    max_steps = 1000

    @classmethod
    def task_obs(cls, s):
        return [s.vel, cls.relative(s, "package"), s.objects["package"].vel], []

    @classmethod
    def reward(cls, prev, cur, options):
        r = cls.closer(prev, cur, 4.0)
        box = cur.objects["package"].com
        low = box[:, 1] < np.where(box[:, 0] > 2.0, 0.4, 0.6)
        r = r + np.where(low, 10.0 * cls.moved(prev, cur, "package", axis=1), 0.0)
        return r, np.zeros(len(r), dtype=bool)
