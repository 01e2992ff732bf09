"""BeamSlider: slide a beam along its pegs (EvoGym's BeamSlider-v0)."""

from cuco_bench.envs import VoxelTaskEnv


class BeamSlider(VoxelTaskEnv):
    """
    ## Description
    A rigid 10×2 beam rests on a row of fixed pegs; the robot, starting at cell (1, 1), pushes it
    along them (EvoGym's BeamSlider-v0, ``SlideBeam``; its world file ``BeamSlider-v0.json``).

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
    Δ(−|x_beam − x_robot|) + Δx_beam; +1 once when the beam's COM is left of x = 0.2; −3 for an
    unstable step.

    ## Starting State
    Robot and beam at rest; deterministic.

    ## Episode End
    Terminates when the beam's COM is left of x = 0.2 or at an unstable step; truncates after 1000 steps.

    ## Arguments
    ``body`` (up to 5×5), ``obs_view``, ``design_shape``, ``render_mode``.

    ## Example
    >>> import gymnasium, numpy as np
    >>> env = gymnasium.make("cuco_bench/BeamSlider-v0", body=np.array([[3, 3], [3, 3]]))
    """

    world = "BeamSlider-v0"
    suites = ("evogym",)
    world_file = "worlds/evogym/BeamSlider-v0.json"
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
        r = cls.closer(prev, cur, "beam") + cls.moved(prev, cur, "beam")
        done = cur.objects["beam"].com[:, 0] < 0.2
        return r + done, done
