"""A hill-climber: the example co-design plugin of docs/plugins.md, packaged on its own.

Each generation mutates the best body found so far into ``pop_size`` new bodies (random ones until a
robot has been trained), trains a controller for each with the baselines' PPO (the population base's
``evaluate``: ``ctx.train``, on the runner's workers), and keeps the best.
Installed (``pip install examples/hill_climber``), it is found through its entry point and runs as
``cuco-bench run --algo hill-climber --task walker``.
"""

from dataclasses import dataclass, replace

from cuco_bench.bodies import body_hash, mutate_body
from cuco_bench.population import PopulationAlgorithm, PopulationConfig


@dataclass
class HillClimberConfig(PopulationConfig):
    mutation_rate: float = 0.1  # per-cell redraw probability of a child

    LIMITS = {"mutation_rate": (1e-9, 1.0)}

    @classmethod
    def preset(cls, scale):
        # the population preset sets the scale's inner PPO; a smaller population at smoke scale
        base = super().preset(scale)
        return replace(base, pop_size=4) if scale == "smoke" else base


class HillClimber(PopulationAlgorithm):
    Config = HillClimberConfig

    def ask(self):
        if self.best_result is None:
            return self.draw_unique(self.config.pop_size)
        children = []
        for _ in range(self.config.pop_size):
            child = mutate_body(self.best_result.body, self.rng, rate=self.config.mutation_rate, exclude=self.seen)
            self.seen.add(body_hash(child))
            children.append(child)
        return children
