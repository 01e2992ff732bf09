"""BO: EvoGym's Bayesian optimisation of bodies (its ``examples/bo``, built on EvoGym's fork of GPyOpt),
written anew from what that code does.

The search space is categorical: each cell is one of the 5 materials (empty, rigid, soft, H and V
actuator), one-hot encoded for the model (5 numbers per cell, GPyOpt's encoding of a categorical
variable), with the constraint "connected and has an actuator". The model is a GP with a Matérn 5/2
kernel (one variance, one length scale: no ARD) and a Gaussian noise, on the cost ``-fitness``
normalised to mean 0 and standard deviation 1 (GPyOpt minimises; ``normalize_Y``, 'stats'). Its
hyper-parameters maximise the marginal likelihood (no priors), with 5 L-BFGS runs per fit: the first
from the previous fit's values (GPyOpt keeps one model and refits it; at the first fit variance 1,
length scale 1, noise 0.01 × the variance of the normalised cost), the other 4 from GPy's random
restart (variance and length scale softplus(N(0, 1)), noise 1e-9 + (1e6 - 1e-9) · sigmoid(N(0, 1)));
the noise is bounded to [1e-9, 1e6]. The best of the 5 is kept.

- The first batch is 12 (the population size) random valid bodies, each cell uniform over the 5
  materials (GPyOpt's ``initial_design('random')``: draws rejected until valid).
- Every later batch is GPyOpt's ``ThompsonBatch`` with de-duplication: 25,000 random valid bodies
  (drawn as the first batch), duplicates among them and bodies already seen removed, are ranked by a
  marginal Thompson sample (an independent draw from N(mean, std) of the GP's prediction at each
  body, noise included); the lowest 60 (5 × the batch) are the anchors. In that order, each anchor is
  improved by L-BFGS-B (box [0, 1] on every one-hot number) on the expected improvement of the cost
  (jitter 0.01 in normalised units, the incumbent the lowest posterior mean at the data) times the
  constraint indicator, and rounded to the categorical encoding (argmax per cell). The indicator is
  evaluated as GPyOpt does, on the *zipped* relaxed point (a cell's value is sum_i i·x_i, so a cell
  counts as empty only when that sum is exactly 0 and as an actuator only when it is exactly 3 or 4):
  a step that breaks it scores 0, so the line search backs off from it. If L-BFGS ends in an abnormal
  line search, the anchor itself is taken; if the rounded body was seen before, the anchor is taken;
  the result joins the batch unless the batch or the data already holds it, then the anchor joins
  unless it is held too. The batch stops at 12; when the anchors run out first it is smaller.
- A rounded body can be invalid: it is scored -10 (EvoGym's cost 10) without a training, and that
  score enters the GP's data like any other. Only valid bodies go to ``ctx.train``.

Departures, each kept for a reason:

- The GP is scikit-learn's (already a dependency) with our own restart loop reproducing GPy's, and
  the posterior's gradients (for L-BFGS) written out here; on the same data it gives GPy's model
  (docs/validation.md, "BO against EvoGym's"). The fit's L-BFGS runs in log space (GPy's in softplus
  space): other paths to the same optimum. GPy's kernel variance and length scale are unbounded;
  scikit-learn needs bounds, [1e-5, 1e5], and adds 1e-10 to the kernel's diagonal.
- L-BFGS-B is scipy's, as GPyOpt's; a modern scipy ports it from Fortran to C, so an abnormal end is
  recognised by "ABNORMAL" in its message rather than GPyOpt's exact Fortran string.
- The first batch has no duplicates (GPyOpt's could: with probability ~4e-5 on 3x3, ~3e-16 on 5x5).
- An invalid body costs no environment steps, and so no budget: EvoGym counted it as one of its
  ``max_evaluations``, our budget is environment steps.
- All randomness comes from the run's generator (``self.rng``) instead of numpy's global one, so a
  seed gives one run and a resumed run continues exactly; the state is plain data.
"""

import math
import warnings
from dataclasses import dataclass

import numpy as np
from scipy.linalg import cho_solve, solve_triangular
from scipy.optimize import fmin_l_bfgs_b, minimize
from scipy.special import erfc
from sklearn.exceptions import ConvergenceWarning
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import ConstantKernel, Matern, WhiteKernel
from threadpoolctl import threadpool_limits

from cuco_bench.bodies import MAX_TRIES, body_hash
from cuco_bench.population import PopulationAlgorithm, PopulationConfig

N_TYPES = 5  # empty, rigid, soft, H actuator, V actuator
INVALID_FITNESS = -10.0  # EvoGym's eval_genome_cost returns cost 10 for an invalid body
NOISE_BOUNDS = (1e-9, 1e6)  # GPyOpt's GPModel: Gaussian_noise.constrain_bounded(1e-9, 1e6)
KERNEL_BOUNDS = (1e-5, 1e5)  # scikit-learn needs bounds where GPy has none (see the docstring)
SQRT5 = math.sqrt(5.0)


@dataclass
class BOConfig(PopulationConfig):
    n_candidates: int = 25_000  # random bodies per Thompson ranking (ThompsonSamplingAnchorPointsGenerator)
    anchors_per_robot: int = 5  # anchors = 5 x the batch (SamplingBasedBatchEvaluator.num_anchor)
    jitter: float = 0.01  # AcquisitionEI's jitter, in normalised cost units
    gp_restarts: int = 5  # GPModel's optimize_restarts

    LIMITS = {
        "n_candidates": (1, None),
        "anchors_per_robot": (1, None),
        "jitter": (0.0, None),
        "gp_restarts": (1, None),
    }


# ---- the encoding and the constraint


def one_hot(bodies) -> np.ndarray:
    """Bodies (n, h, w) as GPyOpt's model inputs: 5 numbers per cell, row-major."""
    b = np.asarray(bodies, dtype=np.int64)
    return np.eye(N_TYPES)[b.reshape(len(b), -1)].reshape(len(b), -1)


def round_one_hot(X, shape) -> np.ndarray:
    """GPyOpt's ``round_optimum`` for categorical cells: the largest of each cell's 5 numbers (the
    first on a tie), as bodies (n, h, w)."""
    X = np.asarray(X, dtype=float).reshape(-1, shape[0] * shape[1], N_TYPES)
    return X.argmax(axis=2).reshape(-1, *shape).astype(np.int64)


def zip_cells(X, shape) -> np.ndarray:
    """GPyOpt's ``model_to_objective`` for categorical cells: sum_i i * x_i per cell, left to right as
    its Python ``sum`` adds them (so exact one-hot rows give the integer material)."""
    X = np.asarray(X, dtype=float).reshape(-1, shape[0] * shape[1], N_TYPES)
    z = 0 * X[..., 0]
    for i in range(1, N_TYPES):
        z = z + i * X[..., i]
    return z.reshape(-1, *shape)


def valid_mask(bodies) -> np.ndarray:
    """EvoGym's ``is_connected(b) and has_actuator(b)`` for each of ``bodies`` (n, h, w), any numbers:
    the cells that are not 0 form one side-connected piece, and some cell is exactly 3 or 4."""
    b = np.asarray(bodies)
    n = b.shape[0]
    filled = b != 0
    flat = filled.reshape(n, -1)
    any_filled = flat.any(axis=1)
    reached = np.zeros_like(flat)
    reached[np.arange(n), flat.argmax(axis=1)] = any_filled  # flood fill from the first filled cell
    reached = reached.reshape(filled.shape)
    while True:
        grown = reached.copy()
        grown[:, 1:] |= reached[:, :-1]
        grown[:, :-1] |= reached[:, 1:]
        grown[:, :, 1:] |= reached[:, :, :-1]
        grown[:, :, :-1] |= reached[:, :, 1:]
        grown &= filled
        if np.array_equal(grown, reached):
            break
        reached = grown
    connected = any_filled & (reached == filled).reshape(n, -1).all(axis=1)
    actuator = ((b == 3) | (b == 4)).reshape(n, -1).any(axis=1)
    return connected & actuator


def random_valid_bodies(shape, n: int, rng: np.random.Generator) -> np.ndarray:
    """GPyOpt's ``initial_design('random', ...)`` with the constraint: rounds of ``n`` bodies with each
    cell uniform over the 5 materials, the valid ones kept, until ``n`` are; the first ``n``."""
    out, kept = [], 0
    for _ in range(MAX_TRIES):
        draw = rng.integers(0, N_TYPES, size=(n, *shape))
        ok = draw[valid_mask(draw)]
        out.append(ok)
        kept += len(ok)
        if kept >= n:
            return np.concatenate(out)[:n].astype(np.int64)
    raise RuntimeError(f"BO: no {n} valid bodies of shape {tuple(shape)} in {MAX_TRIES} rounds")


# ---- the GP (scikit-learn's fit, GPy's restarts, the posterior with its gradients)


def _softplus(z):
    return np.logaddexp(0.0, z)


def gpy_restart_start(rng: np.random.Generator) -> np.ndarray:
    """GPy's ``randomize()`` for (Matern52.variance, Matern52.lengthscale, Gaussian_noise.variance):
    N(0, 1) in the optimiser's space, mapped by Logexp (softplus) and by Logistic(1e-9, 1e6)."""
    z = rng.standard_normal(3)
    lo, hi = NOISE_BOUNDS
    return np.array([_softplus(z[0]), _softplus(z[1]), lo + (hi - lo) / (1.0 + np.exp(-z[2]))])


def fit_gp(X, y, theta0, rng: np.random.Generator, restarts: int = 5) -> "Posterior":
    """The GP of GPyOpt's ``GPModel`` on inputs ``X`` and normalised costs ``y``: maximum marginal
    likelihood over (variance, length scale, noise), the first L-BFGS run from ``theta0`` and the
    others from GPy's random restarts; the best run is kept."""
    theta0 = np.clip(
        np.asarray(theta0, dtype=float),
        [KERNEL_BOUNDS[0]] * 2 + [NOISE_BOUNDS[0]],
        [KERNEL_BOUNDS[1]] * 2 + [NOISE_BOUNDS[1]],
    )

    def optimizer(obj_func, initial_theta, bounds):
        starts = [initial_theta] + [
            np.clip(np.log(gpy_restart_start(rng)), bounds[:, 0], bounds[:, 1]) for _ in range(restarts - 1)
        ]
        best = None
        for s in starts:
            # GPy's optimizer 'bfgs' is scipy's L-BFGS-B with max_iters=1000 (maxiter and maxfun)
            res = minimize(
                obj_func, s, jac=True, method="L-BFGS-B", bounds=bounds, options={"maxiter": 1000, "maxfun": 1000}
            )
            if np.isfinite(res.fun) and (best is None or res.fun < best.fun):
                best = res
        return (best.x, best.fun) if best is not None else (initial_theta, obj_func(initial_theta)[0])

    kernel = ConstantKernel(theta0[0], KERNEL_BOUNDS) * Matern(theta0[1], KERNEL_BOUNDS, nu=2.5) + WhiteKernel(
        theta0[2], NOISE_BOUNDS
    )
    gp = GaussianProcessRegressor(kernel, alpha=1e-10, optimizer=optimizer, normalize_y=False)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        gp.fit(np.asarray(X, dtype=float), np.asarray(y, dtype=float))
    return Posterior(gp)


class Posterior:
    """The fitted GP's prediction of the (normalised) cost, with the noise included as GPy's
    ``predict`` does (GPyOpt's ``GPModel.predict``, variance clipped at 1e-10), and its gradient."""

    def __init__(self, gp: GaussianProcessRegressor):
        k = gp.kernel_
        self.variance = float(k.k1.k1.constant_value)
        self.lengthscale = float(k.k1.k2.length_scale)
        self.noise = float(k.k2.noise_level)
        self.X, self.L, self.alpha = gp.X_train_, gp.L_, gp.alpha_.ravel()
        self.sq = (self.X**2).sum(axis=1)
        self.lml = float(gp.log_marginal_likelihood_value_)

    @property
    def theta(self) -> list:
        return [self.variance, self.lengthscale, self.noise]

    def _cross(self, Xs):
        d2 = (Xs**2).sum(axis=1)[:, None] + self.sq[None, :] - 2.0 * Xs @ self.X.T
        r = np.sqrt(np.maximum(d2, 0.0)) / self.lengthscale
        e = np.exp(-SQRT5 * r)
        return self.variance * (1.0 + SQRT5 * r + 5.0 / 3.0 * r**2) * e, r, e

    def predict(self, Xs, chunk: int = 4096):
        Xs = np.atleast_2d(np.asarray(Xs, dtype=float))
        m, v = np.empty(len(Xs)), np.empty(len(Xs))
        for i in range(0, len(Xs), chunk):
            K, _, _ = self._cross(Xs[i : i + chunk])
            m[i : i + chunk] = K @ self.alpha
            w = solve_triangular(self.L, K.T, lower=True, check_finite=False)
            v[i : i + chunk] = self.variance + self.noise - (w**2).sum(axis=0)
        return m, np.sqrt(np.clip(v, 1e-10, np.inf))

    def predict_with_gradients(self, x):
        """Mean, std and their gradients at one point ``x`` (GPyOpt's ``predict_withGradients``)."""
        x = np.asarray(x, dtype=float)
        K, r, e = self._cross(x[None, :])
        k, r, e = K[0], r[0], e[0]
        coef = -self.variance * 5.0 / (3.0 * self.lengthscale**2) * (1.0 + SQRT5 * r) * e  # dk/dx = coef * (x - X_i)
        dk = coef[:, None] * (x[None, :] - self.X)
        m = float(k @ self.alpha)
        w = cho_solve((self.L, True), k, check_finite=False)
        v = max(self.variance + self.noise - float(k @ w), 1e-10)
        s = math.sqrt(v)
        return m, s, self.alpha @ dk, (-2.0 * (w @ dk)) / (2.0 * s)

    def fmin(self) -> float:
        """GPyOpt's ``get_fmin``: the lowest posterior mean at the data."""
        return float(self.predict(self.X)[0].min())


def expected_improvement(m, s, fmin, jitter):
    """GPyOpt's EI of a cost to minimise: s (u Phi(u) + phi(u)), u = (fmin - m - jitter) / s, s >= 1e-10."""
    s = np.maximum(np.asarray(s, dtype=float), 1e-10)
    u = (fmin - np.asarray(m, dtype=float) - jitter) / s
    phi, Phi = np.exp(-0.5 * u**2) / math.sqrt(2 * math.pi), 0.5 * erfc(-u / math.sqrt(2))
    return s * (u * Phi + phi)


def acquisition(post: Posterior, shape, jitter: float):
    """GPyOpt's ``acquisition_function_withGradients`` for EI: minus EI times the constraint indicator
    of the zipped point, and its gradient (EI's gradient is ds * phi - Phi * dm)."""
    fmin = post.fmin()

    def f_df(x):
        m, s, dm, ds = post.predict_with_gradients(x)
        s = max(s, 1e-10)
        u = (fmin - m - jitter) / s
        phi, Phi = math.exp(-0.5 * u * u) / math.sqrt(2 * math.pi), 0.5 * erfc(-u / math.sqrt(2))
        ind = float(valid_mask(zip_cells(x[None, :], shape))[0])
        return -s * (u * Phi + phi) * ind, -(ds * phi - Phi * dm) * ind

    return f_df


def thompson_anchors(post: Posterior, candidates, n: int, rng: np.random.Generator) -> np.ndarray:
    """GPyOpt's ``ThompsonSamplingAnchorPointsGenerator``: one draw of N(mean, std) per candidate
    (independent, from the marginal posterior), the ``n`` lowest (as a cost) in order."""
    m, s = post.predict(one_hot(candidates))
    score = rng.normal(m, s)
    return np.asarray(candidates)[np.argsort(score, kind="stable")[:n]]


def improve_anchor(anchor, f_df, shape, seen) -> np.ndarray:
    """GPyOpt's ``apply_optimizer`` + ``round_optimum``: L-BFGS-B from the anchor's one-hot code in the
    box [0, 1], rounded; the anchor itself after an abnormal end or when the rounded body was seen."""
    x0 = one_hot([anchor])[0]
    x, _, info = fmin_l_bfgs_b(f_df, x0, bounds=[(0.0, 1.0)] * len(x0), maxiter=1000)
    if "ABNORMAL" in str(info["task"]):
        x = x0
    body = round_one_hot(x, shape)[0]
    return np.asarray(anchor, dtype=np.int64) if body_hash(body) in seen else body


def thompson_batch(post: Posterior, shape, n: int, rng, seen, cfg: BOConfig) -> list:
    """GPyOpt's ``ThompsonBatch.compute_batch`` with a duplicate manager (see the module docstring)."""
    cands = np.unique(random_valid_bodies(shape, cfg.n_candidates, rng).reshape(cfg.n_candidates, -1), axis=0)
    cands = [c.reshape(shape) for c in cands if body_hash(c.reshape(shape)) not in seen]
    if not cands:
        raise RuntimeError("BO: every random candidate body was seen before (the design space is explored)")
    anchors = thompson_anchors(post, cands, cfg.anchors_per_robot * n, rng)
    f_df = acquisition(post, shape, cfg.jitter)
    batch, taken = [], set(seen)
    for a in anchors:
        x = improve_anchor(a, f_df, shape, seen)
        if body_hash(x) not in taken:
            batch.append(x)
            taken.add(body_hash(x))
        elif body_hash(a) not in taken:
            batch.append(np.asarray(a, dtype=np.int64))
            taken.add(body_hash(a))
        if len(batch) == n:
            break
    return batch


def normalise(y) -> np.ndarray:
    """GPyOpt's ``normalize(Y, 'stats')``: minus the mean, over the standard deviation when it is > 0."""
    y = np.asarray(y, dtype=float)
    out = y - y.mean()
    return out / y.std() if y.std() > 0 else out


class BO(PopulationAlgorithm):
    Config = BOConfig

    def __init__(self, task, config, seed, ctx):
        super().__init__(task, config, seed, ctx)
        self.bodies, self.scores = [], []  # the GP's data: every body scored (invalid ones at -10)
        self.theta = None  # the last fit's (variance, length scale, noise)
        self._batch = []  # this step's batch, invalid bodies included (not state)

    def first_batch(self) -> list:
        out = []
        for _ in range(MAX_TRIES):
            for b in random_valid_bodies(self.task.design_space, self.config.pop_size - len(out), self.rng):
                if body_hash(b) not in self.seen:
                    self.seen.add(body_hash(b))
                    out.append(b)
            if len(out) == self.config.pop_size:
                return out
        raise RuntimeError(f"BO: no {self.config.pop_size} unseen valid bodies in {MAX_TRIES} rounds")

    def fit(self) -> Posterior:
        """The GP on the data so far (cost = -fitness, normalised), refitted from the last fit."""
        y = normalise(-np.asarray(self.scores))
        theta0 = self.theta if self.theta is not None else [1.0, 1.0, max(0.01 * y.var(), NOISE_BOUNDS[0])]
        post = fit_gp(one_hot(self.bodies), y, theta0, self.rng, self.config.gp_restarts)
        self.theta = post.theta
        return post

    def ask(self):
        """The batch's valid bodies (the invalid ones are scored in :meth:`tell` without a training)."""
        if not self.bodies:
            self._batch = self.first_batch()
        else:
            # one BLAS thread: the matrices are small (hundreds of rows), and several threads on cores
            # that the trainings or other runs share made a fit ~15x slower here
            with threadpool_limits(1, user_api="blas"):
                self._batch = thompson_batch(
                    self.fit(), tuple(self.task.design_space), self.config.pop_size, self.rng, self.seen, self.config
                )
            self.seen.update(body_hash(b) for b in self._batch)
        return [b for b in self._batch if valid_mask(b[None])[0]]

    def tell(self, bodies, results):
        trained = iter(results)
        invalid = 0
        for b in self._batch:
            if valid_mask(b[None])[0]:
                r = next(trained)
                if r is None:  # the budget ran out before this body's training
                    continue
                score = float(r.fitness)
            else:
                score, invalid = INVALID_FITNESS, invalid + 1
            self.bodies.append(np.asarray(b, dtype=np.int64))
            self.scores.append(score)
        return {"data": len(self.scores), "invalid": invalid, "batch": len(self._batch)}

    def algo_state(self):
        return {
            "bodies": [np.asarray(b).tolist() for b in self.bodies],
            "scores": [float(x) for x in self.scores],
            "theta": None if self.theta is None else [float(t) for t in self.theta],
        }

    def load_algo_state(self, s):
        self.bodies = [np.asarray(b, dtype=np.int64) for b in s["bodies"]]
        self.scores = [float(x) for x in s["scores"]]
        self.theta = None if s.get("theta") is None else [float(t) for t in s["theta"]]


__all__ = [
    "BO",
    "BOConfig",
    "expected_improvement",
    "one_hot",
    "thompson_anchors",
    "improve_anchor",
    "thompson_batch",
    "fit_gp",
    "valid_mask",
    "random_valid_bodies",
]
