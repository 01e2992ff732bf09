"""Traverser: walk across a pit filled with loose rigid blocks (EvoGym's Traverser-v0)."""

from functools import cache

from cuco_bench.envs import VoxelTaskEnv
from cuco_bench.sim import load_map, read_evogym_object
from cuco_bench.sim.maps import world_path

# the blocks EvoGym's BlockSoup puts in the pit: (x, y, size) of each, named block_0, block_1, ... in order
BLOCKS = [
    (20, 1, 3), (24, 1, 3), (27, 1, 2), (31, 1, 3), (34, 1, 3), (38, 1, 2), (41, 1, 3), (45, 1, 3),
    (21, 4, 3), (24, 4, 2), (26, 4, 1), (29, 4, 2), (31, 4, 3), (34, 4, 2), (36, 4, 2), (40, 4, 3),
    (43, 4, 2), (46, 4, 3),
] + [(x, 7, 2) for x in range(20, 45, 3)]  # fmt: skip
BLOCK_NAMES = tuple(f"block_{i}" for i in range(len(BLOCKS)))


@cache
def block_soup(module: str) -> dict:
    """Traverser-v0's world file with the blocks placed, each read from EvoGym's template files."""
    m = load_map("Traverser-v0", module, "worlds/evogym/Traverser-v0.json")
    blocks = [
        read_evogym_object(world_path("", module, f"worlds/evogym/rigid_{s}x{s}.json"), name, x, y)
        for name, (x, y, s) in zip(BLOCK_NAMES, BLOCKS)
    ]
    return {**m, "objects": m["objects"] + blocks}


class Traverser(VoxelTaskEnv):
    """
    ## Description
    A pit between x = 2.0 and 4.9 is filled with 27 loose rigid blocks (1×1 to 3×3, EvoGym's
    ``rigid_*.json``); the robot, starting at cell (1, 9) on the ledge to the left, walks right across
    them (EvoGym's Traverser-v0, ``BlockSoup``; its world file ``Traverser-v0.json``).

    ## Action Space
    ``Box(-1, 1)`` per actuator (flat) or per grid cell (modular); the simulator gets clip(1 + a, 0.6, 1.6).

    ## Observation Space
    | part | size | meaning |
    |---|---|---|
    | v_robot | 2 | robot mean velocity |
    | θ_robot | 1 | robot orientation in [0, 2π) |
    | P | 2N | robot points relative to its COM (flat view only) |
    | h(5) | 11 | floor view over the ground and the blocks, clipped to [0, 0.5] |

    ## Rewards
    Δx of the robot COM; +2 once when it passes x = 5.9; −3 for an unstable step.

    ## Starting State
    The robot and the blocks at rest; deterministic.

    ## Episode End
    Terminates past x = 5.9 or at an unstable step; truncates after 600 steps.

    ## Arguments
    ``body`` (up to 5×5), ``obs_view``, ``design_shape``, ``render_mode``.

    ## Example
    >>> import gymnasium, numpy as np
    >>> env = gymnasium.make("cuco_bench/Traverser-v0", body=np.array([[3, 3], [3, 3]]))
    """

    world = "Traverser-v0"
    suites = ("evogym",)
    world_file = "worlds/evogym/Traverser-v0.json"
    robot_cell = (1, 9)
    design_space = (5, 5)
    curriculum = ((3, 3), (5, 5))
    max_steps = 600
    floor_sight = 5
    floor_objects = ("ground",) + BLOCK_NAMES

    @classmethod
    def world_map(cls):
        return {**block_soup(cls.__module__), "robot_cell": list(cls.robot_cell)}

    @classmethod
    def task_obs(cls, s):
        return [s.vel, cls.column(s.theta)], [s.floor]

    @classmethod
    def reward(cls, prev, cur, options):
        goal = cur.com[:, 0] > 5.9
        return cls.moved(prev, cur) + 2.0 * goal, goal
