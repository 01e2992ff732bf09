"""Random search: random valid bodies, each with a PPO-trained controller; keep the best.

The reference plugin of the algorithm interface (docs/plugins.md walks through it), and a true
baseline: any co-design method should beat it under the same budget. Bodies are drawn with EvoGym's
sampler (cell types empty 3/7, rigid, soft, horizontal and vertical actuator 1/7 each, redrawn until
valid), never twice, ``pop_size`` at a time, and trained in parallel through the runner's map.
"""

from dataclasses import dataclass

from cuco_bench.bodies import body_hash, sample_body
from cuco_bench.population import PopulationAlgorithm, PopulationConfig


@dataclass
class RandomSearchConfig(PopulationConfig):
    pass


class RandomSearch(PopulationAlgorithm):
    Config = RandomSearchConfig

    def __init__(self, task, config, seed, ctx):
        super().__init__(task, config, seed, ctx)
        self.seen = set()

    def _draw(self):
        for _ in range(10_000):
            b = sample_body(self.task.design_space, self.rng)
            if body_hash(b) not in self.seen:
                self.seen.add(body_hash(b))
                return b
        raise RuntimeError("no unseen body left to draw")

    def step(self):
        results = self.evaluate([self._draw() for _ in range(self.config.pop_size)])
        return self.record(results)

    def state_dict(self):
        return {"rng": self.rng_state(), "seen": sorted(self.seen), **self.base_state()}

    def load_state_dict(self, state):
        self.set_rng_state(state["rng"])
        self.seen = set(state["seen"])
        self.load_base_state(state)
