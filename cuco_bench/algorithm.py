"""The co-design algorithm interface: the contract a new algorithm's author reads.

An algorithm co-designs bodies and controllers for one task under a budget of environment steps. It
is a class derived from :class:`Algorithm`, registered under a name (a file in ``algorithms/`` listed
in :mod:`cuco_bench.registry`, or an entry point in the group ``cuco_bench.algorithms``), with a typed
config: a dataclass derived from :class:`AlgoConfig` whose :meth:`~AlgoConfig.preset` gives the
``smoke``, ``small`` and ``paper`` settings.

The runner owns the loop::

    algo = Algo(task, config, seed, ctx)          # ctx: the run's Context (budget, map, envs)
    while not ctx.exhausted and not algo.finished:
        record = algo.step()                       # one unit of progress: a generation, a PPO iteration
        ... the runner logs the record, checkpoints algo.state_dict() now and then ...
    body, controller = algo.best()                 # tested by the runner: 5 deterministic episodes

What an algorithm must do:

- ``step()`` advances by one unit and returns a progress record, a dict with at least
  ``best_score`` (best score so far), ``eval_score`` (the current evaluation, or NaN) and
  ``best_body`` (the current best body, a nested list); extra keys are logged too. ``env_steps`` is
  added by the runner from its own count.
- All simulation goes through the context: ``ctx.map(bodies, seeds)`` trains one controller per
  body with :func:`~cuco_bench.rl.controller.train_controller` (in worker processes or as Ray tasks),
  ``ctx.vector_env(...)`` makes envs for an algorithm that runs its own RL. The context counts every
  environment step the envs take; the algorithm does not report them. ``ctx.remaining`` tells how
  many steps are left: plan the next unit to fit, since a run may overshoot its budget by at most one
  unit of the algorithm's own work (one robot's training, one iteration), and ``ctx.map`` trains only
  the bodies that fit (the others come back as ``None``).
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
- ``partial_steps = True`` (the population methods): the runner may checkpoint inside a step, between
  the trainings of ``ctx.map``, and a resumed run replays that step from the state it started with,
  getting the finished trainings back; so ``step()`` must depend on nothing but ``state_dict()``.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass

import numpy as np

from .settings import Settings

@dataclass
class AlgoConfig(Settings):
    """Base of every algorithm's config: a dataclass whose fields each have a default (the paper value),
    with :meth:`~cuco_bench.settings.Settings.preset` overridden for the smaller scales and ``LIMITS`` /
    ``CHOICES`` giving the valid values (see :mod:`cuco_bench.settings`)."""


def _map_key(jobs) -> str:
    """A fingerprint of a map call's trainings (task, body, seed and config of each)."""
    import json
    text = json.dumps([[kw["task"], kw["body"], kw["seed"], kw["config"].to_dict()] for kw in jobs], sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()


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
    from .registry import algorithm_specs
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

    def __init__(self, task, config: AlgoConfig, seed: int, ctx: "Context"):
        from .registry import resolve_task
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
        from .scales import budget
        return budget(task, scale)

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
        return [int(s) for s in self.rng.integers(0, 2 ** 31 - 1, size=n)]


class Context:
    """What the runner lends an algorithm: the budget ledger, parallel controller training, envs.

    Steps are counted from the envs themselves: ``map`` adds the ``env_steps`` its trainings' vector
    envs counted, and envs made by ``vector_env`` are read at every :meth:`sync`.
    """

    def __init__(self, task, budget: int, scale: str, mapper=None, spent: int = 0, device="cpu"):
        from .registry import resolve_task
        from .rl.device import resolve_device
        self.task = resolve_task(task)
        self.device = resolve_device(device)  # where the run's networks learn (simulation: the CPU)
        self.budget = int(budget)
        self.scale = scale
        self._mapper = mapper  # callable(fn, list of kwargs) -> list of results, in order
        self._spent_closed = int(spent)   # steps of finished work (map results, retired envs)
        self._envs = []                   # live envs made through vector_env: (env, steps at adoption)
        self.units = 0                    # units of work (trainings, iterations) done
        self.largest_unit = 0             # env steps of the largest single unit: the allowed overshoot
        self.chunk = 1                    # trainings handed to the mapper at a time (the runner: its workers)
        self.on_chunk = None              # called between chunks of a map (the runner: a mid-step checkpoint)
        self._maps = []                   # this step's map calls: [key, finished trainings as plain data]
        self._replay = []                 # the same, from a mid-step checkpoint, for the step that resumes

    # ---- the ledger
    @property
    def spent(self) -> int:
        return self._spent_closed + sum(e.env_steps - s0 for e, s0 in self._envs)

    @property
    def remaining(self) -> int:
        return max(self.budget - self.spent, 0)

    @property
    def exhausted(self) -> bool:
        return self.spent >= self.budget

    def unit_done(self, steps: int) -> None:
        """Record one unit of work of ``steps`` env steps that did not go through :meth:`map` (the runner
        calls it for a step that used :meth:`vector_env` envs)."""
        self.units += 1
        self.largest_unit = max(self.largest_unit, int(steps))

    def retire(self, env) -> None:
        """Stop tracking an env made by :meth:`vector_env` (its steps stay counted)."""
        for i, (e, s0) in enumerate(self._envs):
            if e is env:
                self._spent_closed += e.env_steps - s0
                del self._envs[i]
                return

    # ---- simulation
    def vector_env(self, bodies, **kwargs):
        """A :class:`~cuco_bench.envs.VoxelVectorEnv` of the run's task whose steps count."""
        from .envs import VoxelVectorEnv
        return self.track(VoxelVectorEnv(self.task, bodies, **kwargs))

    def track(self, env):
        """Count the steps of an env the algorithm built itself (it must keep an ``env_steps`` counter,
        as the project's envs do); returns the env."""
        self._envs.append((env, env.env_steps))
        return env

    def map(self, bodies, seeds, controller_config) -> list:
        """Train one controller per body (PPO, ``controller_config``) in parallel; returns the
        :class:`~cuco_bench.rl.controller.ControllerResult` of each, in order, or ``None`` for the
        bodies the remaining budget does not cover (at most one training past the budget).

        The trainings go to the mapper ``chunk`` at a time; after each chunk but the last,
        ``on_chunk()`` (the runner's mid-step checkpoint) may save :meth:`partial_state`. A step
        resumed from such a checkpoint replays to this call and gets the trainings it had finished
        back instead of running them again (:meth:`resume_partial`)."""
        from .rl.controller import ControllerResult, train_controller
        unit = controller_config.num_updates * controller_config.batch_size
        fit = max(math.ceil(self.remaining / unit), 0) if unit > 0 else len(bodies)
        todo = list(range(min(fit, len(bodies))))
        jobs = [dict(task=self.task.world, body=np.asarray(bodies[i]).tolist(), config=controller_config,
                     seed=int(seeds[i]), device=str(self.device)) for i in todo]
        key = _map_key(jobs)
        done = []
        if self._replay:  # the step was checkpointed inside this call: its finished trainings come back
            stored_key, stored = self._replay.pop(0)
            if stored_key != key:
                raise ValueError("the checkpoint's unfinished step does not replay to the same trainings "
                                 "(the algorithm's step is not a function of its state_dict)")
            done = [ControllerResult.from_dict(d) for d in stored]
        entry = [key, [r.to_dict() for r in done]]
        self._maps.append(entry)
        results = list(done)
        while len(results) < len(jobs):
            part = jobs[len(results):len(results) + self.chunk]
            new = [train_controller(**kw) for kw in part] if self._mapper is None else self._mapper(train_controller, part)
            results += new
            entry[1] += [r.to_dict() for r in new]
            if len(results) < len(jobs) and self.on_chunk is not None:
                self.on_chunk()
        out = [None] * len(bodies)
        for i, r in zip(todo, results):
            self._spent_closed += int(r.env_steps)
            self.units += 1
            self.largest_unit = max(self.largest_unit, int(r.env_steps))
            out[i] = r
        return out

    # ---- the ledger in a checkpoint
    def state_dict(self) -> dict:
        """The ledger (steps spent, units of work, the largest unit), as a checkpoint keeps it."""
        return {"spent": int(self.spent), "units": int(self.units), "largest_unit": int(self.largest_unit)}

    def load_state_dict(self, state: dict) -> None:
        """Restore the ledger of :meth:`state_dict` (after the algorithm's own state, whose envs it
        counts from here on), and the trainings of a step checkpointed while it ran (``partial``)."""
        self._spent_closed = int(state["spent"]) - sum(e.env_steps - s0 for e, s0 in self._envs)
        self.units, self.largest_unit = int(state["units"]), int(state.get("largest_unit", 0))
        self.resume_partial(state.get("partial") or {})

    # ---- a step checkpointed while it runs (the runner's, for algorithms with partial_steps = True)
    def begin_step(self) -> None:
        """A new step starts: forget the previous step's trainings."""
        self._maps = []

    def end_step(self) -> None:
        if self._replay:
            raise ValueError("the checkpoint's unfinished step made trainings its replay did not ask for "
                             "(the algorithm's step is not a function of its state_dict)")

    def partial_state(self) -> dict:
        """The trainings the current step has finished so far (plain data), per :meth:`map` call."""
        return {"maps": [[k, list(results)] for k, results in self._maps]}

    @property
    def kept_trainings(self) -> int:
        """How many finished trainings of the current step a mid-step checkpoint gave back (0 if none)."""
        return sum(len(results) for _, results in self._replay)

    def resume_partial(self, state: dict) -> None:
        """Give the next step the trainings a mid-step checkpoint holds (see :meth:`map`)."""
        self._replay = [[k, list(r)] for k, r in state.get("maps", [])]
