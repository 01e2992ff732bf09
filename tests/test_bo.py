"""BO is EvoGym's (examples/bo with its GPyOpt fork): uniform first batch, GPyOpt's GP, Thompson-sampled
anchors improved on EI, invalid rounded bodies scored -10 without a training."""

import cuco_bench.algorithms.bo as bo
import numpy as np
import pytest
from cuco_bench.algorithms.bo import BO, one_hot
from surrogates import TARGET, SurrogateContext, match, resumes_exactly

from cuco_bench.bodies import body_hash
from cuco_bench.sim import is_valid_body


def surrogate_data(n, seed):
    rng = np.random.default_rng(seed)
    B = bo.random_valid_bodies((5, 5), n, rng)
    return B, bo.normalise(-((B == TARGET).sum(axis=(1, 2)) + rng.normal(0, 1, n))), rng


def test_first_batch_is_uniform_over_the_five_materials():
    # EvoGym's BO starts from initial_design('random'): each cell uniform over the 5 materials, redrawn
    # until valid, so ~18 % of the cells are empty (EvoGym's GA sampler, 3/7 empty, gives ~33 %)
    bodies = []
    for seed in range(25):
        algo = BO("walker", BO.Config.preset("smoke"), seed, SurrogateContext("walker", 10**6))
        batch = algo.ask()
        assert len(batch) == 12 and len({body_hash(b) for b in batch}) == 12
        bodies += batch
    cells = np.concatenate([np.asarray(b).ravel() for b in bodies])
    assert np.asarray(bodies[0]).shape == (7, 7) and all(is_valid_body(b) for b in bodies)
    share = np.bincount(cells, minlength=5) / len(cells)
    assert 0.15 < share[0] < 0.21, share
    assert np.all(np.abs(share[1:] - (1 - share[0]) / 4) < 0.015), share


def test_valid_mask_is_evogyms_constraint_also_on_gpyopts_zipped_points():
    rng = np.random.default_rng(0)
    B = rng.integers(0, 5, size=(2000, 5, 5))
    assert bo.valid_mask(B).tolist() == [is_valid_body(b) for b in B]
    # GPyOpt zips a relaxed cell to sum_i i * x_i: (0, 0, .5, 0, .5) counts as an actuator (3), a
    # cell (.9, 0, 0, 0, 0) as empty (0), (.5, .5, 0, 0, 0) as filled (0.5)
    body = np.array([[3, 1, 1]])
    x = one_hot([body])[0].reshape(3, 5)
    x[0] = [0, 0, 0.5, 0, 0.5]
    assert bo.valid_mask(bo.zip_cells(x.ravel()[None], (1, 3)))[0]
    x[0] = [0, 0, 0.4, 0, 0.5]  # no cell is exactly 3 or 4 any more
    assert not bo.valid_mask(bo.zip_cells(x.ravel()[None], (1, 3)))[0]
    x[0], x[1] = [0, 0, 0, 1, 0], [0.9, 0, 0, 0, 0]  # (3, 0, 1): two pieces
    assert not bo.valid_mask(bo.zip_cells(x.ravel()[None], (1, 3)))[0]
    x[1] = [0.5, 0.5, 0, 0, 0]
    assert bo.valid_mask(bo.zip_cells(x.ravel()[None], (1, 3)))[0]


def test_gp_is_gpyopts_gpmodel():
    # reference: GPy 1.16 GPRegression(Matern52(125, variance=1), noise_var=0.01 * Y.var()), noise bounded
    # to [1e-9, 1e6], optimize_restarts(5, 'bfgs', max_iters=1000) as GPyOpt's GPModel, on these data
    B, y, rng = surrogate_data(100, 2023)
    T = bo.random_valid_bodies((5, 5), 5, rng)
    post = bo.fit_gp(one_hot(B), y, [1.0, 1.0, 0.01], np.random.default_rng(0), 5)
    assert post.variance == pytest.approx(3.664319, rel=1e-4)
    assert post.lengthscale == pytest.approx(9.155128, rel=1e-4)
    assert post.noise < 1e-5
    assert post.lml == pytest.approx(-132.539747, abs=1e-4)
    m, s = post.predict(one_hot(T))
    assert m == pytest.approx([0.77865052, 0.96625924, -0.44105165, -0.53924318, -0.10516132], abs=1e-5)
    assert s == pytest.approx([0.80736319, 0.78537396, 0.77568895, 0.76992943, 0.78237076], abs=1e-5)
    # the gradients L-BFGS uses are the posterior's
    x, h = one_hot(T[:1])[0] * 0.9 + 0.02, 1e-6
    m0, s0, dm, ds = post.predict_with_gradients(x)
    e = np.zeros_like(x)
    e[7] = h
    (mp, _, _, _), (mm, _, _, _) = post.predict_with_gradients(x + e), post.predict_with_gradients(x - e)
    assert dm[7] == pytest.approx((mp - mm) / (2 * h), rel=1e-4)
    sp, sm = post.predict_with_gradients(x + e)[1], post.predict_with_gradients(x - e)[1]
    assert ds[7] == pytest.approx((sp - sm) / (2 * h), rel=1e-4)


def test_anchors_are_the_lowest_of_one_marginal_posterior_sample():
    B, y, rng = surrogate_data(40, 1)
    post = bo.fit_gp(one_hot(B), y, [1.0, 1.0, 0.01], rng, 5)
    cands = bo.random_valid_bodies((5, 5), 3000, rng)
    anchors = bo.thompson_anchors(post, cands, 60, np.random.default_rng(5))
    m, s = post.predict(one_hot(cands))
    sample = m + s * np.random.default_rng(5).standard_normal(len(cands))  # independent per body
    assert np.array_equal(anchors, cands[np.argsort(sample)[:60]])


def test_anchors_improved_on_ei_and_rounded():
    B, y, rng = surrogate_data(60, 60)
    post = bo.fit_gp(one_hot(B), y, [1.0, 1.0, 0.01], rng, 5)
    seen = {body_hash(b) for b in B}
    cands = [c for c in bo.random_valid_bodies((5, 5), 25000, rng) if body_hash(c) not in seen]
    anchors = bo.thompson_anchors(post, cands, 60, rng)
    f_df, fmin = bo.acquisition(post, (5, 5), 0.01), post.fmin()
    moved = 0
    for a in anchors:
        x = bo.improve_anchor(a, f_df, (5, 5), seen)
        assert x.shape == (5, 5) and x.dtype == np.int64 and body_hash(x) not in seen
        ei = bo.expected_improvement(*post.predict(one_hot([a, x])), fmin, 0.01)
        assert ei[1] >= ei[0] - 1e-12
        moved += not np.array_equal(x, a)
        # a rounded body seen before gives the anchor back (GPyOpt's duplicate manager)
        if not np.array_equal(x, a):
            assert np.array_equal(bo.improve_anchor(a, f_df, (5, 5), seen | {body_hash(x)}), a)
    assert moved >= 20


def test_a_later_batch_is_thompson_batch_of_unseen_bodies():
    ctx = SurrogateContext("up_stepper", 10**6)
    algo = BO("up_stepper", BO.Config.preset("smoke"), 3, ctx)
    first = algo.step()
    assert first["data"] == 12
    seen, rng_state, theta = set(algo.seen), algo.rng_state(), algo.theta
    batch = algo.ask()
    # the same batch from the functions, from the same state
    algo.set_rng_state(rng_state)
    algo.theta = theta
    post = algo.fit()
    again = bo.thompson_batch(post, (5, 5), 12, algo.rng, seen, algo.config)
    assert [b.tolist() for b in batch] == [b.tolist() for b in again]
    assert len(batch) == 12 and not {body_hash(b) for b in batch} & seen


def test_an_invalid_rounded_body_is_scored_minus_10_without_a_training(monkeypatch):
    ctx = SurrogateContext("up_stepper", 10**6)
    algo = BO("up_stepper", BO.Config.preset("smoke"), 0, ctx)
    algo.step()
    invalid = np.zeros((5, 5), dtype=np.int64)
    invalid[0, 0], invalid[4, 4] = 3, 1  # two pieces
    good = bo.random_valid_bodies((5, 5), 2, np.random.default_rng(9))

    def batch(post, shape, n, rng, seen, cfg):
        return [good[0], invalid, good[1]]

    monkeypatch.setattr(bo, "thompson_batch", batch)
    n_trained = len(ctx.bodies)
    rec = algo.step()
    trained = [b.tolist() for b in ctx.bodies[n_trained:]]
    assert trained == [good[0].tolist(), good[1].tolist()]  # ctx.train never saw the invalid body
    assert [b.tolist() for b in algo.bodies[-3:]] == [good[0].tolist(), invalid.tolist(), good[1].tolist()]
    assert algo.scores[-3:] == [match(good[0]), -10.0, match(good[1])]
    assert rec["invalid"] == 1 and rec["data"] == 15 and len(rec["scores"]) == 2
    state = algo.state_dict()
    assert state["scores"][13] == -10.0 and state["theta"] is not None


def test_bo_resumes_exactly_across_gp_refits():
    a1, a2 = resumes_exactly(BO, 2, 60, 2, 2)
    assert a1.theta == a2.theta and a1.state_dict()["theta"] is not None
