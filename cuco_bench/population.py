"""What the population baselines (GA, CPPN-NEAT, BO, random search) share: a config with the
population size and the inner PPO of each robot, evaluation of bodies through the runner's map, and
the plain-data form of their trained robots for checkpoints (``state_dict()`` holds only tensors and
plain containers, so the runner reads it back with ``torch.load(..., weights_only=True)``)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .algorithm import AlgoConfig, Algorithm
from .rl.controller import ControllerResult, MLPController, controller_config
from .scales import SCALES, settings


def result_state(result) -> dict | None:
    """A trained robot (:class:`~cuco_bench.rl.controller.ControllerResult`, or ``None``) as plain data."""
    return None if result is None else result.to_dict()


def result_from_state(d) -> ControllerResult | None:
    """The inverse of :func:`result_state`."""
    return None if d is None else ControllerResult.from_dict(d)


@dataclass
class PopulationConfig(AlgoConfig):
    pop_size: int = 12               # robots per generation (paper §5.1)
    controller_scale: str = "paper"  # the scale whose inner PPO trains each robot (cuco_bench.scales.TABLE)
    controller_updates: int = 1000   # PPO updates per robot (the scale's, unless set)

    LIMITS = {"pop_size": (1, None), "controller_updates": (1, None)}
    CHOICES = {"controller_scale": SCALES}

    @classmethod
    def preset(cls, scale):
        return cls(controller_scale=scale, controller_updates=settings(scale).controller_updates)

    def ppo(self):
        return controller_config(self.controller_scale, num_updates=self.controller_updates)


class PopulationAlgorithm(Algorithm):
    """Bookkeeping common to population methods: the best robot so far and the robots evaluated."""

    partial_steps = True  # a generation's trainings are checkpointed as they finish

    def __init__(self, task, config, seed, ctx):
        super().__init__(task, config, seed, ctx)
        self.best_result = None
        self.evaluated = 0

    def evaluate(self, bodies) -> list:
        """Train a controller for each body (in parallel); ``None`` where the budget ran out."""
        results = self.ctx.map([np.asarray(b) for b in bodies], self.child_seeds(len(bodies)), self.config.ppo())
        for r in results:
            if r is not None:
                self.evaluated += 1
                if self.best_result is None or r.fitness > self.best_result.fitness:
                    self.best_result = r
        return results

    def base_state(self) -> dict:
        """This class's part of a subclass's ``state_dict()`` (plain data)."""
        return {"best": result_state(self.best_result), "evaluated": int(self.evaluated)}

    def load_base_state(self, state: dict) -> None:
        self.best_result, self.evaluated = result_from_state(state["best"]), int(state["evaluated"])

    def record(self, results, **extra) -> dict:
        scores = [r.fitness for r in results if r is not None]
        best = self.best_result
        return {"best_score": best.fitness if best else float("nan"),
                "eval_score": max(scores) if scores else float("nan"),
                "best_body": best.body if best else None, "robots_evaluated": self.evaluated,
                "scores": [round(float(s), 4) for s in scores], **extra}

    def best(self):
        if self.best_result is None:
            raise RuntimeError(f"{self.name} has not evaluated any robot yet")
        return np.array(self.best_result.body), MLPController.from_result(self.best_result)
