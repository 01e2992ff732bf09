"""Random search: random valid bodies, each with a PPO-trained controller; keep the best.

The reference plugin of the algorithm interface (docs/plugins.md walks through it), and a true
baseline: any co-design method should beat it under the same budget. Bodies are drawn with EvoGym's
sampler (cell types empty 3/7, rigid, soft, horizontal and vertical actuator 1/7 each, redrawn until
valid), never twice, ``batch`` at a time, and trained in parallel through the runner's map.
"""

from dataclasses import dataclass

import numpy as np

from cuco_bench.algorithm import AlgoConfig, Algorithm, check_scale
from cuco_bench.bodies import body_hash, sample_body
from cuco_bench.rl.controller import MLPController, controller_config


@dataclass
class RandomSearchConfig(AlgoConfig):
    batch: int = 12                 # bodies drawn and trained per step
    controller_scale: str = "paper"  # the inner PPO's preset (cuco_bench.rl.controller.controller_config)
    controller_updates: int = 0     # PPO updates per body; 0: the preset's

    @classmethod
    def preset(cls, scale):
        check_scale(scale)
        # smoke: 4 PPO updates (2k steps) per body; small: 50 (25.6k); paper: EvoGym's 1000 (512k)
        return cls(batch={"smoke": 4, "small": 12, "paper": 12}[scale], controller_scale=scale,
                   controller_updates={"smoke": 4, "small": 50, "paper": 0}[scale])

    def ppo(self):
        over = {"num_updates": self.controller_updates} if self.controller_updates else {}
        return controller_config(self.controller_scale, **over)


class RandomSearch(Algorithm):
    Config = RandomSearchConfig

    def __init__(self, task, config, seed, ctx):
        super().__init__(task, config, seed, ctx)
        self.seen, self.best_result, self.evaluated = set(), None, 0

    def _draw(self):
        for _ in range(10_000):
            b = sample_body(self.task.design_space, self.rng)
            if body_hash(b) not in self.seen:
                self.seen.add(body_hash(b))
                return b
        raise RuntimeError("no unseen body left to draw")

    def step(self):
        bodies = [self._draw() for _ in range(self.config.batch)]
        results = self.ctx.map(bodies, self.child_seeds(len(bodies)), self.config.ppo())
        scores = [r.fitness for r in results if r is not None]
        for r in results:
            if r is not None and (self.best_result is None or r.fitness > self.best_result.fitness):
                self.best_result = r
        self.evaluated += len(scores)
        return {"best_score": self.best_result.fitness if self.best_result else float("nan"),
                "eval_score": max(scores) if scores else float("nan"),
                "best_body": self.best_result.body if self.best_result else None,
                "robots_evaluated": self.evaluated, "scores": [round(s, 4) for s in scores]}

    def state_dict(self):
        return {"rng": self.rng_state(), "seen": sorted(self.seen), "best": self.best_result,
                "evaluated": self.evaluated}

    def load_state_dict(self, state):
        self.set_rng_state(state["rng"])
        self.seen, self.best_result, self.evaluated = set(state["seen"]), state["best"], state["evaluated"]

    def best(self):
        if self.best_result is None:
            raise RuntimeError("random search has not evaluated any body yet")
        return np.array(self.best_result.body), MLPController.from_result(self.best_result)
