"""BridgeWalker: walk across a soft rope bridge (EvoGym's BridgeWalker-v0)."""

from cuco_bench.envs import VoxelTaskEnv


class BridgeWalker(VoxelTaskEnv):
    """
    ## Description
    The robot walks right across a bridge of soft voxels slung between fixed pillars, which sags
    under it (EvoGym's BridgeWalker-v0, ``SoftBridge``; its world file ``BridgeWalker-v0.json``), starting at
    cell (2, 5).

    ## Action Space
    ``Box(-1, 1)`` per actuator (flat) or per grid cell (modular); the simulator gets clip(1 + a, 0.6, 1.6).

    ## Observation Space
    | part | size | meaning |
    |---|---|---|
    | v_robot | 2 | robot mean velocity |
    | θ_robot | 1 | robot orientation in [0, 2π) |
    | P | 2N | robot points relative to its COM (flat view only) |

    ## Rewards
    Δx of the robot COM; +1 once when it passes x = 6.0; −3 for an unstable step.

    ## Starting State
    The robot and the bridge at rest; deterministic.

    ## Episode End
    Terminates past x = 6.0 or at an unstable step; truncates after 500 steps.

    ## Arguments
    ``body`` (up to 5×5), ``obs_view``, ``design_shape``, ``render_mode``.

    ## Example
    >>> import gymnasium, numpy as np
    >>> env = gymnasium.make("cuco_bench/BridgeWalker-v0", body=np.array([[3, 3], [3, 3]]))
    """

    world = "BridgeWalker-v0"
    suites = ("evogym",)
    world_file = "worlds/evogym/BridgeWalker-v0.json"
    robot_cell = (2, 5)
    design_space = (5, 5)
    curriculum = ((3, 3), (5, 5))
    max_steps = 500

    @classmethod
    def task_obs(cls, s):
        return [s.vel, cls.column(s.theta)], []

    @classmethod
    def reward(cls, prev, cur, options):
        done = cur.com[:, 0] > 6.0
        return cls.moved(prev, cur) + done, done
