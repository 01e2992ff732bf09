"""Random search: random valid bodies, each with a PPO-trained controller; keep the best.

The reference plugin of the algorithm interface (docs/plugins.md walks through it), and a true
baseline: any co-design method should beat it under the same budget. Bodies are drawn with EvoGym's
sampler (cell types empty 3/7, rigid, soft, horizontal and vertical actuator 1/7 each, redrawn until
valid), never twice, ``pop_size`` at a time, and trained in parallel through the runner's map.
"""

from dataclasses import dataclass

from cuco_bench.population import PopulationAlgorithm, PopulationConfig


@dataclass
class RandomSearchConfig(PopulationConfig):
    pass


class RandomSearch(PopulationAlgorithm):
    Config = RandomSearchConfig

    def ask(self):
        return self.draw_unique(self.config.pop_size)
