"""BeamToppler: topple a beam off its pegs (EvoGym's BeamToppler-v0)."""

import numpy as np

from cuco_bench.envs import VoxelTaskEnv


class BeamToppler(VoxelTaskEnv):
    """
    ## Description
    A rigid 10×2 beam lies on two fixed pegs; the robot, starting at cell (1, 1) on the ground,
    reaches it and knocks it down (EvoGym's BeamToppler-v0, ``ToppleBeam``; its world file
    ``BeamToppler-v0.json``).

    ## Action Space
    ``Box(-1, 1)`` per actuator (flat) or per grid cell (modular); the simulator gets clip(1 + a, 0.6, 1.6).

    ## Observation Space
    | part | size | meaning |
    |---|---|---|
    | p_beam − p_robot | 2 | the beam's COM relative to the robot COM |
    | v_robot | 2 | robot mean velocity |
    | v_beam | 2 | the beam's mean velocity |
    | θ_beam | 1 | the beam's orientation in [0, 2π) |
    | P | 2N | robot points relative to its COM (flat view only) |

    ## Rewards
    Δ(−|x_beam − x_robot|) + |Δx_beam| + 3·|Δy_beam| − 10·Δy_beam; +1 once when the beam's COM is left
    of x = 0.2; −3 for an unstable step.

    ## Starting State
    Robot and beam at rest; deterministic.

    ## Episode End
    Terminates when the beam's COM is left of x = 0.2 or at an unstable step; truncates after 1000 steps.

    ## Arguments
    ``body`` (up to 5×5), ``obs_view``, ``design_shape``, ``render_mode``.

    ## Example
    >>> import gymnasium, numpy as np
    >>> env = gymnasium.make("cuco_bench/BeamToppler-v0", body=np.array([[3, 3], [3, 3]]))
    """

    world = "BeamToppler-v0"
    suites = ("evogym",)
    world_file = "worlds/evogym/BeamToppler-v0.json"
    robot_cell = (1, 1)
    design_space = (5, 5)
    curriculum = ((3, 3), (5, 5))
    max_steps = 1000

    @classmethod
    def task_obs(cls, s):
        beam = s.objects["beam"]
        return [cls.relative(s, "beam"), s.vel, beam.vel, cls.column(beam.theta)], []

    @classmethod
    def reward(cls, prev, cur, options):
        dx, dy = cls.moved(prev, cur, "beam"), cls.moved(prev, cur, "beam", axis=1)
        r = cls.closer(prev, cur, "beam") + np.abs(dx) + 3.0 * np.abs(dy) - 10.0 * dy
        done = cur.objects["beam"].com[:, 0] < 0.2
        return r + done, done
