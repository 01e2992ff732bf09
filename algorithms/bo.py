"""BO: Bayesian optimisation of bodies with a Gaussian-process surrogate (EvoGym's ``bo``; DESIGN §6).

A GP (scikit-learn, Matérn 5/2 plus a white-noise term) models fitness over one-hot encoded cells
(5 numbers per cell). The first batch is 12 random valid unique bodies; after that every batch of 12
is chosen by expected improvement with a kriging believer: pick the best candidate, pretend its
fitness is the GP's mean there, refit, pick the next. Candidates are valid, unseen bodies: mutations
of the best bodies found so far (local search) and fresh random samples, so no simulation is spent
on an invalid body (EvoGym's BO searched a relaxed space and gave invalid bodies fitness -10; here
the acquisition is optimised over valid bodies only).
"""

import warnings
from dataclasses import dataclass

import numpy as np
from scipy.stats import norm
from sklearn.exceptions import ConvergenceWarning
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import ConstantKernel, Matern, WhiteKernel

from cuco_bench.bodies import body_hash, mutate_body, sample_body
from cuco_bench.population import PopulationAlgorithm, PopulationConfig


@dataclass
class BOConfig(PopulationConfig):
    n_local: int = 300        # candidates per pick made by mutating the best bodies
    n_random: int = 200       # candidates per pick drawn at random
    n_parents: int = 5        # how many of the best bodies the local candidates come from
    xi: float = 0.01          # exploration margin of expected improvement

    LIMITS = {"n_local": (0, None), "n_random": (0, None), "n_parents": (1, None), "xi": (0.0, None)}


def one_hot(bodies) -> np.ndarray:
    b = np.asarray(bodies, dtype=np.int64)
    return np.eye(5)[b.reshape(len(b), -1)].reshape(len(b), -1)


def expected_improvement(mu, sigma, best, xi):
    sigma = np.maximum(sigma, 1e-12)
    z = (mu - best - xi) / sigma
    return (mu - best - xi) * norm.cdf(z) + sigma * norm.pdf(z)


def fit_gp(X, y, seed, kernel=None):
    kernel = kernel or (ConstantKernel(1.0) * Matern(length_scale=3.0, nu=2.5) + WhiteKernel(1e-2))
    gp = GaussianProcessRegressor(kernel=kernel, normalize_y=True, n_restarts_optimizer=2, random_state=int(seed))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        gp.fit(X, y)
    return gp


def propose_batch(bodies, scores, n, shape, rng, seen, cfg: BOConfig):
    """``n`` new bodies by expected improvement with a kriging believer."""
    X, y = one_hot(bodies), np.asarray(scores, dtype=float)
    gp = fit_gp(X, y, rng.integers(2 ** 31))
    fixed = gp.kernel_  # the believer refits keep the fitted hyperparameters
    order = np.argsort(-y)
    chosen, taken = [], set(seen)
    for _ in range(n):
        cands = []
        for k in range(cfg.n_local):
            parent = bodies[order[k % min(cfg.n_parents, len(order))]]
            c = mutate_body(parent, rng)
            if body_hash(c) not in taken:
                cands.append(c)
        for _ in range(cfg.n_random):
            c = sample_body(shape, rng)
            if body_hash(c) not in taken:
                cands.append(c)
        mu, sd = gp.predict(one_hot(cands), return_std=True)
        ei = expected_improvement(mu, sd, y.max(), cfg.xi)
        pick = cands[int(np.argmax(ei))]
        chosen.append(pick)
        taken.add(body_hash(pick))
        X = np.vstack([X, one_hot([pick])])
        y = np.append(y, gp.predict(one_hot([pick]))[0])  # the believer: its mean as the observation
        gp = GaussianProcessRegressor(kernel=fixed, normalize_y=True, optimizer=None).fit(X, y)
    return chosen


class BO(PopulationAlgorithm):
    Config = BOConfig

    def __init__(self, task, config, seed, ctx):
        super().__init__(task, config, seed, ctx)
        self.bodies, self.scores = [], []   # the GP's data: trained bodies and their fitness

    def ask(self):
        if not self.bodies:
            return self.draw_unique(self.config.pop_size)
        return propose_batch(self.bodies, self.scores, self.config.pop_size, self.task.design_space,
                             self.rng, self.seen, self.config)

    def tell(self, bodies, results):
        for b, r in zip(bodies, results):
            self.seen.add(body_hash(b))
            if r is not None:
                self.bodies.append(np.asarray(b))
                self.scores.append(float(r.fitness))
        return {"data": len(self.scores)}

    def algo_state(self):
        return {"bodies": [np.asarray(b).tolist() for b in self.bodies], "scores": [float(x) for x in self.scores]}

    def load_algo_state(self, s):
        self.bodies = [np.asarray(b, dtype=np.int64) for b in s["bodies"]]
        self.scores = [float(x) for x in s["scores"]]
