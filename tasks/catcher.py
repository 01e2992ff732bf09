"""Catcher: catch a box that falls from the sky (EvoGym's Catcher-v0)."""

from functools import cache

import numpy as np

from cuco_bench.envs import VoxelTaskEnv
from cuco_bench.sim import load_map, read_evogym_object
from cuco_bench.sim.maps import world_path

PACKAGE, PEG1, PEG2 = (21, 41), (17, 39), (19, 25)  # EvoGym's cells for the box and the two pegs, before the offset
OFFSET_X, OFFSET_Y = (-6, 4), (0, 5)  # the offset's range (both ends included), drawn at every reset


@cache
def catcher_map(module: str, dx: int, dy: int) -> dict:
    """Walker-v0's ground with the soft box and the two fixed pegs above it, moved by (dx, dy) cells."""
    m = load_map("Catcher-v0", module, "worlds/evogym/Walker-v0.json")
    package = world_path("", module, "worlds/evogym/package.json")
    peg = world_path("", module, "worlds/evogym/peg.json")
    objects = [
        read_evogym_object(package, "package", PACKAGE[0] + dx, PACKAGE[1] + dy),
        read_evogym_object(peg, "peg1", PEG1[0] + dx, PEG1[1] + dy),
        read_evogym_object(peg, "peg2", PEG2[0] + dx, PEG2[1] + dy),
    ]
    return {**m, "name": "Catcher-v0", "robot_cell": [22, 1], "objects": m["objects"] + objects}


class Catcher(VoxelTaskEnv):
    """
    ## Description
    A soft 3×2 box starts high above the ground, on a fixed peg, with a second peg below it; it falls,
    and the robot, starting at cell (22, 1), gets under it and catches it before it hits the ground
    (EvoGym's Catcher-v0, ``CatchSmallRect``; the world is ``Walker-v0.json`` with ``package.json`` and two
    ``peg.json``). At every reset the box and the pegs move together by an offset of (−6 .. 4, 0 .. 5)
    cells drawn from the env's generator (``reset(seed=...)``), or by the option ``offset``.

    ## Action Space
    ``Box(-1, 1)`` per actuator (flat) or per grid cell (modular); the simulator gets clip(1 + a, 0.6, 1.6).

    ## Observation Space
    | part | size | meaning |
    |---|---|---|
    | p_box − p_robot | 2 | box COM relative to the robot COM |
    | v_robot | 2 | robot mean velocity |
    | v_box | 2 | box mean velocity |
    | θ_box | 1 | box orientation in [0, 2π) |
    | P | 2N | robot points relative to its COM (flat view only) |

    ## Rewards
    Δ(−|x_box − x_robot|), plus 10·Δy_box while the box is below y = 0.5; −3 for an unstable step.

    ## Starting State
    Robot and box at rest, the box and pegs at the episode's offset.

    ## Episode End
    Terminates only at an unstable step; truncates after 400 steps.

    ## Arguments
    ``body`` (up to 5×5), ``obs_view``, ``design_shape``, ``render_mode``, ``offset`` (None: drawn at every
    reset; or (dx, dy) cells, e.g. (0, 3)).

    ## Example
    >>> import gymnasium, numpy as np
    >>> env = gymnasium.make("cuco_bench/Catcher-v0", body=np.array([[3, 3], [3, 3]]))
    """

    world = "Catcher-v0"
    suites = ("evogym",)
    world_file = "worlds/evogym/Walker-v0.json"
    robot_cell = (22, 1)
    design_space = (5, 5)
    curriculum = ((3, 3), (5, 5))
    max_steps = 400

    @classmethod
    def options(cls):
        return {"offset": None}

    @classmethod
    def world_map(cls):
        return catcher_map(cls.__module__, 0, 0)

    @classmethod
    def episode_map(cls, rng, options):
        if options["offset"] is not None:
            dx, dy = (int(v) for v in options["offset"])
            if not (OFFSET_X[0] <= dx <= OFFSET_X[1] and OFFSET_Y[0] <= dy <= OFFSET_Y[1]):
                raise ValueError(f"{cls.__name__}: offset {options['offset']} lies outside {OFFSET_X} x {OFFSET_Y}")
        else:
            dx = int(rng.integers(OFFSET_X[0], OFFSET_X[1] + 1))
            dy = int(rng.integers(OFFSET_Y[0], OFFSET_Y[1] + 1))
        return catcher_map(cls.__module__, dx, dy)

    @classmethod
    def task_obs(cls, s):
        box = s.objects["package"]
        return [cls.relative(s, "package"), s.vel, box.vel, cls.column(box.theta)], []

    @classmethod
    def reward(cls, prev, cur, options):
        r = cls.closer(prev, cur, "package")
        low = cur.objects["package"].com[:, 1] < 0.5
        return r + np.where(low, 10.0 * cls.moved(prev, cur, "package", axis=1), 0.0), np.zeros(len(r), dtype=bool)
