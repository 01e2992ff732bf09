"""Pusher: push a box to the right while keeping up with it (EvoGym's Pusher-v0)."""

import numpy as np

from cuco_bench.envs import VoxelTaskEnv


class Pusher(VoxelTaskEnv):
    """
    ## Description
    The robot pushes a soft 3×2 box (bottom-left at cell (8, 1)) right along flat ground (EvoGym's
    Pusher-v0, paper Appendix A). The robot starts at cell (1, 1).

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
    0.5·Δx_robot + 0.75·Δx_box − Δ|x_box − x_robot|, plus 10·Δy_box while the box is below y = 0
    (falling off the end); +1 once when the robot COM passes x = 9.9; −3 for an unstable step.

    ## Starting State
    Robot and box at rest; deterministic.

    ## Episode End
    Terminates when the robot COM passes x = 9.9 or a step is unstable; truncates after 500 steps.

    ## Arguments
    ``body`` (up to 7×7), ``obs_view``, ``design_shape``, ``render_mode``.

    ## Example
    >>> import gymnasium, numpy as np
    >>> env = gymnasium.make("cuco_bench/Pusher-v0", body=np.array([[3, 3], [3, 3]]))
    """

    world = "Pusher-v0"
    suites = ("paper", "evogym")
    design_space = (7, 7)
    curriculum = ((3, 3), (5, 5), (7, 7))
    max_steps = 500

    @classmethod
    def task_obs(cls, s):
        return [s.vel, s.objects["package"].com - s.com, s.objects["package"].vel], []

    @classmethod
    def reward(cls, prev, cur, options):
        dxr = cur.com[:, 0] - prev.com[:, 0]
        dxb = cur.objects["package"].com[:, 0] - prev.objects["package"].com[:, 0]
        sep = np.abs(prev.objects["package"].com[:, 0] - prev.com[:, 0]) - np.abs(
            cur.objects["package"].com[:, 0] - cur.com[:, 0]
        )
        r = 0.75 * dxb + 0.5 * dxr + sep
        falling = cur.objects["package"].com[:, 1] < 0.0
        r = r + np.where(falling, 10.0 * (cur.objects["package"].com[:, 1] - prev.objects["package"].com[:, 1]), 0.0)
        done = cur.com[:, 0] > 9.9
        return r + done, done
