"""The co-design algorithm interface: the contract a new algorithm's author reads.

An algorithm co-designs bodies and controllers for one task under a budget of environment steps. It
is a class derived from :class:`Algorithm`, registered under a name (a file in ``algorithms/`` listed
in :mod:`cuco_bench.registry`, or an entry point in the group ``cuco_bench.algorithms``), with a typed
config: a dataclass derived from :class:`AlgoConfig` whose :meth:`~AlgoConfig.preset` gives the
``smoke``, ``small`` and ``paper`` settings.

The runner owns the loop::

    algo = Algo(task, config, seed, ctx)          # ctx: the run's Context (budget, map/train, envs)
    while not ctx.exhausted and not algo.finished:
        record = algo.step()                       # one unit of progress: a generation, a PPO iteration
        ... the runner logs the record, checkpoints algo.state_dict() now and then ...
    body, controller = algo.best()                 # tested by the runner: 5 deterministic episodes

What an algorithm must do:

- ``step()`` advances by one unit and returns a progress record, a dict with at least
  ``best_score`` (best score so far), ``eval_score`` (the current evaluation, or NaN) and
  ``best_body`` (the current best body, a nested list); extra keys are logged too. ``env_steps`` is
  added by the runner from its own count.
- All simulation goes through the context. ``ctx.map(fn, jobs, cost)`` runs ``fn(**job)`` for each
  kwargs dict of ``jobs`` in the runner's workers (processes or Ray tasks): ``fn`` is a picklable
  top-level function returning plain data, a dict with an int ``env_steps`` (numpy arrays come back as
  lists), and ``cost`` the most env steps one job can take. ``ctx.train(bodies, seeds, config)`` is one
  such map: one PPO controller per body (:func:`~cuco_bench.rl.controller.train_controller`), a
  :class:`~cuco_bench.rl.controller.ControllerResult` each. ``ctx.vector_env(...)`` makes envs for an
  algorithm that runs its own RL (``ctx.track(env)`` counts one it built). The context counts every
  environment step (a map job's ``env_steps``, the envs' counters); the algorithm does not report
  them. ``ctx.remaining`` tells how many are left: plan the next unit to fit, since a run may
  overshoot its budget by at most one unit of the algorithm's own work (one map job, one iteration),
  and ``ctx.map`` runs only the jobs that fit (the others come back as ``None``).
- ``state_dict()`` returns everything needed to continue exactly (population, archives, models,
  optimiser and random state: use the generator ``self.rng`` for all randomness, and seed any other
  generator (torch's, Python's ``random``) from ``self.run_seed`` or from ``self.rng``; both derive from
  (task, algorithm, seed)); ``load_state_dict(state)`` restores it. A resumed run then continues where it was.
- ``best()`` returns ``(body, controller)``: the best body found and a controller object with an
  ``obs_view`` attribute ("flat" or "modular"), a ``__call__(obs) -> action`` (deterministic, a batch
  of one), a ``save(path)`` method and, optionally, a ``reset()`` method, which the runner's test
  episodes (and every replay: ``cuco_bench.envs.play_episode``) call as each episode starts (an
  open-loop controller's clock); or ``(None, None)`` when the algorithm found no valid body at
  all (CuCo whose designs all failed): the run's final score is then 0, what a failed design earns.
- ``Controller`` (optional class attribute): the class that loads the files its controllers'
  ``save(path)`` writes, with a ``FORMAT`` (the files' format tag) and a ``load(path)`` classmethod;
  ``cuco-bench show`` and the loaders find it by that tag (the baselines' MLP files need none).
- ``summary()`` (optional) returns extra keys for the run's ``summary.json`` (CuCo: its best evaluation
  beside the final one).
- Set ``self.finished = True`` if the algorithm ends by itself before the budget does.
- ``variants`` (optional class attribute): named settings, ``{"corrected": {"time_limit": "bootstrap"}}``;
  the registry resolves ``<name>+<variant>`` (``cuco+corrected``) to the algorithm with those settings
  on its presets, a run directory of its own, and the same random draws as the plain name's seed.
- ``budget(task, scale, config)`` (optional classmethod): the run's budget of env steps, the scale's
  (:func:`cuco_bench.scales.budget`) unless the published method spends another (CuCo-NCU).
- ``work_unit(task, scale, config)`` (optional classmethod): a :class:`WorkUnit`, the env steps of
  one unit of work and the units of one step (the population methods: one robot's training,
  ``pop_size`` per generation; CuCo: one iteration); the runner refuses up front settings whose unit
  or step the budget cannot hold.
- ``partial_steps = True`` (the population methods): the runner may checkpoint inside a step, between
  the jobs of ``ctx.map``, and a resumed run replays that step from the state it started with, getting
  the finished jobs back (its map calls must be the same: same ``fn``, same jobs); so ``step()`` must
  depend on nothing but ``state_dict()``.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass

import numpy as np

from .envs import VoxelVectorEnv
from .registry import algorithm_specs, resolve_task
from .rl.controller import ControllerResult, plain_data, train_job
from .rl.device import resolve_device
from .scales import budget
from .settings import Settings


@dataclass(frozen=True)
class WorkUnit:
    """The size of an algorithm's work, as it declares it (:meth:`Algorithm.work_unit`): each unit (one
    robot's training, one iteration) takes at most ``steps`` env steps, and a step of the algorithm
    (a generation) is ``per_step`` units; ``unit`` and ``step`` name them in messages."""

    steps: int
    per_step: int = 1
    unit: str = "unit"
    step: str = "step"


@dataclass
class AlgoConfig(Settings):
    """Base of every algorithm's config: a dataclass whose fields each have a default (the paper value),
    with :meth:`~cuco_bench.settings.Settings.preset` overridden for the smaller scales and ``LIMITS`` /
    ``CHOICES`` giving the valid values (see :mod:`cuco_bench.settings`)."""


def run_seed(task_world: str, algo: str, seed: int) -> int:
    """The 63-bit seed of one run, derived from (task, algorithm, seed) by SHA-256: the root of every
    generator the run uses (numpy's, torch's, neat-python's ``random``)."""
    digest = hashlib.sha256(f"{task_world}|{algo}|{int(seed)}".encode()).digest()
    return int.from_bytes(digest[:8], "little") >> 1


def algorithm_id(cls) -> str:
    """The name an algorithm class is registered under (its ``name``, else its registry entry, else its
    class name): the same whether the class was built by the runner or directly."""
    if getattr(cls, "name", ""):
        return cls.name

    spec = f"{cls.__module__}:{cls.__qualname__}"
    for name, s in algorithm_specs().items():
        mod, _, attr = s.partition(":")
        if s == spec or (attr == cls.__qualname__ and cls.__module__.startswith(mod)):
            return name
    return cls.__name__.lower()


class Algorithm:
    """Base class of co-design algorithms (see the module docstring for the contract)."""

    name: str = ""
    Config: type = AlgoConfig
    # named variants: variant -> the settings it sets on every preset (resolved as "<name>+<variant>")
    variants: dict = {}
    # True: a step may be checkpointed between the trainings of its ctx.map (a generation of robots
    # takes long), which needs step() to be a function of state_dict() up to its map calls
    partial_steps: bool = False

    def __init__(self, task, config: AlgoConfig, seed: int, ctx: Context):
        self.task = resolve_task(task)
        self.config = config
        self.seed = int(seed)
        self.ctx = ctx
        # every generator of the run derives from (task, algorithm, seed): seed 0 of GA on Walker and
        # seed 0 of GA on Pusher are independent draws, as are seed 0 of CuCo and of CuCo-NCU; a named
        # variant (cuco+corrected) draws as its algorithm does, so the two are compared seed by seed
        self.run_seed = run_seed(self.task.world, algorithm_id(type(self)).split("+")[0], self.seed)
        self.rng = np.random.default_rng(np.random.SeedSequence(self.run_seed))
        self.finished = False

    @classmethod
    def budget(cls, task, scale: str, config) -> int:
        """Env steps a run of ``task`` at ``scale`` with ``config`` gets: the scale's, the same for every
        algorithm (:func:`cuco_bench.scales.budget`)."""
        return budget(task, scale)

    @classmethod
    def work_unit(cls, task, scale: str, config) -> WorkUnit | None:
        """How big a unit of this algorithm's work is with ``config`` (None: not known before it runs).
        The runner refuses up front a run whose one unit is larger than its whole budget, or whose
        budget covers less than half of one step's units."""
        return None

    def step(self) -> dict:
        raise NotImplementedError

    def state_dict(self) -> dict:
        raise NotImplementedError

    def load_state_dict(self, state: dict) -> None:
        raise NotImplementedError

    def best(self):
        raise NotImplementedError

    def summary(self) -> dict:
        """Extra keys for the run's summary.json, beside the runner's test of :meth:`best` (optional)."""
        return {}

    # helpers for algorithms
    def rng_state(self) -> dict:
        return self.rng.bit_generator.state

    def set_rng_state(self, state: dict) -> None:
        self.rng.bit_generator.state = state

    def child_seeds(self, n: int) -> list[int]:
        """``n`` fresh seeds from the algorithm's generator (deterministic given its state)."""
        return [int(s) for s in self.rng.integers(0, 2**31 - 1, size=n)]


# ---------------------------------------------------------------------------------------- the context
def job_key(fn, jobs) -> str:
    """The fingerprint of one map call: ``fn``'s qualified name and every job's kwargs (as JSON; numpy
    values as lists and numbers, a settings object by its ``to_dict()``). A step resumed from a mid-step
    checkpoint must make the same call to get its finished jobs back."""
    name = f"{getattr(fn, '__module__', '?')}:{getattr(fn, '__qualname__', repr(fn))}"
    return hashlib.sha256(json.dumps([name, list(jobs)], sort_keys=True, default=_key_value).encode()).hexdigest()


def _key_value(x):
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, np.generic):
        return x.item()
    if callable(getattr(x, "to_dict", None)):
        return x.to_dict()
    raise TypeError(
        f"a map job's argument {x!r} ({type(x).__qualname__}) has no plain form: give jobs "
        "numbers, strings, lists, dicts, numpy arrays or settings objects"
    )


class Ledger:
    """The run's budget ledger: env steps spent against the budget, units of work done (one robot's
    training, one iteration) and the largest of them (a run overshoots its budget by at most one)."""

    def __init__(self, budget: int, spent: int = 0):
        self.budget = int(budget)
        self._closed = int(spent)  # steps of finished work (map jobs, retired envs)
        self._envs = []  # live envs being counted: (env, its steps when adopted)
        self.units = 0
        self.largest_unit = 0
        self.on_unit = None  # called after each unit is recorded (the runner: progress)

    @property
    def spent(self) -> int:
        return self._closed + sum(e.env_steps - s0 for e, s0 in self._envs)

    @property
    def remaining(self) -> int:
        return max(self.budget - self.spent, 0)

    @property
    def exhausted(self) -> bool:
        return self.spent >= self.budget

    def fit(self, n: int, cost: int) -> int:
        """How many of ``n`` jobs of at most ``cost`` env steps each the remaining budget covers (the
        last one may go past it)."""
        return min(max(math.ceil(self.remaining / cost), 0), n) if cost > 0 else n

    def charge(self, steps: int) -> None:
        """A finished job of ``steps`` env steps: counted, and one unit."""
        self._closed += int(steps)
        self.unit_done(steps)

    def unit_done(self, steps: int) -> None:
        """One unit of ``steps`` env steps done (steps already counted: a step of tracked envs)."""
        self.units += 1
        self.largest_unit = max(self.largest_unit, int(steps))
        if self.on_unit is not None:
            self.on_unit()

    def track(self, env) -> None:
        self._envs.append((env, env.env_steps))

    def retire(self, env) -> None:
        for i, (e, s0) in enumerate(self._envs):
            if e is env:
                self._closed += e.env_steps - s0
                del self._envs[i]
                return

    def state_dict(self) -> dict:
        """The ledger as a checkpoint keeps it (steps spent, units of work, the largest unit)."""
        return {"spent": int(self.spent), "units": int(self.units), "largest_unit": int(self.largest_unit)}

    def load_state_dict(self, state: dict) -> None:
        """Restore :meth:`state_dict` (after the algorithm's own state, whose envs count from here on)."""
        self._closed = int(state["spent"]) - sum(e.env_steps - s0 for e, s0 in self._envs)
        self.units, self.largest_unit = int(state["units"]), int(state.get("largest_unit", 0))


class WorkerMap:
    """Runs ``fn(**job)`` for a list of jobs on the run's workers (``mapper``: the runner's executor, or
    none: in this process), ``chunk`` jobs at a time, calling ``after_chunk(new results)`` after each
    chunk and ``on_chunk()`` (the runner's mid-step checkpoint) between two."""

    def __init__(self, mapper=None, chunk: int = 1):
        self.mapper = mapper  # callable(fn, list of kwargs) -> list of results, in order
        self.chunk = int(chunk)
        self.on_chunk = None

    def run(self, fn, jobs, after_chunk) -> None:
        done = 0
        while done < len(jobs):
            part = jobs[done : done + self.chunk]
            new = [fn(**kw) for kw in part] if self.mapper is None else self.mapper(fn, part)
            done += len(part)
            after_chunk(new)
            if done < len(jobs) and self.on_chunk is not None:
                self.on_chunk()


class ReplayLog:
    """What a mid-step checkpoint needs (algorithms with ``partial_steps``): the map calls of the step
    running and the results they have finished; after a resume, the same from the checkpoint, handed
    back to the replayed step's calls in order (:meth:`take`)."""

    def __init__(self):
        self._maps = []  # this step's map calls: [key, finished results]
        self._replay = []  # a checkpoint's, for the step that resumes

    def begin_step(self) -> None:
        self._maps = []

    def end_step(self) -> None:
        if self._replay:
            raise RuntimeError(
                "the checkpoint's unfinished step made map calls its replay did not ask for "
                "(the algorithm's step is not a function of its state_dict)"
            )

    def take(self, key: str) -> list:
        """The finished results the checkpoint holds for this map call (none if it holds no call), and
        the call's entry opened in this step's log; a call of other jobs is an error."""
        done = []
        if self._replay:
            stored_key, stored = self._replay.pop(0)
            if stored_key != key:
                raise RuntimeError(
                    "the checkpoint's unfinished step does not replay to the same map jobs "
                    "(the algorithm's step is not a function of its state_dict)"
                )
            done = list(stored)
        self._maps.append([key, list(done)])
        return done

    def add(self, results) -> None:
        """Results of the current map call, as they finish."""
        self._maps[-1][1] += list(results)

    def partial_state(self) -> dict:
        """The results the current step has finished so far, per map call (a checkpoint's "partial")."""
        return {"maps": [[k, list(results)] for k, results in self._maps]}

    @property
    def kept(self) -> int:
        """How many finished results of the step a resumed checkpoint still holds for it."""
        return sum(len(results) for _, results in self._replay)

    def resume(self, state: dict) -> None:
        """Give the next step the results a mid-step checkpoint's ``partial`` holds (``{}``: none)."""
        self._replay = [[k, list(r)] for k, r in (state or {}).get("maps", [])]


def _job_result(fn, result) -> dict:
    """A map job's return value as the map hands it back (and a checkpoint keeps it): plain data, numpy
    arrays as lists; a dict with an int ``env_steps``, else the job is a bug."""
    if (
        not isinstance(result, dict)
        or not isinstance(result.get("env_steps"), (int, np.integer))
        or isinstance(result.get("env_steps"), bool)
    ):
        raise TypeError(
            f"map job {getattr(fn, '__qualname__', fn)!r} returned {type(result).__qualname__}"
            f"{'' if not isinstance(result, dict) else ' without an int env_steps'}: a map job returns "
            "a dict of plain data with an int 'env_steps' (the env steps it took)"
        )
    return plain_data(result)


class Context:
    """What the runner lends an algorithm: one facade over the budget :class:`Ledger` (``remaining``,
    ``exhausted``), the :class:`WorkerMap` (:meth:`map`, :meth:`train`) and envs whose steps count
    (:meth:`vector_env`, :meth:`track`). The runner also keeps the step's :class:`ReplayLog` here.

    Steps are counted from the envs themselves: a map job reports its ``env_steps``, and envs made by
    ``vector_env`` or given to ``track`` are read whenever the ledger is."""

    def __init__(self, task, budget: int, scale: str, mapper=None, spent: int = 0, device="cpu"):
        self.task = resolve_task(task)
        self.device = resolve_device(device)  # where the run's networks learn (simulation: the CPU)
        self.scale = scale
        self.ledger = Ledger(budget, spent)
        self.workers = WorkerMap(mapper)
        self.replay = ReplayLog()

    # ---- the budget
    @property
    def budget(self) -> int:
        return self.ledger.budget

    @property
    def spent(self) -> int:
        return self.ledger.spent

    @property
    def remaining(self) -> int:
        return self.ledger.remaining

    @property
    def exhausted(self) -> bool:
        return self.ledger.exhausted

    # ---- envs
    def vector_env(self, bodies, **kwargs):
        """A :class:`~cuco_bench.envs.VoxelVectorEnv` of the run's task whose steps count."""
        return self.track(VoxelVectorEnv(self.task, bodies, **kwargs))

    def track(self, env):
        """Count the steps of an env the algorithm built itself (it must keep an ``env_steps`` counter,
        as the project's envs do); returns the env."""
        self.ledger.track(env)
        return env

    def retire(self, env) -> None:
        """Stop tracking an env made by :meth:`vector_env` (its steps stay counted)."""
        self.ledger.retire(env)

    # ---- the workers
    def map(self, fn, jobs, cost) -> list:
        """``fn(**job)`` for each job of ``jobs`` (a list of kwargs dicts), in the runner's workers
        (processes or Ray tasks); returns each job's result in order, or ``None`` for the jobs the
        remaining budget does not cover (at most one job past the budget).

        ``fn``: a picklable top-level function returning plain data, a dict with an int ``env_steps``
        (the env steps it took, counted in the budget); numbers, strings, lists, dicts and tensors come
        back as they are, numpy arrays as lists (what a checkpoint keeps). ``cost``: the most env steps
        one job can take. Each finished job is one unit of the run's work. A step checkpointed while
        its map ran replays to the same call (the same ``fn`` and jobs) and gets the finished jobs back
        instead of running them again."""
        if not callable(fn):
            raise TypeError(
                "ctx.map(fn, jobs, cost) takes a top-level function first; to train one "
                "controller per body with PPO, use ctx.train(bodies, seeds, controller_config)"
            )
        jobs = list(jobs)
        todo = jobs[: self.ledger.fit(len(jobs), int(cost))]
        done = [_job_result(fn, r) for r in self.replay.take(job_key(fn, todo))]
        for r in done:  # finished before the checkpoint: counted again, as the ledger is the step's start
            self.ledger.charge(int(r["env_steps"]))
        results = list(done)

        def finished(new):
            new = [_job_result(fn, r) for r in new]
            results.extend(new)
            self.replay.add(new)
            for r in new:
                self.ledger.charge(int(r["env_steps"]))

        self.workers.run(fn, todo[len(done) :], finished)
        return results + [None] * (len(jobs) - len(todo))

    def train(self, bodies, seeds, controller_config) -> list:
        """Train one controller per body with PPO (``controller_config``, a
        :class:`~cuco_bench.rl.controller.ControllerConfig`) through :meth:`map`; returns each body's
        :class:`~cuco_bench.rl.controller.ControllerResult`, or ``None`` for the bodies the remaining
        budget does not cover (at most one training past the budget)."""
        jobs = [
            dict(
                task=self.task.world,
                body=np.asarray(b).tolist(),
                config=controller_config,
                seed=int(s),
                device=str(self.device),
            )
            for b, s in zip(bodies, seeds)
        ]
        cost = controller_config.num_updates * controller_config.batch_size
        results = self.map(train_job, jobs, cost)
        return [None if r is None else ControllerResult.from_dict(r) for r in results]
