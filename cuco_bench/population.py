"""What the population baselines (GA, CPPN-NEAT, BO, random search) share: a config with the
population size and the inner PPO of each robot, and the loop ask -> evaluate -> tell, whose base keeps
the state they all have (``state_dict()`` holds only tensors and plain containers, so the runner reads
it back with ``torch.load(..., weights_only=True)``)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .algorithm import AlgoConfig, Algorithm, WorkUnit, algorithm_id
from .bodies import MAX_TRIES, body_hash, sample_body
from .rl.controller import ControllerResult, MLPController, controller_config
from .rl.gae import TIME_LIMITS
from .scales import SCALES, settings


def result_state(result) -> dict | None:
    """A trained robot (:class:`~cuco_bench.rl.controller.ControllerResult`, or ``None``) as plain data."""
    return None if result is None else result.to_dict()


def result_from_state(d) -> ControllerResult | None:
    """The inverse of :func:`result_state`."""
    return None if d is None else ControllerResult.from_dict(d)


@dataclass
class PopulationConfig(AlgoConfig):
    pop_size: int = 12  # robots per generation (paper §5.1)
    controller_scale: str = "paper"  # the scale whose inner PPO trains each robot (cuco_bench.scales.TABLE)
    controller_updates: int = 1001  # PPO updates per robot (the scale's, unless set; paper: EvoGym's 0..1000)
    # a time-limit cut in each robot's PPO (cuco_bench.rl.gae): "terminal" as EvoGym 1.0's PPO, which
    # trained the paper's baselines; "bootstrap" is our correction (the "+corrected" variant)
    time_limit: str = "terminal"

    LIMITS = {"pop_size": (1, None), "controller_updates": (1, None)}
    CHOICES = {"controller_scale": SCALES, "time_limit": TIME_LIMITS}

    @classmethod
    def preset(cls, scale):
        return cls(controller_scale=scale, controller_updates=settings(scale).controller_updates)

    def ppo(self):
        return controller_config(self.controller_scale, num_updates=self.controller_updates, time_limit=self.time_limit)


class PopulationAlgorithm(Algorithm):
    """A population method as ask -> evaluate -> tell (evosax's shape): :meth:`ask` proposes the bodies to
    train next, the base trains them (:meth:`evaluate`, ``ctx.train`` through the runner's map), :meth:`tell` learns from
    their results. The base keeps what every population method has and restores it: the generator, the
    bodies seen (:meth:`draw_unique` and any ``self.seen.add``), the best robot and the count of robots
    evaluated; a subclass adds its own state with :meth:`algo_state` / :meth:`load_algo_state`."""

    partial_steps = True  # a generation's trainings are checkpointed as they finish
    # cuco-bench's correction of the PPO that trains each robot, as "ga+corrected" etc.
    variants = {"corrected": {"time_limit": "bootstrap"}}

    def __init__(self, task, config, seed, ctx):
        super().__init__(task, config, seed, ctx)
        self.best_result = None
        self.evaluated = 0
        self.seen: set = set()  # body_hash of every body this run drew or proposed

    @classmethod
    def work_unit(cls, task, scale, config):
        """One robot's PPO training (its updates x batch), ``pop_size`` robots a generation."""
        ppo = config.ppo() if callable(getattr(config, "ppo", None)) else controller_config(scale)
        return WorkUnit(
            ppo.num_updates * ppo.batch_size, int(getattr(config, "pop_size", 1)), "robot's training", "generation"
        )

    # ---- what a population method writes
    def ask(self) -> list:
        """The bodies to train in this step."""
        raise NotImplementedError

    def tell(self, bodies, results) -> dict:
        """Learn from the trained ``bodies`` (their :class:`ControllerResult`, ``None`` where the budget
        ran out); returns extra fields for the step's progress row."""
        return {}

    def algo_state(self) -> dict:
        """The subclass's own state, as plain data (the base's is added to it)."""
        return {}

    def load_algo_state(self, state: dict) -> None:
        pass

    # ---- the loop and its state
    def step(self) -> dict:
        bodies = self.ask()
        results = self.evaluate(bodies)
        return self.record(results, **self.tell(bodies, results))

    def state_dict(self) -> dict:
        return {
            "rng": self.rng_state(),
            "seen": sorted(self.seen),
            **self.algo_state(),
            "best": result_state(self.best_result),
            "evaluated": int(self.evaluated),
        }

    def load_state_dict(self, state: dict) -> None:
        self.set_rng_state(state["rng"])
        self.seen = set(state["seen"])
        self.best_result, self.evaluated = result_from_state(state["best"]), int(state["evaluated"])
        self.load_algo_state(state)

    # ---- helpers
    def draw_unique(self, n: int) -> list:
        """``n`` random valid bodies of the task's design space (EvoGym's sampler, from ``self.rng``),
        none seen before in this run; they are then seen."""
        out = []
        for _ in range(MAX_TRIES):
            if len(out) >= n:
                return out
            b = sample_body(self.task.design_space, self.rng)
            h = body_hash(b)
            if h not in self.seen:
                self.seen.add(h)
                out.append(b)
        raise RuntimeError(f"{algorithm_id(type(self))}: no {n} unseen valid bodies in {MAX_TRIES} draws")

    def controller_config(self):
        """The inner PPO that trains each robot: the config's ``ppo()`` (:class:`PopulationConfig`), else
        the run's scale's (:data:`cuco_bench.scales.TABLE`)."""
        ppo = getattr(self.config, "ppo", None)
        return ppo() if callable(ppo) else controller_config(self.ctx.scale)

    def evaluate(self, bodies) -> list:
        """Train a controller for each body (in parallel); ``None`` where the budget ran out."""
        results = self.ctx.train(
            [np.asarray(b) for b in bodies], self.child_seeds(len(bodies)), self.controller_config()
        )
        for r in results:
            if r is not None:
                self.evaluated += 1
                if self.best_result is None or r.fitness > self.best_result.fitness:
                    self.best_result = r
        return results

    def record(self, results, **extra) -> dict:
        scores = [r.fitness for r in results if r is not None]
        best = self.best_result
        return {
            "best_score": best.fitness if best else float("nan"),
            "eval_score": max(scores) if scores else float("nan"),
            "best_body": best.body if best else None,
            "robots_evaluated": self.evaluated,
            "scores": [round(float(s), 4) for s in scores],
            **extra,
        }

    def best(self):
        if self.best_result is None:
            raise RuntimeError(f"{algorithm_id(type(self))} has not evaluated any robot yet")
        return np.array(self.best_result.body), MLPController.from_result(self.best_result)
