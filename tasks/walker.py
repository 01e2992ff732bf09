"""Walker: walk as far as possible to the right on flat ground (EvoGym's Walker-v0)."""

from cuco_bench.envs import VoxelTaskEnv


class Walker(VoxelTaskEnv):
    """
    ## Description
    The robot walks right on flat ground (EvoGym's Walker-v0, paper Appendix A). Its bottom-left body
    cell starts at cell (1, 1), on a floor of 100 fixed voxels.

    ## Action Space
    ``Box(-1, 1)``: one entry per actuator (flat view) or per design-grid cell (modular view); the
    simulator gets clip(1 + a, 0.6, 1.6) as the actuator's target length ratio.

    ## Observation Space
    | part | size | meaning |
    |---|---|---|
    | v_robot | 2 | mean velocity of the robot's points |
    | P | 2N | robot point positions relative to its COM, all x then all y (flat view only) |

    The modular view has the design-grid tokens and mask instead of P, and ``task`` = v_robot.

    ## Rewards
    Δx of the robot's COM each step; +1 once when the COM passes x = 9.9; −3 for an unstable step.

    ## Starting State
    The robot at rest at its spawn cell; the episode is deterministic.

    ## Episode End
    Terminates when the COM passes x = 9.9 or a step is unstable; truncates after 500 steps.

    ## Arguments
    ``body`` (required, up to 7×7), ``obs_view`` ("flat" or "modular"), ``design_shape``, ``render_mode``.

    ## Example
    >>> import gymnasium, numpy as np
    >>> env = gymnasium.make("cuco_bench/Walker-v0", body=np.array([[3, 3], [3, 3]]))
    >>> obs, info = env.reset()
    """

    world = "Walker-v0"
    suites = ("paper", "evogym")
    design_space = (7, 7)
    curriculum = ((3, 3), (5, 5), (7, 7))
    max_steps = 500

    @classmethod
    def task_obs(cls, s):
        return [s.vel], []

    @classmethod
    def reward(cls, prev, cur, options):
        r = cur.com[:, 0] - prev.com[:, 0]
        done = cur.com[:, 0] > 9.9
        return r + done, done
