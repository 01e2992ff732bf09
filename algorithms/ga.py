"""GA: EvoGym's genetic algorithm for co-design (Bhatia et al. 2021, its ``ga/run.py``; DESIGN §6).

A population of 12 bodies, each with a controller trained by PPO (fitness: the best deterministic
evaluation return during training). Each generation keeps the best ``max(2, ceil(12 * 0.6 * r))``
robots, r the fraction of the budget still left, so selection tightens as the budget runs out; the
survivors keep their fitness and controller, and the population is refilled with children made by
mutation only (each cell redrawn with probability 0.1 from the sampling distribution), valid and
never seen before. The first generation is random valid unique bodies.
"""

import math
from dataclasses import dataclass



from cuco_bench.bodies import body_hash, mutate_body, sample_body
from cuco_bench.population import PopulationAlgorithm, PopulationConfig


@dataclass
class GAConfig(PopulationConfig):
    mutation_rate: float = 0.1       # per-cell redraw probability of a child
    max_survival: float = 0.6        # survivor fraction at the start of the budget


def n_survivors(pop_size: int, remaining_fraction: float, max_survival: float = 0.6) -> int:
    """EvoGym's schedule: max(2, ceil(pop_size * max_survival * remaining fraction))."""
    return max(2, math.ceil(pop_size * max_survival * min(max(remaining_fraction, 0.0), 1.0)))


class GA(PopulationAlgorithm):
    Config = GAConfig

    def __init__(self, task, config, seed, ctx):
        super().__init__(task, config, seed, ctx)
        self.seen: set = set()
        self.population: list = []   # (body, result) of the current generation, result None = untrained
        self.generation = 0

    def _initial(self):
        bodies = []
        while len(bodies) < self.config.pop_size:
            b = sample_body(self.task.design_space, self.rng)
            if body_hash(b) not in self.seen:
                self.seen.add(body_hash(b))
                bodies.append(b)
        return bodies

    def step(self):
        if not self.population:
            self.population = [(b, None) for b in self._initial()]
        # train the robots that have no controller yet (the survivors keep theirs)
        todo = [i for i, (_, r) in enumerate(self.population) if r is None]
        results = self.evaluate([self.population[i][0] for i in todo])
        for i, r in zip(todo, results):
            self.population[i] = (self.population[i][0], r)
        trained = [(b, r) for b, r in self.population if r is not None]
        trained.sort(key=lambda br: -br[1].fitness)
        keep = n_survivors(self.config.pop_size, self.ctx.remaining / max(self.ctx.budget, 1),
                           self.config.max_survival)
        survivors = trained[:keep]
        rec = self.record(results, generation=self.generation, survivors=len(survivors),
                          population_fitness=[round(float(r.fitness), 4) for _, r in trained])
        # the next generation: survivors, then mutated children of uniformly chosen survivors
        children = []
        while len(survivors) + len(children) < self.config.pop_size and survivors:
            parent = survivors[self.rng.integers(len(survivors))][0]
            child = mutate_body(parent, self.rng, rate=self.config.mutation_rate, exclude=self.seen)
            self.seen.add(body_hash(child))
            children.append((child, None))
        self.population = survivors + children
        self.generation += 1
        return rec

    def state_dict(self):
        return {"rng": self.rng_state(), "seen": sorted(self.seen), "population": self.population,
                "generation": self.generation, "best": self.best_result, "evaluated": self.evaluated}

    def load_state_dict(self, s):
        self.set_rng_state(s["rng"])
        self.seen, self.population, self.generation = set(s["seen"]), s["population"], s["generation"]
        self.best_result, self.evaluated = s["best"], s["evaluated"]


__all__ = ["GA", "GAConfig", "n_survivors"]
