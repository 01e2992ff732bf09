"""CPPN-NEAT: bodies drawn by compositional pattern-producing networks evolved with NEAT
(Stanley 2007; EvoGym's ``cppn_neat``; DESIGN §6), using the released neat-python package.

A genome's CPPN maps each cell's (x = row, y = column, d = distance to the grid centre) to 5 outputs;
the argmax is the cell's material. NEAT's settings are in ``cppn_neat.cfg`` next to this file
(sigmoid nodes, one hidden node at the start, partial direct connections 0.5, compatibility threshold
3.0, add/delete connection and node 0.2). Before a generation is simulated, every genome whose body
is invalid or was seen before is mutated again (a new random genome after 100 failures), so those
cost no simulation; elites carried over unchanged keep their fitness and controller.

neat-python draws from Python's global ``random`` module: this plugin restores its own state of that
generator before each generation and saves it after, so runs are reproducible and resumable.
"""

import pickle
import random
from dataclasses import dataclass
from pathlib import Path

import neat
import numpy as np

from cuco_bench.bodies import body_hash
from cuco_bench.population import PopulationAlgorithm, PopulationConfig
from cuco_bench.sim import is_valid_body

CONFIG_FILE = Path(__file__).with_name("cppn_neat.cfg")
MAX_REPAIRS = 100


@dataclass
class CPPNNEATConfig(PopulationConfig):
    pass


def neat_config(pop_size: int = 12) -> neat.Config:
    cfg = neat.Config(neat.DefaultGenome, neat.DefaultReproduction, neat.DefaultSpeciesSet,
                      neat.DefaultStagnation, str(CONFIG_FILE))
    cfg.pop_size = int(pop_size)
    return cfg


def cppn_inputs(shape) -> np.ndarray:
    """(cells, 3): x (row), y (column) and distance to the centre of every cell, row-major."""
    h, w = shape
    x, y = np.meshgrid(np.arange(h), np.arange(w), indexing="ij")
    cx, cy = (h - 1) / 2, (w - 1) / 2
    d = np.sqrt((x - cx) ** 2 + (y - cy) ** 2)
    return np.stack([x.ravel(), y.ravel(), d.ravel()], axis=1).astype(float)


def genome_body(genome, config: neat.Config, shape) -> np.ndarray:
    """The body a genome's CPPN draws: argmax of its 5 outputs at every cell."""
    net = neat.nn.FeedForwardNetwork.create(genome, config)
    out = [int(np.argmax(net.activate(list(x)))) for x in cppn_inputs(shape)]
    return np.array(out, dtype=np.int64).reshape(shape)


class CPPNNEAT(PopulationAlgorithm):
    Config = CPPNNEATConfig

    def __init__(self, task, config, seed, ctx):
        super().__init__(task, config, seed, ctx)
        random.seed(int(self.rng.integers(2 ** 31)))
        self.pop = neat.Population(neat_config(config.pop_size))
        self._py_random = random.getstate()
        self.seen: set = set()
        self.trained: dict = {}   # genome key -> its ControllerResult (elites keep theirs)
        self.generation = 0

    @property
    def neat_config(self) -> neat.Config:
        """The population's own config (it holds NEAT's innovation and node counters)."""
        return self.pop.config

    def body(self, genome):
        return genome_body(genome, self.neat_config, self.task.design_space)

    def _repair(self):
        """Mutate every genome whose body is invalid or already seen (elites aside) until it is new."""
        batch = set()
        for key, g in list(self.pop.population.items()):
            if key in self.trained:
                continue
            for attempt in range(MAX_REPAIRS + 1):
                b = self.body(g)
                h = body_hash(b)
                if is_valid_body(b) and h not in self.seen and h not in batch:
                    batch.add(h)
                    break
                if attempt == MAX_REPAIRS:  # start this one afresh
                    g = self.neat_config.genome_type(key)
                    g.configure_new(self.neat_config.genome_config)
                    self.pop.population[key] = g
                else:
                    g.mutate(self.neat_config.genome_config)

    def _fitness(self, genomes, config):
        todo = [(k, g) for k, g in genomes if k not in self.trained]
        bodies = [self.body(g) for _, g in todo]
        self._last = self.evaluate(bodies)
        for (k, g), b, r in zip(todo, bodies, self._last):
            self.seen.add(body_hash(b))
            if r is not None:
                self.trained[k] = r
        for k, g in genomes:
            g.fitness = self.trained[k].fitness if k in self.trained else -1e9  # -1e9: ran out of budget

    def step(self):
        random.setstate(self._py_random)
        self._repair()
        self.pop.run(self._fitness, 1)
        self._py_random = random.getstate()
        alive = set(self.pop.population)
        self.trained = {k: r for k, r in self.trained.items() if k in alive}
        self.generation += 1
        return self.record(self._last, generation=self.generation, species=len(self.pop.species.species))

    def state_dict(self):
        return {"rng": self.rng_state(), "py_random": self._py_random, "pop": pickle.dumps(self.pop),
                "seen": sorted(self.seen), "trained": self.trained, "generation": self.generation,
                "best": self.best_result, "evaluated": self.evaluated}

    def load_state_dict(self, s):
        self.set_rng_state(s["rng"])
        self._py_random, self.pop = s["py_random"], pickle.loads(s["pop"])
        self.seen, self.trained, self.generation = set(s["seen"]), s["trained"], s["generation"]
        self.best_result, self.evaluated = s["best"], s["evaluated"]
