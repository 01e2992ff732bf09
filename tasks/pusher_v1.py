"""Pusher-v1: push a box to the right, starting beside it on its far side (EvoGym's Pusher-v1)."""

import numpy as np

from cuco_bench.envs import VoxelTaskEnv


class PusherV1(VoxelTaskEnv):
    """
    ## Description
    As Pusher-v0, but the robot starts at cell (13, 1), to the right of the soft 3×2 box (bottom-left at
    cell (8, 1)), and must get round it to push it right (EvoGym's Pusher-v1,
    ``PushSmallRectOnOppositeSide``; its world file ``Pusher-v1.json``).

    ## Action Space
    ``Box(-1, 1)`` per actuator (flat) or per grid cell (modular); the simulator gets clip(1 + a, 0.6, 1.6).

    ## Observation Space
    | part | size | meaning |
    |---|---|---|
    | v_robot | 2 | robot mean velocity |
    | p_box − p_robot | 2 | box COM relative to the robot COM |
    | v_box | 2 | box mean velocity |
    | P | 2N | robot points relative to its COM, all x then all y (flat view only) |

    ## Rewards
    0.5·Δx_robot + 0.75·Δx_box − Δ|x_box − x_robot|, plus 10·Δy_box while the box is below y = 0; +1 once
    when the robot COM passes x = 6.9; −3 for an unstable step.

    ## Starting State
    Robot and box at rest; deterministic.

    ## Episode End
    Terminates when the robot COM passes x = 6.9 or a step is unstable; truncates after 600 steps.

    ## Arguments
    ``body`` (up to 5×5), ``obs_view``, ``design_shape``, ``render_mode``.

    ## Example
    >>> import gymnasium, numpy as np
    >>> env = gymnasium.make("cuco_bench/Pusher-v1", body=np.array([[3, 3], [3, 3]]))
    """

    world = "Pusher-v1"
    suites = ("evogym",)
    world_file = "worlds/evogym/Pusher-v1.json"
    robot_cell = (13, 1)
    design_space = (5, 5)
    curriculum = ((3, 3), (5, 5))
    max_steps = 600

    @classmethod
    def task_obs(cls, s):
        return [s.vel, cls.relative(s, "package"), s.objects["package"].vel], []

    @classmethod
    def reward(cls, prev, cur, options):
        r = 0.75 * cls.moved(prev, cur, "package") + 0.5 * cls.moved(prev, cur) + cls.closer(prev, cur, "package")
        box_y = cur.objects["package"].com[:, 1]
        r = r + np.where(box_y < 0.0, 10.0 * cls.moved(prev, cur, "package", axis=1), 0.0)
        done = cur.com[:, 0] > 6.9
        return r + done, done
