"""Gymnasium environments over the batched simulator: the task base class and the native vector env.

A task (``tasks/walker.py`` and the others) is a subclass of :class:`VoxelTaskEnv` that sets its
world, limits and observation parts, and writes its reward as one vectorised function of the state
before and after a step. :class:`TaskBatch` is the engine both envs share: N worlds in one
:class:`~cuco_bench.sim.BatchSim`, observations and rewards computed for all of them with numpy and
one compiled observation call. :class:`VoxelTaskEnv` is a batch of one; :class:`VoxelVectorEnv`
steps N envs (same or different bodies) with one simulator call per step.

Observation views (docs/design.md, "Tasks and observations"), chosen with ``obs_view``:

- ``"flat"``: EvoGym's vector, the task's parts around P = robot point positions relative to the
  robot's COM (all x, then all y), in EvoGym's point order.
- ``"modular"``: a dict with ``tokens`` (one 9-number token per cell of the design grid: the 4 corner
  positions relative to the robot COM, x of TL, TR, BL, BR then their y, and the material id; empty
  cells are zeros), ``mask`` (1 where the cell is empty) and ``task`` (the flat view without P).

Actions are ``Box(-1, 1)``: one entry per actuator (flat) or per grid cell (modular; entries of
non-actuator cells are ignored). The simulator receives clip(1 + a, 0.6, 1.6).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import gymnasium
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv

from .registry import resolve_task, task_names
from .sim import BatchSim, load_map, map_placements, task_world, validate_body
from .sim import constants as C
from .sim.observe import hull_areas, observe_objects, spans, terrain_view
from .sim.world import is_static

OBS_VIEWS = ("flat", "modular")
UNSTABLE_PENALTY = -3.0
OBS_BOUND = 1000.0  # |observation| bound of the spaces (EvoGym used 100; point speeds can pass that)


@dataclass
class ObjectState:
    """One object of the world in every env of a batch (arrays over envs): its centre of mass (the plain
    mean of its points), mean velocity, orientation (EvoGym's estimate, in [0, 2 pi)) and points."""

    com: np.ndarray  # (N, 2)
    vel: np.ndarray  # (N, 2)
    theta: np.ndarray  # (N,)
    ranges: np.ndarray | None = None  # (N, 2): its points [start, end) in ``snapshot``
    snapshot: np.ndarray | None = None  # every point's position in the batch at this state

    def points(self, i: int) -> np.ndarray:
        """(n, 2) positions of the object's points in env ``i``, in EvoGym's point order."""
        if self.snapshot is None:
            raise ValueError("this state holds no point positions")
        a, b = self.ranges[i]
        return self.snapshot[a:b]


@dataclass
class State:
    """What rewards and observations read, for every env of a batch (arrays over envs).

    ``com``, ``vel`` and ``theta`` are the robot's (also in ``robot``, with its points); ``objects``
    holds every other object of the world by its name in the map or world file (a box, a beam, a soft
    bridge, static terrain); ``floor`` and ``ceiling`` are the task's terrain views; ``memory`` is what
    the task carries from step to step (see :meth:`VoxelTaskEnv.memory`)."""

    com: np.ndarray  # (N, 2) robot centre of mass
    vel: np.ndarray  # (N, 2) robot mean velocity
    theta: np.ndarray  # (N,) robot orientation in [0, 2 pi)
    objects: dict = field(default_factory=dict)  # name -> ObjectState
    floor: np.ndarray | None = None  # (N, 2d + 1) floor view; (N, 0) where the task has none
    ceiling: np.ndarray | None = None  # (N, 2c + 1) ceiling view; (N, 0) where the task has none
    robot: ObjectState | None = None
    memory: dict = field(default_factory=dict)  # name -> (N, ...) array

    def __post_init__(self):
        n = len(self.com)
        if self.floor is None:
            self.floor = np.zeros((n, 0))
        if self.ceiling is None:
            self.ceiling = np.zeros((n, 0))
        if self.robot is None:
            self.robot = ObjectState(self.com, self.vel, self.theta)


class VoxelTaskEnv(gymnasium.Env):
    """Base class of the eight tasks: one robot ``body`` in the task's world (see each task's docstring).

    Subclasses set the class attributes below and implement :meth:`reward` and :meth:`task_obs`.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 1 / (C.DT * C.SUBSTEPS) / 10}

    world: str = ""  # the world's name (gymnasium id cuco_bench/<world>)
    suites: tuple[str, ...] = ()  # the suites it belongs to ("paper", "evogym"): --task suite:NAME
    # its map, relative to the task's package (default worlds/<world>.json): the project's map format or
    # one of EvoGym's own world files (cuco_bench.sim.evogym_files)
    world_file: str = ""
    robot_cell: tuple[int, int] | None = None  # the robot's bottom-left cell where the map names none
    design_space: tuple[int, int] = (7, 7)
    curriculum: tuple[tuple[int, int], ...] = ((3, 3), (5, 5), (7, 7))
    max_steps: int = 500
    floor_sight: int = 0  # d of the floor view h(d); 0 = not observed
    floor_objects: tuple[str, ...] | None = None  # the objects it sees (None: every static one)
    ceiling_sight: int = 0  # d of the ceiling view; 0 = not observed
    ceiling_objects: tuple[str, ...] | None = None  # the objects it sees (None: every static one)

    @classmethod
    def world_map(cls) -> dict:
        """The task's map (its objects and the robot's cell), read from ``world_file`` beside the task's
        module; the task's ``robot_cell``, when set, places the robot (an EvoGym world file has no cell)."""
        m = load_map(cls.world, cls.__module__, cls.world_file)
        if cls.robot_cell is not None:
            return {**m, "robot_cell": [int(v) for v in cls.robot_cell]}
        if m.get("robot_cell") is None:
            raise ValueError(
                f"{cls.__name__}: its world {cls.world!r} names no robot cell (an EvoGym world file has "
                "none): set the task's robot_cell = (x, y), the robot's bottom-left cell"
            )
        return m

    # --- the task: override these two -------------------------------------------------------------
    @classmethod
    def task_obs(cls, s: State) -> tuple[list, list]:
        """The flat view's parts before and after P, each a list of (N, k) arrays."""
        raise NotImplementedError

    @classmethod
    def reward(cls, prev: State, cur: State, options: dict) -> tuple[np.ndarray, np.ndarray]:
        """Reward (N,) and termination (N,) of a step from ``prev`` to ``cur`` (stable steps only)."""
        raise NotImplementedError

    @classmethod
    def options(cls) -> dict:
        """Task options and their defaults (e.g. UpStepper's ``flip_termination``)."""
        return {}

    @classmethod
    def memory(cls, n: int, options: dict, rng: np.random.Generator) -> dict:
        """What the task carries from step to step, as arrays over ``n`` envs at the start of an episode
        (e.g. Flipper's count of turns), drawn from ``rng`` where the start is random. Before
        :meth:`reward` runs, ``cur.memory`` holds a copy of ``prev.memory``, which ``reward`` updates in
        place; ``task_obs`` reads it."""
        return {}

    @classmethod
    def episode_map(cls, rng: np.random.Generator, options: dict) -> dict | None:
        """The world of a new episode, for a task whose world changes from episode to episode (drawn
        from ``rng``; a map as :meth:`world_map` returns); None, the default: every episode is
        :meth:`world_map`'s."""
        return None

    @classmethod
    def moving_objects(cls) -> list[str]:
        """The names of the world's objects, but the robot, that move (all but the static terrain)."""
        return [p.name for p in map_placements(cls.world_map()) if not is_static(p)]

    # --- EvoGym's observation and reward parts, shared by the tasks ---------------------------------
    @staticmethod
    def column(x) -> np.ndarray:
        """An (N,) array as the (N, 1) part of an observation."""
        return np.asarray(x)[:, None]

    @staticmethod
    def relative(s: State, name: str) -> np.ndarray:
        """(N, 2): the object ``name``'s centre of mass relative to the robot's."""
        return s.objects[name].com - s.com

    @staticmethod
    def com_of(s: State, name: str = "robot") -> np.ndarray:
        """(N, 2): the centre of mass of the robot or of the object ``name``."""
        return s.com if name == "robot" else s.objects[name].com

    @classmethod
    def moved(cls, prev: State, cur: State, name: str = "robot", axis: int = 0) -> np.ndarray:
        """(N,): how far the robot's (or ``name``'s) centre of mass moved along ``axis`` (0 x, 1 y)."""
        return cls.com_of(cur, name)[:, axis] - cls.com_of(prev, name)[:, axis]

    @classmethod
    def closer(cls, prev: State, cur: State, target, name: str = "robot", axis: int = 0) -> np.ndarray:
        """(N,): how much closer the centre of mass came to ``target`` along ``axis``: |target - before|
        - |target - after| (``target`` a number, an (N,) array, or another object's name)."""
        if isinstance(target, str):
            t0, t1 = cls.com_of(prev, target)[:, axis], cls.com_of(cur, target)[:, axis]
        else:
            t0 = t1 = target
        return np.abs(t0 - cls.com_of(prev, name)[:, axis]) - np.abs(t1 - cls.com_of(cur, name)[:, axis])

    @staticmethod
    def upside_down(theta, margin: float = 0.0) -> np.ndarray:
        """(N,) bools: an orientation in (pi/2 - margin, 3 pi/2 + margin), EvoGym's "flipped"."""
        return (theta > np.pi / 2 - margin) & (theta < 3 * np.pi / 2 + margin)

    @staticmethod
    def hull_area(s: State) -> np.ndarray:
        """(N,): the area of the convex hull of the robot's points."""
        out = np.zeros(len(s.com))
        hull_areas(s.robot.snapshot, np.ascontiguousarray(s.robot.ranges), out)
        return out

    @staticmethod
    def span(s: State, axis: int) -> np.ndarray:
        """(N,): the robot's extent along ``axis`` (0: its width, 1: its height)."""
        out = np.zeros(len(s.com))
        spans(s.robot.snapshot, np.ascontiguousarray(s.robot.ranges), int(axis), out)
        return out

    # --- the env ----------------------------------------------------------------------------------
    def __init__(
        self,
        body,
        obs_view: str = "flat",
        render_mode: str | None = None,
        design_shape: tuple[int, int] | None = None,
        **options,
    ):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode {render_mode!r} is not supported; valid: None, 'rgb_array'")
        self.render_mode = render_mode
        self.batch = TaskBatch(type(self), [body], obs_view=obs_view, design_shape=design_shape, **options)
        self.observation_space = self.batch.single_observation_space
        self.action_space = self.batch.single_action_space
        self.body = self.batch.bodies[0]

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)  # every episode starts at rest at the spawn (a task's own draws: seed)
        self.batch.reset(seed=seed)
        return self.batch.obs_at(0), {}

    def step(self, action):
        obs, r, term, trunc, info = self.batch.step(np.asarray(action)[None])
        return self.batch.take(obs, 0), float(r[0]), bool(term[0]), bool(trunc[0]), info_at(info, 0)

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        from .sim.render import render_frame  # (import cost: PIL, only for rendering)

        return render_frame(self.batch.sim, 0)

    @property
    def sim(self) -> BatchSim:
        return self.batch.sim


def play_episode(task, body, controller, on_step=None) -> tuple[float, int]:
    """One episode of ``controller`` (``controller(obs) -> action`` on a batch of one; its ``obs_view``
    and ``design_shape`` attributes, if any, choose the view) on ``body`` from the task's start.

    A controller's ``max_steps`` attribute, if set, cuts the episode after that many steps (CuCo's
    controllers: the task's limit less the design steps that precede control in its episodes). A
    controller's ``reset()`` method, if it has one, is called as the episode starts (an open-loop
    controller's clock: examples/map_elites).
    Returns (total reward, steps); ``on_step(batch, action, done)`` is called after every step. Evaluation,
    tests and replays all run through here; none of it counts in a budget.
    """
    batch = TaskBatch(
        resolve_task(task),
        [body],
        obs_view=getattr(controller, "obs_view", "flat"),
        design_shape=getattr(controller, "design_shape", None),
    )
    limit = getattr(controller, "max_steps", None)
    if callable(getattr(controller, "reset", None)):
        controller.reset()
    obs, total, steps = batch.observations(), 0.0, 0
    while True:
        action = controller(obs)
        obs, r, term, trunc, _ = batch.step(action)
        total, steps = total + float(r[0]), steps + 1
        done = bool(term[0] or trunc[0]) or (limit is not None and steps >= limit)
        if on_step is not None:
            on_step(batch, action, done)
        if done:
            return total, steps


def info_at(info: dict, i: int) -> dict:
    return {k: v[i] for k, v in info.items()}


class TaskBatch:
    """N bodies in one task: the shared engine of the single and the vector env (no autoreset)."""

    def __init__(
        self,
        task: type[VoxelTaskEnv],
        bodies,
        obs_view: str = "flat",
        design_shape: tuple[int, int] | None = None,
        **options,
    ):
        if obs_view not in OBS_VIEWS:
            raise ValueError(f"obs_view {obs_view!r} is not valid; valid views: {', '.join(OBS_VIEWS)}")
        unknown = set(options) - set(task.options())
        if unknown:
            raise ValueError(
                f"{task.__name__} has no option {sorted(unknown)[0]!r}; its options: "
                f"{', '.join(task.options()) or 'none'}"
            )
        self.task = task
        self.obs_view = obs_view
        self.opts = {**task.options(), **options}
        self.bodies = [self._check_body(b) for b in bodies]
        if not self.bodies:
            raise ValueError("a TaskBatch needs at least one body")
        shapes = {b.shape for b in self.bodies}
        if design_shape is None:
            if obs_view == "modular" and len(shapes) > 1:
                raise ValueError(f"bodies of different shapes {sorted(shapes)}: give design_shape for the modular view")
            design_shape = self.bodies[0].shape
        design_shape = tuple(int(v) for v in design_shape)
        for b in self.bodies:
            if b.shape[0] > design_shape[0] or b.shape[1] > design_shape[1]:
                raise ValueError(f"body of shape {b.shape} does not fit design_shape {design_shape}")
        self.design_shape = design_shape
        self.rng = np.random.default_rng(0)  # the task's own draws at reset (seeded by reset(seed=...))
        world = task.world_map()
        self.maps = [task.episode_map(self.rng, self.opts) or world for _ in self.bodies]
        self.sim = BatchSim([task_world(m, b) for m, b in zip(self.maps, self.bodies)])
        self._index()
        self.t = np.zeros(len(self.bodies), dtype=np.int64)
        self.memory = self.task.memory(len(self.bodies), self.opts, self.rng)
        self.state = self._observe()
        self._spaces()

    def _check_body(self, body):
        try:
            return validate_body(body, max_shape=self.task.design_space)
        except ValueError as exc:
            raise ValueError(f"{self.task.__name__}: {exc}") from None

    # ------------------------------------------------------------------ indices into the batch
    def _index(self):
        sim, n = self.sim, len(self.bodies)
        base = sim.w_pts[:-1]
        self.rob = np.stack(
            [base + [w.obj_points[0][0] for w in sim.worlds], base + [w.obj_points[0][1] for w in sim.worlds]], axis=1
        ).astype(np.int64)
        # every object of the world, the robot first, as point ranges of the batch (the same names in every
        # world: one map; the ranges differ with the bodies' numbers of points)
        w0 = sim.worlds[0]
        self.names = [n for n in w0.names if n != "robot"]
        self.obj_rng = np.array(
            [
                [np.array(w.point_range(name)) + base[i] for name in ["robot"] + self.names]
                for i, w in enumerate(sim.worlds)
            ],
            dtype=np.int64,
        ).reshape(n, len(self.names) + 1, 2)
        self.view_rng = {}
        for key, sight, names in (
            ("floor", self.task.floor_sight, self.task.floor_objects),
            ("ceiling", self.task.ceiling_sight, self.task.ceiling_objects),
        ):
            if not sight:
                continue
            names = list(w0.static_names) if names is None else list(names)
            unknown = [m for m in names if m not in self.names]
            if unknown:
                raise ValueError(
                    f"{self.task.__name__}: its {key} view names the object {unknown[0]!r}, which its world "
                    f"lacks; its objects: {', '.join(self.names)}"
                )
            idx = [self.names.index(m) + 1 for m in names]
            self.view_rng[key] = np.ascontiguousarray(self.obj_rng[:, idx]).reshape(n, len(idx), 2)
        self.n_act = np.array([sim.n_actuators(i) for i in range(n)])
        self.n_pts = self.rob[:, 1] - self.rob[:, 0]
        # flat view: the same number of robot points and actuators in every env
        if self.obs_view == "flat":
            if len(set(self.n_pts)) > 1 or len(set(self.n_act)) > 1:
                raise ValueError(
                    "the flat view needs bodies with equal numbers of points and actuators; "
                    "use obs_view='modular' for different bodies"
                )
            self.p_idx = self.rob[:, :1] + np.arange(self.n_pts[0])[None]  # (N, n)
        # modular view: robot voxels scattered into the design grid
        G = self.design_shape[0] * self.design_shape[1]
        vw, vc, vm, vp, aw, ac = [], [], [], [], [], []
        for i, w in enumerate(sim.worlds):
            lo, hi = w.obj_vox[0]
            rc = w.vox_rc[lo:hi]
            cells = rc[:, 0] * self.design_shape[1] + rc[:, 1]
            vw.append(np.full(len(cells), i))
            vc.append(cells)
            vm.append(w.vox_type[lo:hi])
            vp.append(w.vox_pts[lo:hi][:, [0, 1, 3, 2]] + sim.w_pts[i])  # TL, TR, BL, BR
            aw.append(np.full(len(w.act_cells), i))
            ac.append(w.act_cells[:, 0] * self.design_shape[1] + w.act_cells[:, 1])
        self.v_world, self.v_cell = np.concatenate(vw), np.concatenate(vc)
        self.v_mat, self.v_pts = np.concatenate(vm).astype(np.float32), np.concatenate(vp)
        # the modular view's action k drives the actuator in cell k. Departure from CuCo's code, on
        # purpose: there outputs come in non-empty-first token order but are mapped by grid cell, so they
        # drive the wrong voxels; here token order is grid order, and each output drives its own voxel
        self.a_flat = np.concatenate(aw) * G + np.concatenate(ac)  # into actions.ravel()
        self.mask = np.ones((n, G), dtype=np.int8)
        self.mask[self.v_world, self.v_cell] = 0

    def _spaces(self):
        before, after = self.task.task_obs(self.state)
        k = sum(a.shape[1] for a in before + after)
        inf = OBS_BOUND
        if self.obs_view == "flat":
            d = k + 2 * int(self.n_pts[0])
            self.single_observation_space = spaces.Box(-inf, inf, (d,), np.float32)
            self.single_action_space = spaces.Box(-1.0, 1.0, (int(self.n_act[0]),), np.float32)
        else:
            G = self.design_shape[0] * self.design_shape[1]
            self.single_observation_space = spaces.Dict(
                {
                    "tokens": spaces.Box(-inf, inf, (G, 9), np.float32),
                    "mask": spaces.MultiBinary(G),
                    "task": spaces.Box(-inf, inf, (k,), np.float32),
                }
            )
            self.single_action_space = spaces.Box(-1.0, 1.0, (G,), np.float32)

    # ------------------------------------------------------------------ state and observations
    def _observe(self) -> State:
        n, k = len(self.bodies), self.obj_rng.shape[1]
        com, vel, theta = np.zeros((n * k, 2)), np.zeros((n * k, 2)), np.zeros(n * k)
        observe_objects(self.sim.pos, self.sim.vel, self.sim.pos0, self.obj_rng.reshape(-1, 2), com, vel, theta)
        com, vel, theta = com.reshape(n, k, 2), vel.reshape(n, k, 2), theta.reshape(n, k)
        snapshot = self.sim.pos.copy()
        objs = {
            name: ObjectState(com[:, j], vel[:, j], theta[:, j], self.obj_rng[:, j], snapshot)
            for j, name in enumerate(["robot"] + self.names)
        }
        robot = objs.pop("robot")
        views = {}
        for key, sight in (("floor", self.task.floor_sight), ("ceiling", self.task.ceiling_sight)):
            views[key] = np.zeros((n, 2 * sight + 1 if sight else 0))
            if sight:
                terrain_view(self.sim.pos, self.rob, self.view_rng[key], int(sight), key == "floor", views[key])
        return State(robot.com, robot.vel, robot.theta, objs, views["floor"], views["ceiling"], robot, self.memory)

    def observations(self):
        """The current observations of all envs (an (N, D) array, or a dict of batched arrays)."""
        before, after = self.task.task_obs(self.state)
        pos = self.sim.pos
        if self.obs_view == "flat":
            rel = pos[self.p_idx] - self.state.com[:, None, :]  # (N, n, 2)
            P = rel.transpose(0, 2, 1).reshape(len(rel), -1)
            return np.concatenate(before + [P] + after, axis=1).astype(np.float32)
        n, G = len(self.bodies), self.mask.shape[1]
        tokens = np.zeros((n, G, 9), dtype=np.float32)
        corners = pos[self.v_pts] - self.state.com[self.v_world][:, None, :]  # (V, 4, 2)
        tokens[self.v_world, self.v_cell, 0:4] = corners[:, :, 0]
        tokens[self.v_world, self.v_cell, 4:8] = corners[:, :, 1]
        tokens[self.v_world, self.v_cell, 8] = self.v_mat
        task = (
            np.concatenate(before + after, axis=1).astype(np.float32)
            if before + after
            else np.zeros((n, 0), np.float32)
        )
        return {"tokens": tokens, "mask": self.mask.copy(), "task": task}

    @staticmethod
    def take(obs, i):
        if isinstance(obs, dict):
            return {k: v[i] for k, v in obs.items()}
        return obs[i]

    def obs_at(self, i):
        return self.take(self.observations(), i)

    # ------------------------------------------------------------------ dynamics
    def reset(self, idx=None, seed=None):
        """Reset the given envs (all by default) to their initial state; ``seed`` seeds the task's own
        draws (a task whose episodes start at random, as BidirectionalWalker's goals)."""
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        idx = np.arange(len(self.bodies)) if idx is None else np.atleast_1d(idx)
        rebuilt = False
        for i in idx:  # a task whose world changes from episode to episode (Catcher's falling box)
            m = self.task.episode_map(self.rng, self.opts)
            if m is not None:
                self.maps[int(i)] = m
                self.sim.replace_world(int(i), task_world(m, self.bodies[int(i)]))
                rebuilt = True
        if rebuilt:
            self._index()
        self.sim.reset(idx)
        self.t[idx] = 0
        self.reset_memory(idx)
        self.state = self._observe()

    def reset_memory(self, idx) -> None:
        """The task's memory of envs ``idx`` back to (a new draw of) its start."""
        fresh = self.task.memory(len(self.bodies), self.opts, self.rng)
        for key, value in fresh.items():
            if key not in self.memory or self.memory[key].shape != value.shape:
                self.memory[key] = value
            else:
                self.memory[key][idx] = value[idx]

    def ratios(self, actions) -> np.ndarray:
        """Env actions (N, A) in [-1, 1] to the simulator's clipped ratios, flat over all actuators."""
        a = np.asarray(actions)
        if np.iscomplexobj(a):
            raise ValueError(f"{self.task.__name__}: actions must be real numbers, got complex ones ({a.dtype})")
        a = a.astype(np.float64, copy=False)
        expected = (len(self.bodies),) + self.single_action_space.shape
        if a.shape != expected:
            raise ValueError(f"{self.task.__name__}: expected actions of shape {expected}, got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{self.task.__name__}: actions must be finite, got {a[~np.isfinite(a)][0]}")
        flat = a.reshape(-1) if self.obs_view == "flat" else a.reshape(-1)[self.a_flat]
        return np.clip(1.0 + flat, C.ACTION_MIN, C.ACTION_MAX)

    def step(self, actions):
        """One step of every env: (obs, reward, terminated, truncated, info) as batched arrays."""
        prev = self.state
        unstable = self.sim.step(self.ratios(actions))
        self.memory = {key: value.copy() for key, value in prev.memory.items()}
        self.state = self._observe()
        r, term = self.task.reward(prev, self.state, self.opts)
        r = np.where(unstable, UNSTABLE_PENALTY, r).astype(np.float64)
        term = np.asarray(term, dtype=bool) | unstable
        self.t += 1
        trunc = (self.t >= self.task.max_steps) & ~term
        return self.observations(), r, term, trunc, {"unstable": unstable}

    def state_dict(self) -> dict:
        """The batch's bodies, step counters and simulator state (numpy arrays and lists)."""
        return {
            "bodies": [b.tolist() for b in self.bodies],
            "t": self.t.copy(),
            "sim": self.sim.state_dict(),
            "memory": {key: value.copy() for key, value in self.memory.items()},
        }

    def load_state_dict(self, d: dict) -> None:
        """Continue exactly from a :meth:`state_dict` of a batch of the same task and view."""
        for i, body in enumerate(d["bodies"]):
            if not np.array_equal(self.bodies[i], np.asarray(body)):
                self.set_body(i, body)
        self.sim.load_state_dict(d["sim"])
        self.t[:] = np.asarray(d["t"])
        for key, value in d.get("memory", {}).items():
            self.memory[key] = np.array(value, dtype=self.memory[key].dtype if key in self.memory else None)
        self.state = self._observe()

    def set_body(self, i: int, body) -> None:
        """Put a new body in env ``i`` (reset there); the other envs keep their state."""
        body = self._check_body(body)
        if body.shape[0] > self.design_shape[0] or body.shape[1] > self.design_shape[1]:
            raise ValueError(f"body of shape {body.shape} does not fit design_shape {self.design_shape}")
        self.bodies[i] = body
        self.sim.replace_world(i, task_world(self.maps[i], body))
        self._index()
        self.t[i] = 0
        self.reset_memory([i])
        self.state = self._observe()
        if self.obs_view == "flat" and self.single_action_space.shape != (int(self.n_act[0]),):
            raise ValueError("the flat view needs bodies with equal numbers of actuators")


class VoxelVectorEnv(VectorEnv):
    """N envs of one task, stepped by one batched simulator call.

    Autoreset: gymnasium's ``SAME_STEP`` mode. When env i terminates or truncates, ``step`` returns
    the first observation of its next episode in ``obs[i]``; the last observation of the finished
    episode is in ``info["final_obs"][i]`` (with ``info["_final_obs"][i]`` True), which is what a
    learner bootstraps from at a time-limit cut. Rewards and flags in that step belong to the
    finished episode. No step is spent on a reset.
    """

    metadata = {"render_modes": ["rgb_array"], "autoreset_mode": AutoresetMode.SAME_STEP}

    def __init__(self, task, bodies, obs_view: str = "flat", design_shape=None, render_mode=None, **options):
        task = resolve_task(task) if isinstance(task, str) else task
        self.batch = TaskBatch(task, list(bodies), obs_view=obs_view, design_shape=design_shape, **options)
        self.num_envs = len(self.batch.bodies)
        self.single_observation_space = self.batch.single_observation_space
        self.single_action_space = self.batch.single_action_space
        self.observation_space = gymnasium.vector.utils.batch_space(self.single_observation_space, self.num_envs)
        self.action_space = gymnasium.vector.utils.batch_space(self.single_action_space, self.num_envs)
        self.render_mode = render_mode
        self.env_steps = 0  # environment steps taken (every env counts one per step)

    def reset(self, *, seed=None, options=None):
        self._np_random_seed = seed
        self.batch.reset(seed=seed)
        return self.batch.observations(), {}

    def step(self, actions):
        obs, r, term, trunc, info = self.batch.step(actions)
        self.env_steps += self.num_envs
        done = term | trunc
        if done.any():
            idx = np.flatnonzero(done)
            final = np.empty(self.num_envs, dtype=object)
            for i in idx:
                final[i] = self.batch.take(obs, i)
            info["final_obs"], info["_final_obs"] = final, done.copy()
            self.batch.reset(idx)
            obs = self.batch.observations()
        return obs, r, term, trunc, info

    def set_body(self, i: int, body) -> None:
        self.batch.set_body(i, body)

    def render(self):
        from .sim.render import render_frame  # (import cost: PIL, only for rendering)

        return [render_frame(self.batch.sim, i) for i in range(self.num_envs)]


def task_rows(errors=None, speed_steps: int = 100) -> list[dict]:
    """One row per registered task for ``cuco-bench tasks``: id, suites, design space, curriculum, episode
    length, observation sizes (the flat view's for the body W5) and steps/s (the body W5 alone, one
    thread, ``speed_steps`` steps of zero action after one untimed step; 0: not measured). A task that
    cannot be built (its map not found, ...) has no row; with ``errors`` (a list) its message is appended
    there, else it raises."""
    w5 = [[1, 1, 1, 1, 1], [3, 3, 2, 3, 3], [3, 3, 2, 3, 3], [4, 4, 0, 4, 4], [4, 4, 0, 4, 4]]
    rows = []
    for name in task_names():
        cls = resolve_task(name)
        try:
            batch = TaskBatch(cls, [w5], obs_view="flat")
        except ValueError as exc:
            if errors is None:
                raise
            errors.append(f"task {name!r}: {exc}")
            continue
        n = 2 * int(batch.n_pts[0])
        k = batch.single_observation_space.shape[0] - n
        row = {
            "task": name,
            "id": f"cuco_bench/{cls.world}",
            "suites": ",".join(getattr(cls, "suites", ())) or "-",
            "design_space": "x".join(map(str, cls.design_space)),
            "curriculum": " -> ".join(f"{s[0]}x{s[1]}" for s in cls.curriculum),
            "steps": cls.max_steps,
            "flat_obs": f"2N+{k}",
            "flat_obs_W5": n + k,
            "modular_task_obs": k,
        }
        if speed_steps > 0:
            zero = np.zeros((1,) + batch.single_action_space.shape)
            batch.step(zero)  # (the kernels' compilation, once per process, is not timed)
            start = time.perf_counter()
            for _ in range(speed_steps):
                batch.step(zero)
            row["steps_per_s"] = round(speed_steps / (time.perf_counter() - start))
        rows.append(row)
    return rows
