"""The population baselines' own mechanisms, on cheap surrogate fitnesses (no physics)."""

import pickle
from types import SimpleNamespace

import neat
import numpy as np
import pytest

from algorithms.bo import BO, expected_improvement, one_hot
from algorithms.cppn_neat import CPPNNEAT, cppn_inputs, genome_body, neat_config
from algorithms.ga import GA, n_survivors
from algorithms.random_search import RandomSearch
from cuco_bench.bodies import body_hash

TARGET = np.array([[1, 1, 1, 1, 1], [3, 3, 2, 3, 3], [3, 3, 2, 3, 3], [4, 4, 0, 4, 4], [4, 4, 0, 4, 4]])


def match(body):
    return float((np.asarray(body) == TARGET).sum())


class SurrogateContext:
    """A stand-in for the runner's context: fitness = a function of the body, one step per robot."""

    def __init__(self, task, budget, f=match):
        from cuco_bench.registry import resolve_task
        self.task, self.budget, self.f, self.spent, self.bodies = resolve_task(task), budget, f, 0, []

    @property
    def remaining(self):
        return max(self.budget - self.spent, 0)

    @property
    def exhausted(self):
        return self.spent >= self.budget

    def map(self, bodies, seeds, cfg):
        out = []
        for b in bodies:
            if self.exhausted:
                out.append(None)
                continue
            self.spent += 1
            self.bodies.append(np.asarray(b))
            out.append(SimpleNamespace(fitness=self.f(b), body=np.asarray(b).tolist(), env_steps=1))
        return out


def run(cls, seed, budget, task="up_stepper"):
    ctx = SurrogateContext(task, budget)
    algo = cls(task, cls.Config.preset("smoke"), seed, ctx)
    records = []
    while not ctx.exhausted:
        records.append(algo.step())
    return algo, ctx, records


def test_ga_survivor_schedule():
    assert [n_survivors(12, r) for r in (1.0, 0.75, 0.5, 0.25, 0.1, 0.0)] == [8, 6, 4, 2, 2, 2]


def test_ga_keeps_survivors_and_mutates_at_its_rate():
    algo, ctx, recs = run(GA, 0, 120)
    assert recs[-1]["best_score"] > recs[0]["best_score"]       # evolution improves the surrogate
    assert len({body_hash(b) for b in ctx.bodies}) == len(ctx.bodies)  # never the same body twice
    # every child after the first generation differs from some survivor in about 10 % of its cells
    first = ctx.bodies[:12]
    diffs = [min((c != p).mean() for p in first) for c in ctx.bodies[12:12 + (12 - recs[0]["survivors"])]]
    assert 0.0 < np.mean(diffs) < 0.2
    # survivors are not trained again: the second generation trained only the children
    assert len(recs[1]["scores"]) == 12 - recs[0]["survivors"]


def test_cppn_maps_a_known_genome_to_a_known_body():
    cfg = neat_config()
    g = next(iter(neat.Population(cfg, seed=0).population.values()))
    g.connections.clear()
    for key, node in g.nodes.items():
        node.bias = 0.0
    g.nodes[3].bias = 5.0  # output 3 (horizontal actuator) wins everywhere
    assert (genome_body(g, cfg, (4, 3)) == 3).all()
    # output 4 grows with the row: the lower rows turn to vertical actuators
    c = cfg.genome_config.connection_gene_type((-1, 4), innovation=999)
    c.weight, c.enabled = 4.0, True
    g.connections[(-1, 4)] = c
    body = genome_body(g, cfg, (4, 3))
    assert (body[0] == 3).all() and (body[3] == 4).all()
    assert cppn_inputs((2, 3)).tolist()[4] == [1.0, 1.0, 0.5]


def test_cppn_neat_improves_the_surrogate_and_resumes_exactly():
    algo, ctx, recs = run(CPPNNEAT, 1, 96)
    assert recs[-1]["best_score"] > recs[0]["eval_score"]
    assert len({body_hash(b) for b in ctx.bodies}) == len(ctx.bodies)
    assert all(np.any((b == 3) | (b == 4)) for b in ctx.bodies)   # invalid bodies never simulated
    # resume: the same future from a saved state
    ctx1 = SurrogateContext("up_stepper", 60)
    a1 = CPPNNEAT("up_stepper", CPPNNEAT.Config.preset("smoke"), 2, ctx1)
    a1.step(); a1.step()
    state = pickle.loads(pickle.dumps(a1.state_dict()))  # as the runner's checkpoint stores it
    ctx2 = SurrogateContext("up_stepper", 60)
    ctx2.spent = ctx1.spent
    a2 = CPPNNEAT("up_stepper", CPPNNEAT.Config.preset("smoke"), 99, ctx2)
    a2.load_state_dict(state)
    n1 = len(ctx1.bodies)
    a1.step(); a2.step()
    assert len(ctx2.bodies) > 0
    assert [body_hash(b) for b in ctx1.bodies[n1:]] == [body_hash(b) for b in ctx2.bodies]


def test_bo_beats_random_search_on_a_surrogate():
    bo = [run(BO, s, 48)[2][-1]["best_score"] for s in range(3)]
    rs = [run(RandomSearch, s, 48)[2][-1]["best_score"] for s in range(3)]
    assert np.mean(bo) > np.mean(rs) + 1.0, (bo, rs)


def test_expected_improvement_and_encoding():
    assert one_hot([[[0, 4]]]).tolist() == [[1, 0, 0, 0, 0, 0, 0, 0, 0, 1]]
    ei = expected_improvement(np.array([0.0, 1.0, 1.0]), np.array([1.0, 1.0, 0.0]), 0.5, 0.0)
    assert ei[1] > ei[0] > 0 and ei[2] == pytest.approx(0.5)
