"""CPPN-NEAT: bodies drawn by compositional pattern-producing networks evolved with NEAT
(Stanley 2007; EvoGym's ``cppn_neat``), using the released neat-python package (2.0).

A genome's CPPN maps each cell's (x = row, y = column, d = distance to the grid centre) to 5 outputs;
the argmax is the cell's material. NEAT's settings are EvoGym's ``neat.cfg``, every value, in
``cppn_neat.cfg`` next to this file (sigmoid nodes, one hidden node at the start, partial direct
connections 0.5, compatibility threshold 3.0, add/delete connection and node 0.2; stagnation and
reproduction at the library's defaults, as there). Each generation runs as EvoGym's ``Population.run``
with its constraint: first every genome whose body is invalid or was seen before (in this run, this
batch included) is dropped and the population refilled with fresh random genomes
(``reproduction.create_new``), checked the same way, until it is full; the population is speciated
again; then every genome's body is trained (none twice: a seen body never passes the check) and NEAT
reproduces. A genome the budget left untrained gets fitness -1e9.

Where neat-python 2.0 differs from what EvoGym ran (its fork of neat-python 0.92 and PyTorch-NEAT):

- Drawing the body: EvoGym evaluates the CPPN with PyTorch-NEAT's ``create_cppn``, where a node without
  expressed inputs outputs its raw bias, while neat-python's ``FeedForwardNetwork`` gives it
  ``sigmoid(5 * bias)`` (verified in neat-python 2.0). :func:`cppn_outputs` therefore evaluates the
  genome itself, with PyTorch-NEAT's semantics and arithmetic: the nodes an output needs are found over
  all connections, enabled or not, then only enabled ones carry signal; ``activation(response * sum +
  bias)`` with PyTorch-NEAT's ``sigmoid(5 z)``; float32 torch tensors; integer x and y as there.
- The library defaults of the empty sections are neat-python 2.0's; its 0.92-era defaults had
  ``min_species_size = 2`` where 2.0 has 1 (the other defaults agree).
- neat-python 2.0's own algorithm is kept as it is where it is newer than 0.92 (as its code describes
  these parts): crossover lines genes up by innovation number, a node added by splitting a connection
  starts with bias 0, species and members are visited in sorted order.

neat-python draws from Python's global ``random`` module: this plugin restores its own state of that
generator before each generation and saves it after, so runs are reproducible and resumable. The
whole NEAT state (genomes, species, stagnation history, indexers, innovation numbers) is kept as plain
data in ``state_dict()``, so a resumed run continues exactly.
"""

import functools
import operator
import random
from dataclasses import dataclass
from itertools import count
from pathlib import Path

import neat
import numpy as np
import torch
from neat.graphs import required_for_output
from neat.species import Species

from cuco_bench.bodies import body_hash
from cuco_bench.population import PopulationAlgorithm, PopulationConfig
from cuco_bench.sim import is_valid_body

CONFIG_FILE = Path(__file__).with_name("cppn_neat.cfg")
UNTRAINED_FITNESS = -1e9  # a genome whose body the budget did not cover
MAX_REFILL_ROUNDS = 100_000  # fresh-genome batches before giving up on filling a population

# PyTorch-NEAT's activation and aggregation functions (pytorch_neat/activations.py, aggregations.py)
ACTIVATIONS = {
    "sigmoid": lambda z: torch.sigmoid(5 * z),
    "tanh": lambda z: torch.tanh(2.5 * z),
    "abs": torch.abs,
    "gauss": lambda z: torch.exp(-5.0 * z**2),
    "identity": lambda z: z,
    "sin": torch.sin,
    "relu": torch.relu,
}
AGGREGATIONS = {"sum": sum, "prod": lambda xs: functools.reduce(operator.mul, xs, 1)}


@dataclass
class CPPNNEATConfig(PopulationConfig):
    pass


def neat_config(pop_size: int = 12) -> neat.Config:
    cfg = neat.Config(
        neat.DefaultGenome, neat.DefaultReproduction, neat.DefaultSpeciesSet, neat.DefaultStagnation, str(CONFIG_FILE)
    )
    cfg.pop_size = int(pop_size)  # the file's 50 is replaced, as EvoGym's run.py does
    return cfg


def cppn_inputs(shape) -> np.ndarray:
    """(cells, 3): x (row), y (column) and distance to the centre of every cell, row-major."""
    h, w = shape
    x, y = np.meshgrid(np.arange(h), np.arange(w), indexing="ij")
    cx, cy = (h - 1) / 2, (w - 1) / 2
    d = np.sqrt((x - cx) ** 2 + (y - cy) ** 2)
    return np.stack([x.ravel(), y.ravel(), d.ravel()], axis=1).astype(float)


def _leaves(shape):
    """EvoGym's CPPN inputs as it builds them: integer x and y (torch.arange), a float32 distance."""
    x, y = torch.meshgrid(torch.arange(shape[0]), torch.arange(shape[1]), indexing="ij")
    x, y = x.flatten(), y.flatten()
    centre = (np.array(shape) - 1) / 2
    return x, y, ((x - centre[0]) ** 2 + (y - centre[1]) ** 2).sqrt()


def cppn_outputs(genome, config: neat.Config, shape) -> np.ndarray:
    """(5, cells): the CPPN's outputs at every cell (row-major), as PyTorch-NEAT's ``create_cppn``
    computes them (see the module docstring)."""
    gc = config.genome_config
    required = required_for_output(gc.input_keys, gc.output_keys, list(genome.connections))
    links = {k: [] for k in gc.output_keys}
    for cg in genome.connections.values():
        if not cg.enabled:
            continue
        i, o = cg.key
        if (o not in required and i not in required) or i in gc.output_keys:
            continue
        links.setdefault(o, []).append((i, cg.weight))
        links.setdefault(i, [])
    values = dict(zip(gc.input_keys, _leaves(shape)))
    n_cells = int(np.prod(shape))

    def value(k):
        if k not in values:
            node = genome.nodes[k]
            if not links[k]:
                values[k] = torch.full((n_cells,), node.bias)  # no inputs: the raw bias
            else:
                s = AGGREGATIONS[node.aggregation]([w * value(i) for i, w in links[k]])
                values[k] = ACTIVATIONS[node.activation](node.response * s + node.bias)
        return values[k]

    return np.vstack([value(k).numpy() for k in gc.output_keys])


def genome_body(genome, config: neat.Config, shape) -> np.ndarray:
    """The body a genome's CPPN draws: argmax of its 5 outputs at every cell."""
    return cppn_outputs(genome, config, shape).argmax(axis=0).reshape(shape).astype(np.int64)


# ---------------------------------------------------------------- NEAT's state as plain data
def _gene_state(gene) -> dict:
    return {a.name: getattr(gene, a.name) for a in gene._gene_attributes}


def genome_state(g) -> dict:
    """A genome as plain data: key, fitness, node genes and connection genes (in their order)."""
    return {
        "key": int(g.key),
        "fitness": None if g.fitness is None else float(g.fitness),
        "nodes": [{"key": int(k), **_gene_state(n)} for k, n in g.nodes.items()],
        "connections": [
            {"key": list(k), "innovation": int(c.innovation), **_gene_state(c)} for k, c in g.connections.items()
        ],
    }


def genome_from_state(d: dict, config: neat.Config):
    gc = config.genome_config
    g = config.genome_type(int(d["key"]))
    g.fitness = d["fitness"]
    for n in d["nodes"]:
        ng = gc.node_gene_type(int(n["key"]))
        for a in ng._gene_attributes:
            setattr(ng, a.name, n[a.name])
        g.nodes[ng.key] = ng
    for c in d["connections"]:
        cg = gc.connection_gene_type(tuple(int(k) for k in c["key"]), innovation=int(c["innovation"]))
        for a in cg._gene_attributes:
            setattr(cg, a.name, c[a.name])
        g.connections[cg.key] = cg
    return g


def _peek(obj, attr: str):
    """The next value of the ``itertools.count`` at ``obj.attr`` (None if there is none), leaving it as it was."""
    c = getattr(obj, attr)
    if c is None:
        return None
    n = next(c)
    setattr(obj, attr, count(n))
    return int(n)


def population_state(pop: neat.Population) -> dict:
    """Everything a neat-python 2.0 ``Population`` needs to continue exactly, as plain data."""
    ss, rp, gc = pop.species, pop.reproduction, pop.config.genome_config
    tracker = rp.innovation_tracker
    return {
        "generation": int(pop.generation),
        "population": [genome_state(g) for g in pop.population.values()],
        "best_genome": None if pop.best_genome is None else genome_state(pop.best_genome),
        "species": [
            {
                "key": int(s.key),
                "created": int(s.created),
                "last_improved": int(s.last_improved),
                "representative": None if s.representative is None else genome_state(s.representative),
                "members": [int(k) for k in s.members],
                "fitness": s.fitness,
                "adjusted_fitness": s.adjusted_fitness,
                "fitness_history": list(s.fitness_history),
            }
            for s in ss.species.values()
        ],
        "genome_to_species": [[int(g), int(s)] for g, s in ss.genome_to_species.items()],
        "species_indexer": _peek(ss, "indexer"),
        "genome_indexer": _peek(rp, "genome_indexer"),
        "ancestors": [[int(k), [int(p) for p in v]] for k, v in rp.ancestors.items()],
        "innovation_counter": int(tracker.global_counter),
        "generation_innovations": [
            [int(i), int(o), str(kind), int(n)] for (i, o, kind), n in tracker.generation_innovations.items()
        ],
        "node_indexer": _peek(gc, "node_indexer"),
    }


def population_from_state(state: dict, pop_size: int) -> neat.Population:
    """The inverse of :func:`population_state`. Draws from Python's ``random`` (restore it afterwards)."""
    cfg = neat_config(pop_size)
    pop = neat.Population(cfg)  # wiring (reporters, stagnation, reproduction); its contents are replaced
    population = {}
    for gd in state["population"]:
        g = genome_from_state(gd, cfg)
        population[g.key] = g

    def genome(d):  # the population's own object where the genome is in it (species share them)
        if d is None:
            return None
        return population[d["key"]] if d["key"] in population else genome_from_state(d, cfg)

    pop.population, pop.generation = population, int(state["generation"])
    pop.best_genome = genome(state["best_genome"])
    ss = pop.species
    ss.species = {}
    for sd in state["species"]:
        s = Species(int(sd["key"]), int(sd["created"]))
        s.last_improved, s.representative = int(sd["last_improved"]), genome(sd["representative"])
        s.members = {int(k): population[int(k)] for k in sd["members"]}
        s.fitness, s.adjusted_fitness = sd["fitness"], sd["adjusted_fitness"]
        s.fitness_history = list(sd["fitness_history"])
        ss.species[s.key] = s
    ss.genome_to_species = {int(g): int(s) for g, s in state["genome_to_species"]}
    ss.indexer = None if state["species_indexer"] is None else count(state["species_indexer"])
    rp = pop.reproduction
    rp.genome_indexer = count(state["genome_indexer"])
    rp.ancestors = {int(k): tuple(v) for k, v in state["ancestors"]}
    rp.innovation_tracker.global_counter = int(state["innovation_counter"])
    rp.innovation_tracker.generation_innovations = {
        (i, o, kind): n for i, o, kind, n in state["generation_innovations"]
    }
    cfg.genome_config.innovation_tracker = rp.innovation_tracker
    cfg.genome_config.node_indexer = None if state["node_indexer"] is None else count(state["node_indexer"])
    return pop


def _random_state(state: dict) -> tuple:
    return (int(state["version"]), tuple(int(x) for x in state["internal"]), state["gauss_next"])


class CPPNNEAT(PopulationAlgorithm):
    Config = CPPNNEATConfig

    def __init__(self, task, config, seed, ctx):
        super().__init__(task, config, seed, ctx)
        random.seed(int(self.rng.integers(2**31)))
        self.pop = neat.Population(neat_config(config.pop_size))
        self._py_random = random.getstate()
        self._bodies: dict = {}  # genome key -> its body, for the generation being evaluated
        self.generation = 0

    @property
    def neat_config(self) -> neat.Config:
        """The population's own config (it holds NEAT's node indexer and innovation tracker)."""
        return self.pop.config

    def body(self, genome):
        return genome_body(genome, self.neat_config, self.task.design_space)

    def _admit(self, genome) -> bool:
        """EvoGym's constraint: a valid body never seen before (it is then seen)."""
        b = self.body(genome)
        if not is_valid_body(b):
            return False
        h = body_hash(b)
        if h in self.seen:
            return False
        self.seen.add(h)
        self._bodies[genome.key] = b
        return True

    def _refill(self):
        """Replace every genome that fails :meth:`_admit` by fresh random genomes that pass it, then
        speciate the population again (EvoGym's ``Population.run`` with a constraint function)."""
        pop, cfg = self.pop, self.neat_config
        self._bodies = {}
        valid = [(k, g) for k, g in pop.population.items() if self._admit(g)]
        for _ in range(MAX_REFILL_ROUNDS):
            if len(valid) >= cfg.pop_size:
                break
            new = pop.reproduction.create_new(cfg.genome_type, cfg.genome_config, cfg.pop_size - len(valid))
            valid += [(k, g) for k, g in new.items() if self._admit(g)]
        else:
            raise RuntimeError(
                f"CPPN-NEAT: no {cfg.pop_size} new valid bodies in {MAX_REFILL_ROUNDS} batches of fresh genomes"
            )
        pop.population = dict(valid)
        pop.species.speciate(cfg, pop.population, pop.generation)

    def ask(self):
        """The bodies of the population's genomes, after :meth:`_refill` (NEAT's generator is this
        run's from here to the end of :meth:`tell`)."""
        random.setstate(self._py_random)
        self._refill()
        return [self._bodies[k] for k in self.pop.population]

    def tell(self, bodies, results):
        """The results as the genomes' fitness, then one generation of NEAT (``Population.run``)."""

        def assign(genomes, config):
            for (_, g), r in zip(genomes, results):
                g.fitness = float(r.fitness) if r is not None else UNTRAINED_FITNESS

        self.pop.run(assign, 1)
        self._py_random = random.getstate()
        self._bodies = {}
        self.generation += 1
        return {"generation": self.generation, "species": len(self.pop.species.species)}

    def algo_state(self):
        version, internal, gauss_next = self._py_random
        return {
            "py_random": {"version": version, "internal": list(internal), "gauss_next": gauss_next},
            "neat": population_state(self.pop),
            "generation": self.generation,
        }

    def load_algo_state(self, s):
        self.pop = population_from_state(s["neat"], self.config.pop_size)
        self._py_random = _random_state(s["py_random"])
        self.generation = int(s["generation"])
