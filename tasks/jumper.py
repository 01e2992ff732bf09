"""Jumper: jump as high as possible without drifting sideways (EvoGym's Jumper-v0)."""

import numpy as np

from cuco_bench.envs import VoxelTaskEnv


class Jumper(VoxelTaskEnv):
    """
    ## Description
    The robot jumps in place on flat ground between two walls (EvoGym's Jumper-v0, paper Appendix A),
    starting at cell (32, 1).

    ## Action Space
    ``Box(-1, 1)`` per actuator (flat) or per grid cell (modular); the simulator gets clip(1 + a, 0.6, 1.6).

    ## Observation Space
    | part | size | meaning |
    |---|---|---|
    | v_robot | 2 | robot mean velocity |
    | P | 2N | robot points relative to its COM (flat view only) |
    | h(2) | 5 | floor view in 5 windows, clipped to [0, 0.5] |

    ## Rewards
    10·Δy_robot − 5·|Δx_robot| each step; −3 for an unstable step.

    ## Starting State
    The robot at rest; deterministic.

    ## Episode End
    Terminates only at an unstable step; truncates after 500 steps.

    ## Arguments
    ``body`` (up to 7×7), ``obs_view``, ``design_shape``, ``render_mode``.

    ## Example
    >>> import gymnasium, numpy as np
    >>> env = gymnasium.make("cuco_bench/Jumper-v0", body=np.array([[3, 3], [3, 3]]))
    """

    world = "Jumper-v0"
    suites = ("paper", "evogym")
    design_space = (7, 7)
    curriculum = ((3, 3), (5, 5), (7, 7))
    max_steps = 500
    # what CuCo does on this task (the official code's settings for Jumper: docs/plugins.md, "CuCo's hints")
    cuco_hints = {"learn_std": True, "init_std": 1.0, "task_mlp": True, "inherit_morphology": False}
    floor_sight = 2

    @classmethod
    def task_obs(cls, s):
        return [s.vel], [s.floor]

    @classmethod
    def reward(cls, prev, cur, options):
        d = cur.com - prev.com
        return 10.0 * d[:, 1] - 5.0 * np.abs(d[:, 0]), np.zeros(len(d), dtype=bool)
