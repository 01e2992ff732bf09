"""PlatformJumper: hop right across floating platforms without falling or flipping (EvoGym's PlatformJumper-v0)."""

import numpy as np

from cuco_bench.envs import VoxelTaskEnv


class PlatformJumper(VoxelTaskEnv):
    """
    ## Description
    The robot travels right across platforms at different heights with gaps between them (EvoGym's
    PlatformJumper-v0, paper Appendix A), starting at cell (1, 6) on the first platform.

    ## Action Space
    ``Box(-1, 1)`` per actuator (flat) or per grid cell (modular); the simulator gets clip(1 + a, 0.6, 1.6).

    ## Observation Space
    | part | size | meaning |
    |---|---|---|
    | v_robot | 2 | robot mean velocity |
    | θ_robot | 1 | robot orientation in [0, 2π) |
    | P | 2N | robot points relative to its COM (flat view only) |
    | h(5) | 11 | floor view in 11 windows, clipped to [0, 0.5] |

    ## Rewards
    Δx of the robot COM; −3 when the COM falls below y = 0.4 and −3 when the robot is upside down
    (θ ∈ (π/2, 3π/2)), both together −6; −3 for an unstable step.

    ## Starting State
    The robot at rest; deterministic.

    ## Episode End
    Terminates when it falls, flips or a step is unstable; truncates after 1000 steps.

    ## Arguments
    ``body`` (up to 5×5), ``obs_view``, ``design_shape``, ``render_mode``.

    ## Example
    >>> import gymnasium, numpy as np
    >>> env = gymnasium.make("cuco_bench/PlatformJumper-v0", body=np.array([[3, 3], [3, 3]]))
    """

    world = "PlatformJumper-v0"
    suites = ("paper", "evogym")
    design_space = (5, 5)
    curriculum = ((3, 3), (5, 5))
    max_steps = 1000
    floor_sight = 5

    @classmethod
    def task_obs(cls, s):
        return [s.vel, s.theta[:, None]], [s.floor]

    @classmethod
    def reward(cls, prev, cur, options):
        r = cur.com[:, 0] - prev.com[:, 0]
        fell = cur.com[:, 1] < 0.4
        flipped = (cur.theta > np.pi / 2) & (cur.theta < 3 * np.pi / 2)
        return r - 3.0 * fell - 3.0 * flipped, fell | flipped
