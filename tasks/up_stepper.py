"""UpStepper: climb a staircase of rising steps (EvoGym's UpStepper-v0)."""

import numpy as np

from cuco_bench.envs import VoxelTaskEnv


class UpStepper(VoxelTaskEnv):
    """
    ## Description
    The robot climbs right up a staircase (EvoGym's UpStepper-v0, paper Appendix A), starting at cell
    (1, 1) on the lowest step.

    ## Action Space
    ``Box(-1, 1)`` per actuator (flat) or per grid cell (modular); the simulator gets clip(1 + a, 0.6, 1.6).

    ## Observation Space
    | part | size | meaning |
    |---|---|---|
    | v_robot | 2 | robot mean velocity |
    | θ_robot | 1 | robot orientation in [0, 2π) |
    | P | 2N | robot points relative to its COM (flat view only) |
    | h(5) | 11 | floor view: height of the COM above the terrain in 11 windows, clipped to [0, 0.5] |

    ## Rewards
    Δx of the robot COM; +2 once when it passes x = 6.9; −3 for an unstable step. With
    ``flip_termination=True`` (EvoGym's baselines' variant) also −3 when θ ∈ (π/2 − π/12, 3π/2 + π/12).

    ## Starting State
    The robot at rest; deterministic.

    ## Episode End
    Terminates past x = 6.9, at an unstable step, or (option) when flipped; truncates after 600 steps.

    ## Arguments
    ``body`` (up to 5×5), ``obs_view``, ``design_shape``, ``render_mode``, ``flip_termination`` (False).

    ## Example
    >>> import gymnasium, numpy as np
    >>> env = gymnasium.make("cuco_bench/UpStepper-v0", body=np.array([[3, 3], [3, 3]]))
    """

    world = "UpStepper-v0"
    suites = ("paper", "evogym")
    design_space = (5, 5)
    curriculum = ((3, 3), (5, 5))
    max_steps = 600
    floor_sight = 5

    @classmethod
    def options(cls):
        return {"flip_termination": False}

    @classmethod
    def task_obs(cls, s):
        return [s.vel, s.theta[:, None]], [s.floor]

    @classmethod
    def reward(cls, prev, cur, options):
        r = cur.com[:, 0] - prev.com[:, 0]
        goal = cur.com[:, 0] > 6.9
        r = r + 2.0 * goal
        done = goal
        if options["flip_termination"]:
            flipped = (cur.theta > np.pi / 2 - np.pi / 12) & (cur.theta < 3 * np.pi / 2 + np.pi / 12)
            r = r - 3.0 * flipped
            done = done | flipped
        return r, done
