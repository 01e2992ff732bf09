"""BidirectionalWalker: walk to a sequence of goals, left and right (EvoGym's BidirectionalWalker-v0)."""

import numpy as np

from cuco_bench.envs import VoxelTaskEnv

START_X, LOW, HIGH, DISTANCE = 35, 20, 50, 100  # EvoGym's draw: goals in [20, 50) voxels, 100 voxels of walking
MAX_GOALS = 128
REACHED = 0.2  # a goal is reached within two voxels of it


class BidirectionalWalker(VoxelTaskEnv):
    """
    ## Description
    The robot, starting at cell (33, 1) on flat ground, walks to one goal x after another (EvoGym's
    BidirectionalWalker-v0, ``BiWalk``; its world file ``BidirectionalWalker-v0.json``). The goals are
    drawn at every reset as EvoGym draws them: from x = 35 voxels, each next goal a whole voxel in
    [20, 50), until the walk from goal to goal adds up to 100 voxels or more.

    ## Action Space
    ``Box(-1, 1)`` per actuator (flat) or per grid cell (modular); the simulator gets clip(1 + a, 0.6, 1.6).

    ## Observation Space
    | part | size | meaning |
    |---|---|---|
    | v_robot | 2 | robot mean velocity |
    | P | 2N | robot points relative to its COM (flat view only) |
    | k | 1 | the index of the goal the last step walked to (0 at the start) |
    | x_goal | 1 | that goal's x |
    | x_goal − x_robot | 1 | how far it lies from the robot COM |

    ## Rewards
    Δ(−|x_goal − x_robot|) for the goal in force; a goal is reached when the COM ends a step within 0.2
    of it, and the step's reward is then the next goal's term, for the same step (again, as long as goals
    are reached); +1 when the last goal is reached; −3 for an unstable step.

    ## Starting State
    The robot at rest; the goals drawn from the env's generator (``reset(seed=...)``), or ``goals``.

    ## Episode End
    Terminates when the last goal is reached or at an unstable step; truncates after 1000 steps.

    ## Arguments
    ``body`` (up to 5×5), ``obs_view``, ``design_shape``, ``render_mode``, ``goals`` (None: drawn; or a
    sequence of goal x positions in voxels, e.g. (47, 32, 44)).

    ## Example
    >>> import gymnasium, numpy as np
    >>> env = gymnasium.make("cuco_bench/BidirectionalWalker-v0", body=np.array([[3, 3], [3, 3]]))
    """

    world = "BidirectionalWalker-v0"
    suites = ("evogym",)
    world_file = "worlds/evogym/BidirectionalWalker-v0.json"
    robot_cell = (33, 1)
    design_space = (5, 5)
    curriculum = ((3, 3), (5, 5))
    max_steps = 1000

    @classmethod
    def options(cls):
        return {"goals": None}

    @staticmethod
    def draw_goals(rng) -> list:
        """One episode's goals (voxels), drawn as EvoGym draws them."""
        x, walked, goals = START_X, 0, []
        while walked < DISTANCE and len(goals) < MAX_GOALS:
            nxt = int(rng.integers(LOW, HIGH))
            walked += abs(x - nxt)
            x = nxt
            goals.append(nxt)
        return goals

    @classmethod
    def memory(cls, n, options, rng):
        given = options["goals"]
        if given is not None and (len(given) == 0 or len(given) > MAX_GOALS):
            raise ValueError(f"{cls.__name__}: goals must hold 1 to {MAX_GOALS} x positions, got {len(given)}")
        goals = np.full((n, MAX_GOALS), -1, dtype=np.int64)
        count = np.zeros(n, dtype=np.int64)
        for i in range(n):
            g = [int(v) for v in given] if given is not None else cls.draw_goals(rng)
            goals[i, : len(g)] = g
            count[i] = len(g)
        zero = np.zeros(n, dtype=np.int64)
        return {"goals": goals, "count": count, "goal": zero, "shown": zero.copy()}

    @classmethod
    def task_obs(cls, s):
        m = s.memory
        gx = np.take_along_axis(m["goals"], m["shown"][:, None], axis=1)[:, 0] * 0.1
        return [s.vel], [cls.column(m["shown"].astype(float)), cls.column(gx), cls.column(gx - s.com[:, 0])]

    @classmethod
    def reward(cls, prev, cur, options):
        m = cur.memory
        m["shown"][:] = m["goal"]  # the goal this step walked to
        x0, x1 = prev.com[:, 0], cur.com[:, 0]
        r = np.zeros(len(x0))
        active = m["goal"] < m["count"]
        while active.any():
            gx = np.take_along_axis(m["goals"], np.minimum(m["goal"], MAX_GOALS - 1)[:, None], axis=1)[:, 0] * 0.1
            reached = np.abs(gx - x1) < REACHED
            r = np.where(active, np.abs(gx - x0) - np.abs(gx - x1), r)
            m["goal"] += active & reached
            active = active & reached & (m["goal"] < m["count"])
        done = m["goal"] >= m["count"]
        return r + done, done
