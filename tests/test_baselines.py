"""The population baselines' own mechanisms, on cheap surrogate fitnesses (no physics)."""

import configparser

import neat
import numpy as np
import pytest
from cuco_bench.algorithms.bo import BO, expected_improvement, one_hot
from cuco_bench.algorithms.cppn_neat import CONFIG_FILE, CPPNNEAT, cppn_inputs, genome_body, neat_config
from cuco_bench.algorithms.ga import GA, n_survivors
from cuco_bench.algorithms.random_search import RandomSearch
from surrogates import SurrogateContext, resumes_exactly

from cuco_bench.bodies import CELL_PROBS, body_hash, mutate_body, try_mutate
from cuco_bench.sim import is_valid_body


def run(cls, seed, budget, task="up_stepper"):
    ctx = SurrogateContext(task, budget)
    algo = cls(task, cls.Config.preset("smoke"), seed, ctx)
    records = []
    while not ctx.exhausted:
        records.append(algo.step())
    return algo, ctx, records


def test_ga_survivor_schedule():
    assert [n_survivors(12, r) for r in (1.0, 0.75, 0.5, 0.25, 0.1, 0.0)] == [8, 6, 4, 2, 2, 2]


@pytest.mark.learning
def test_ga_keeps_survivors_and_mutates_at_its_rate():
    """120 robots on the surrogate: the best rises from the first generation's (seeds 0-4: 7 -> 12,
    7 -> 13, 8 -> 14, 9 -> 12, 9 -> 15; integer scores and numpy's generator, the same on every CPU;
    a GA that bred no new body would stay at its first generation's), every body is new, children
    differ from a survivor in about 10 % of their cells, and survivors are not trained again."""
    algo, ctx, recs = run(GA, 0, 120)
    assert recs[-1]["best_score"] > recs[0]["best_score"]  # evolution improves the surrogate
    assert len({body_hash(b) for b in ctx.bodies}) == len(ctx.bodies)  # never the same body twice
    # every child after the first generation differs from some survivor in about 10 % of its cells
    first = ctx.bodies[:12]
    diffs = [min((c != p).mean() for p in first) for c in ctx.bodies[12 : 12 + (12 - recs[0]["survivors"])]]
    assert 0.0 < np.mean(diffs) < 0.2
    # survivors are not trained again: the second generation trained only the children
    assert len(recs[1]["scores"]) == 12 - recs[0]["survivors"]


def evogym_mutate(body, rng, rate=0.1, attempts=50):
    """EvoGym's utils/algo_utils.py mutate, written out: the attempts mutate the same child in turn."""
    child = np.array(body)
    for _ in range(attempts):
        child = np.where(rng.random(child.shape) < rate, rng.choice(5, size=child.shape, p=CELL_PROBS), child)
        if is_valid_body(child):
            return child
    return None


def test_mutation_attempts_accumulate_as_evogyms():
    # a thin body, so that many attempts come out invalid and are retried
    parent = np.array([[0, 0, 0, 0, 0], [0, 0, 3, 0, 0], [0, 0, 1, 0, 0], [0, 0, 4, 0, 0], [0, 0, 0, 0, 0]])
    retried = 0
    for seed in range(40):
        ours, ref = (
            try_mutate(parent, np.random.default_rng(seed), rate=0.3),
            evogym_mutate(parent, np.random.default_rng(seed), 0.3),
        )
        assert (ours is None and ref is None) or np.array_equal(ours, ref)
        r = np.random.default_rng(seed)
        retried += not is_valid_body(np.where(r.random((5, 5)) < 0.3, r.choice(5, size=(5, 5), p=CELL_PROBS), parent))
    assert retried > 5
    # a new child (valid, not the parent, not excluded): EvoGym's mutate from the parent, again if need be
    rng1, rng2 = np.random.default_rng(7), np.random.default_rng(7)
    child = mutate_body(parent, rng1, rate=0.3, exclude={body_hash(parent)})
    while True:
        ref = evogym_mutate(parent, rng2, 0.3)
        if ref is not None and not np.array_equal(ref, parent):
            break
    assert np.array_equal(child, ref)
    # 50 invalid attempts: no child (every cell turns empty)
    assert try_mutate(parent, np.random.default_rng(0), rate=1.0, probs=[1, 0, 0, 0, 0]) is None


def test_ga_children_follow_evogyms_loop():
    ctx = SurrogateContext("up_stepper", 1000)
    ga = GA("up_stepper", GA.Config.preset("smoke"), 0, ctx)
    parents = [
        np.array([[0, 0, 0, 0, 0], [0, 0, 3, 0, 0], [0, 0, 1, 0, 0], [0, 0, 4, 0, 0], [0, 0, 0, 0, 0]]),
        np.array([[0, 0, 0, 0, 0], [0, 3, 3, 3, 0], [0, 0, 0, 0, 0], [0, 0, 0, 0, 0], [0, 0, 0, 0, 0]]),
    ]
    ga.seen = {body_hash(p) for p in parents}
    rng = np.random.default_rng(np.random.SeedSequence(5))
    ga.rng = np.random.default_rng(np.random.SeedSequence(5))
    kids = ga.children(parents, 6)
    expected, seen = [], {body_hash(p) for p in parents}
    while len(expected) < 6:  # pick a parent uniformly, mutate; keep it if valid and unseen, else start over
        c = evogym_mutate(parents[rng.integers(2)], rng, 0.1)
        if c is not None and body_hash(c) not in seen:
            seen.add(body_hash(c))
            expected.append(c)
    assert [k.tolist() for k in kids] == [e.tolist() for e in expected]


def test_ga_and_bo_and_random_search_resume_exactly_from_a_safe_checkpoint():
    a1, _ = resumes_exactly(GA, 3, 60, 2, 2)
    assert a1.generation == 4
    resumes_exactly(BO, 1, 36, 1, 1)
    resumes_exactly(RandomSearch, 2, 36, 1, 1)


def test_cppn_neat_config_is_evogyms():
    official = {  # EvoGym's examples/cppn_neat/neat.cfg
        "NEAT": {
            "fitness_criterion": "max",
            "fitness_threshold": "0",
            "no_fitness_termination": "True",
            "pop_size": "50",
            "reset_on_extinction": "True",
        },
        "DefaultGenome": {
            "num_inputs": "3",
            "num_hidden": "1",
            "num_outputs": "5",
            "initial_connection": "partial_direct 0.5",
            "feed_forward": "True",
            "compatibility_disjoint_coefficient": "1.0",
            "compatibility_weight_coefficient": "0.6",
            "conn_add_prob": "0.2",
            "conn_delete_prob": "0.2",
            "node_add_prob": "0.2",
            "node_delete_prob": "0.2",
            "activation_default": "sigmoid",
            "activation_options": "sigmoid",
            "activation_mutate_rate": "0.0",
            "aggregation_default": "sum",
            "aggregation_options": "sum",
            "aggregation_mutate_rate": "0.0",
            "bias_init_mean": "0.0",
            "bias_init_stdev": "1.0",
            "bias_replace_rate": "0.1",
            "bias_mutate_rate": "0.7",
            "bias_mutate_power": "0.5",
            "bias_max_value": "30.0",
            "bias_min_value": "-30.0",
            "response_init_mean": "1.0",
            "response_init_stdev": "0.0",
            "response_replace_rate": "0.0",
            "response_mutate_rate": "0.0",
            "response_mutate_power": "0.0",
            "response_max_value": "30.0",
            "response_min_value": "-30.0",
            "weight_max_value": "30",
            "weight_min_value": "-30",
            "weight_init_mean": "0.0",
            "weight_init_stdev": "1.0",
            "weight_mutate_rate": "0.8",
            "weight_replace_rate": "0.1",
            "weight_mutate_power": "0.5",
            "enabled_default": "True",
            "enabled_mutate_rate": "0.01",
        },
        "DefaultSpeciesSet": {"compatibility_threshold": "3.0"},
        "DefaultStagnation": {},
        "DefaultReproduction": {},
    }
    ours = configparser.ConfigParser()
    ours.read(CONFIG_FILE)
    assert {s: dict(ours[s]) for s in ours.sections()} == official
    cfg = neat_config(12)  # the library's defaults fill the empty sections; the run's size replaces 50
    assert cfg.pop_size == 12 and cfg.genome_config.compatibility_weight_coefficient == 0.6
    assert (
        cfg.stagnation_config.species_fitness_func,
        cfg.stagnation_config.max_stagnation,
        cfg.stagnation_config.species_elitism,
    ) == ("mean", 15, 0)
    assert (cfg.reproduction_config.elitism, cfg.reproduction_config.survival_threshold) == (0, 0.2)


def bare_genome(cfg, biases):
    """A genome without connections whose output node k has bias ``biases[k]``."""
    g = next(iter(neat.Population(cfg, seed=0).population.values()))
    g.connections.clear()
    for key, node in g.nodes.items():
        node.bias = biases[key] if key in biases else 0.0
    return g


def add_connection(cfg, g, key, weight):
    c = cfg.genome_config.connection_gene_type(key, innovation=900 + len(g.connections))
    c.weight, c.enabled = weight, True
    g.connections[key] = c


def test_cppn_maps_a_known_genome_to_a_known_body():
    cfg = neat_config()
    g = bare_genome(cfg, {3: 0.9})  # output 3 (horizontal actuator) wins everywhere
    assert (genome_body(g, cfg, (4, 3)) == 3).all()
    # output 4 = sigmoid(5 * 4x) grows with the row x: past 0.9 the lower rows turn to vertical actuators
    add_connection(cfg, g, (-1, 4), 4.0)
    body = genome_body(g, cfg, (4, 3))
    assert (body[0] == 3).all() and (body[3] == 4).all()
    assert cppn_inputs((2, 3)).tolist()[4] == [1.0, 1.0, 0.5]


def test_cppn_node_without_inputs_gives_its_raw_bias_as_pytorch_neat():
    # EvoGym draws bodies with PyTorch-NEAT, where a node without inputs outputs its bias itself; neat-python's
    # FeedForwardNetwork gives sigmoid(5 * bias) there instead (checked here), which changes the argmax
    cfg = neat_config()
    g = bare_genome(cfg, {3: 2.0})
    add_connection(cfg, g, (-1, 4), 4.0)
    net = neat.nn.FeedForwardNetwork.create(g, cfg)
    assert net.activate([3.0, 0.0, 0.0])[3] == pytest.approx(1 / (1 + np.exp(-10.0)))
    assert (genome_body(g, cfg, (4, 3)) == 3).all()  # raw bias 2.0 beats any sigmoid output (< 1)
    # a hidden node without inputs feeds its raw bias on: output 1 = sigmoid(5 * (0.5 * 1.2 + 0))
    h = bare_genome(cfg, {3: 0.9})
    hidden = next(k for k in h.nodes if k not in cfg.genome_config.output_keys)
    h.nodes[hidden].bias = 1.2
    add_connection(cfg, h, (hidden, 1), 0.5)
    from cuco_bench.algorithms.cppn_neat import cppn_outputs

    assert cppn_outputs(h, cfg, (2, 2))[1] == pytest.approx([1 / (1 + np.exp(-3.0))] * 4, rel=1e-6)
    assert (genome_body(h, cfg, (2, 2)) == 1).all()


def test_cppn_neat_replaces_invalid_and_duplicate_genomes_by_fresh_ones():
    import copy

    ctx = SurrogateContext("up_stepper", 1000)
    algo = CPPNNEAT("up_stepper", CPPNNEAT.Config.preset("smoke"), 0, ctx)
    pop, cfg = algo.pop, algo.neat_config
    keys = list(pop.population)
    good = next(g for g in pop.population.values() if is_valid_body(algo.body(g)))
    for k in keys:  # every genome draws the same valid body, except one that draws nothing at all
        pop.population[k] = copy.deepcopy(good)
        pop.population[k].key = k
    pop.population[keys[1]] = bare_genome(cfg, {0: 1.0})
    pop.population[keys[1]].key = keys[1]
    assert not is_valid_body(algo.body(pop.population[keys[1]]))
    pop.species.speciate(cfg, pop.population, pop.generation)
    evaluated = []
    ask = algo.ask

    def ask_and_note():  # the genomes asked for are the ones evaluated
        bodies = ask()
        evaluated.extend(algo.pop.population)
        return bodies

    algo.ask = ask_and_note
    algo.step()
    # the first copy is kept; the others are replaced by fresh random genomes (new keys, no parents)
    assert evaluated[0] == keys[0] and len(evaluated) == len(keys)
    assert all(k > max(keys) and pop.reproduction.ancestors[k] == () for k in evaluated[1:])
    assert len({body_hash(b) for b in ctx.bodies}) == len(ctx.bodies) == len(keys)


@pytest.mark.learning
def test_cppn_neat_improves_the_surrogate_and_resumes_exactly():
    """96 robots on the surrogate: the best ends above the first evaluation (seeds 0-4: 8 -> 11,
    13 -> 15, 11 -> 12, 9 -> 17, 9 -> 15; integer scores, the same on every CPU; a NEAT that evolved
    no genome would stay at its first), every body is new and valid, and a resumed run continues as
    the uninterrupted one."""
    algo, ctx, recs = run(CPPNNEAT, 1, 96)
    assert recs[-1]["best_score"] > recs[0]["eval_score"]
    assert len({body_hash(b) for b in ctx.bodies}) == len(ctx.bodies)
    assert all(is_valid_body(b) for b in ctx.bodies)  # invalid bodies never simulated
    # resume: the same future from a checkpoint read with weights_only=True
    a1, a2 = resumes_exactly(CPPNNEAT, 2, 120, 3, 3)
    from cuco_bench.algorithms.cppn_neat import population_state

    s1, s2 = population_state(a1.pop), population_state(a2.pop)
    assert s1 == s2 and len(s1["species"]) >= 1 and s1["generation"] == 6


@pytest.mark.learning
def test_bo_beats_random_search_on_a_surrogate():
    """GP-based BO's best after 48 evaluations of the surrogate beats random search's by more than 1.0
    in the mean over seeds 0-2. Measured (AMD EPYC Zen 5; the same under OpenBLAS's Prescott kernels
    and torch's and numba's generic ones), BO / random search: seeds 0-5 15/8, 10/7, 9/10, 14/9, 15/9,
    19/10 (mean gap of seeds 0-2: 3.0, of seeds 3-5: 6.7). A BO whose proposals ignore its GP is the random
    search it is measured against, and fails."""
    bo = [run(BO, s, 48)[2][-1]["best_score"] for s in range(3)]
    rs = [run(RandomSearch, s, 48)[2][-1]["best_score"] for s in range(3)]
    assert np.mean(bo) > np.mean(rs) + 1.0, (bo, rs)


def test_expected_improvement_and_encoding():
    assert one_hot([[[0, 4]]]).tolist() == [[1, 0, 0, 0, 0, 0, 0, 0, 0, 1]]
    # GPyOpt's EI of a cost (to minimise): below the incumbent is better, a certain point improves by its gap
    ei = expected_improvement(np.array([0.0, -1.0, -1.0]), np.array([1.0, 1.0, 0.0]), -0.5, 0.0)
    assert ei[1] > ei[0] > 0 and ei[2] == pytest.approx(0.5)
