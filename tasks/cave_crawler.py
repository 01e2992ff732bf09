"""CaveCrawler: crawl through a low cave with soft walls (EvoGym's CaveCrawler-v0)."""

from cuco_bench.envs import VoxelTaskEnv


class CaveCrawler(VoxelTaskEnv):
    """
    ## Description
    The robot crawls right through a cave whose ceiling and walls mix fixed and soft voxels
    (EvoGym's CaveCrawler-v0, ``Duck``; its world file ``CaveCrawler-v0.json``), starting at cell (1, 2).

    ## Action Space
    ``Box(-1, 1)`` per actuator (flat) or per grid cell (modular); the simulator gets clip(1 + a, 0.6, 1.6).

    ## Observation Space
    | part | size | meaning |
    |---|---|---|
    | v_robot | 2 | robot mean velocity |
    | P | 2N | robot points relative to its COM (flat view only) |
    | h(5) | 11 | floor view: height of the COM above the cave in 11 windows, clipped to [0, 0.5] |
    | c(5) | 11 | ceiling view: distance from the COM up to the cave in 11 windows, clipped to [0, 0.5] |

    ## Rewards
    Δx of the robot COM; +1 once when it passes x = 6.9; −3 for an unstable step.

    ## Starting State
    The robot and the cave at rest; deterministic.

    ## Episode End
    Terminates past x = 6.9 or at an unstable step; truncates after 1000 steps.

    ## Arguments
    ``body`` (up to 5×5), ``obs_view``, ``design_shape``, ``render_mode``.

    ## Example
    >>> import gymnasium, numpy as np
    >>> env = gymnasium.make("cuco_bench/CaveCrawler-v0", body=np.array([[3, 3], [3, 3]]))
    """

    world = "CaveCrawler-v0"
    suites = ("evogym",)
    world_file = "worlds/evogym/CaveCrawler-v0.json"
    robot_cell = (1, 2)
    design_space = (5, 5)
    curriculum = ((3, 3), (5, 5))
    max_steps = 1000
    floor_sight = 5
    floor_objects = ("terrain",)
    ceiling_sight = 5
    ceiling_objects = ("terrain",)

    @classmethod
    def task_obs(cls, s):
        return [s.vel], [s.floor, s.ceiling]

    @classmethod
    def reward(cls, prev, cur, options):
        done = cur.com[:, 0] > 6.9
        return cls.moved(prev, cur) + done, done
