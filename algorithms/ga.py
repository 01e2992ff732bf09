"""GA: EvoGym's genetic algorithm for co-design (Bhatia et al. 2021, its ``ga/run.py``).

A population of 12 bodies, each with a controller trained by PPO (fitness: the best deterministic
evaluation return during training). Each generation keeps the best ``max(2, ceil(12 * 0.6 * r))``
robots, r the fraction of the budget still left, so selection tightens as the budget runs out; the
survivors keep their fitness and controller, and the population is refilled with children made by
mutation only, as EvoGym's loop makes them: pick a survivor uniformly, mutate a copy of its body with
EvoGym's ``mutate(..., num_attempts=50)`` (each attempt redraws every cell with probability 0.1 from
the sampling distribution, *on top of the previous attempt*, until the child is valid:
:func:`cuco_bench.bodies.try_mutate`), and keep the child if it is valid and was never seen before;
otherwise (50 invalid attempts, or a body seen before) pick a survivor anew and start again. The
first generation is random valid unique bodies.
"""

import math
from dataclasses import dataclass

import numpy as np

from cuco_bench.bodies import MAX_TRIES, MUTATION_ATTEMPTS, body_hash, try_mutate
from cuco_bench.population import PopulationAlgorithm, PopulationConfig, result_from_state, result_state


@dataclass
class GAConfig(PopulationConfig):
    mutation_rate: float = 0.1  # per-cell redraw probability of a child
    max_survival: float = 0.6  # survivor fraction at the start of the budget

    # at least 2 survivors are kept, so a generation needs 3 robots to make a child
    LIMITS = {"pop_size": (3, None), "mutation_rate": (1e-9, 1.0), "max_survival": (0.0, 1.0)}


def n_survivors(pop_size: int, remaining_fraction: float, max_survival: float = 0.6) -> int:
    """EvoGym's schedule: max(2, ceil(pop_size * max_survival * remaining fraction))."""
    return max(2, math.ceil(pop_size * max_survival * min(max(remaining_fraction, 0.0), 1.0)))


class GA(PopulationAlgorithm):
    Config = GAConfig

    def __init__(self, task, config, seed, ctx):
        super().__init__(task, config, seed, ctx)
        self.population: list = []  # (body, result) of the current generation, result None = untrained
        self.generation = 0

    def ask(self):
        """The robots of the generation that have no controller yet (the survivors keep theirs)."""
        if not self.population:
            self.population = [(b, None) for b in self.draw_unique(self.config.pop_size)]
        return [b for b, r in self.population if r is None]

    def tell(self, bodies, results):
        todo = [i for i, (_, r) in enumerate(self.population) if r is None]  # what ask() returned
        for i, r in zip(todo, results):
            self.population[i] = (self.population[i][0], r)
        trained = [(b, r) for b, r in self.population if r is not None]
        trained.sort(key=lambda br: -br[1].fitness)
        keep = n_survivors(self.config.pop_size, self.ctx.remaining / max(self.ctx.budget, 1), self.config.max_survival)
        survivors = trained[:keep]
        extra = {
            "generation": self.generation,
            "survivors": len(survivors),
            "population_fitness": [round(float(r.fitness), 4) for _, r in trained],
        }
        # the next generation: survivors, then mutated children of uniformly chosen survivors
        children = [(c, None) for c in self.children([b for b, _ in survivors], self.config.pop_size - len(survivors))]
        self.population = survivors + children
        self.generation += 1
        return extra

    def children(self, parents, n: int) -> list:
        """``n`` new bodies made from ``parents`` by EvoGym's GA loop (see the module docstring)."""
        out = []
        for _ in range(MAX_TRIES):
            if len(out) >= n or not parents:
                return out
            parent = parents[self.rng.integers(len(parents))]
            child = try_mutate(parent, self.rng, rate=self.config.mutation_rate, num_attempts=MUTATION_ATTEMPTS)
            if child is None or body_hash(child) in self.seen:
                continue
            self.seen.add(body_hash(child))
            out.append(child)
        raise RuntimeError(f"GA: no new valid child of the {len(parents)} survivors in {MAX_TRIES} tries")

    def algo_state(self):
        return {
            "population": [{"body": np.asarray(b).tolist(), "result": result_state(r)} for b, r in self.population],
            "generation": self.generation,
        }

    def load_algo_state(self, s):
        self.generation = int(s["generation"])
        self.population = [
            (np.asarray(p["body"], dtype=np.int64), result_from_state(p["result"])) for p in s["population"]
        ]


__all__ = ["GA", "GAConfig", "n_survivors"]
