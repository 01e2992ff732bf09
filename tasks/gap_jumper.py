"""GapJumper: jump across gaps between platforms without falling (EvoGym's GapJumper-v0)."""

from cuco_bench.envs import VoxelTaskEnv


class GapJumper(VoxelTaskEnv):
    """
    ## Description
    The robot travels right across five floating platforms separated by gaps (EvoGym's GapJumper-v0,
    ``Gaps``; its world file ``GapJumper-v0.json``), starting at cell (1, 6) on the first.

    ## Action Space
    ``Box(-1, 1)`` per actuator (flat) or per grid cell (modular); the simulator gets clip(1 + a, 0.6, 1.6).

    ## Observation Space
    | part | size | meaning |
    |---|---|---|
    | v_robot | 2 | robot mean velocity |
    | θ_robot | 1 | robot orientation in [0, 2π) |
    | P | 2N | robot points relative to its COM (flat view only) |
    | h(5) | 11 | floor view: height of the COM above the platforms in 11 windows, clipped to [0, 0.5] |

    ## Rewards
    Δx of the robot COM; −3 when the COM falls below y = 0.4; −3 for an unstable step.

    ## Starting State
    The robot at rest; deterministic.

    ## Episode End
    Terminates when it falls or at an unstable step; truncates after 1000 steps.

    ## Arguments
    ``body`` (up to 5×5), ``obs_view``, ``design_shape``, ``render_mode``.

    ## Example
    >>> import gymnasium, numpy as np
    >>> env = gymnasium.make("cuco_bench/GapJumper-v0", body=np.array([[3, 3], [3, 3]]))
    """

    world = "GapJumper-v0"
    suites = ("evogym",)
    world_file = "worlds/evogym/GapJumper-v0.json"
    robot_cell = (1, 6)
    design_space = (5, 5)
    curriculum = ((3, 3), (5, 5))
    max_steps = 1000
    floor_sight = 5
    floor_objects = ("platform_1", "platform_2", "platform_3", "platform_4", "platform_5")

    @classmethod
    def task_obs(cls, s):
        return [s.vel, cls.column(s.theta)], [s.floor]

    @classmethod
    def reward(cls, prev, cur, options):
        fell = cur.com[:, 1] < 0.4
        return cls.moved(prev, cur) - 3.0 * fell, fell
