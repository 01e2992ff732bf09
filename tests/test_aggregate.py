"""reports/aggregate.py computes rliable's numbers (checked against rliable 1.2.0's own on a fixed score
matrix: rliable itself cannot be installed beside pandas 3, see the module's docstring), and
reports/normalisation.py's fixed normalisation: 0 = random search at the scale, 1 = the paper's best."""

import json

import numpy as np
import pytest
from cuco_bench.reports import aggregate as agg
from cuco_bench.reports import normalisation as norm
from cuco_bench.reports.paper import TABLE1, UPPER_BOUND
from fake_runs import fake_run

# a fixed score matrix (runs x tasks) of two methods, and what rliable 1.2.0 (arch 7.2.0, numpy 2.4,
# scipy 1.17, pandas 2.3) computed on it: get_interval_estimates(aggregate_iqm, reps=50000),
# create_performance_profile(taus) (reps=2000), get_interval_estimates(probability_of_improvement, reps=2000)
X = np.array(
    [
        [0.12, 0.80, -0.05, 0.40],
        [0.33, 0.55, 0.10, 0.41],
        [0.90, 0.61, 0.02, 0.07],
        [0.25, 0.95, 0.30, 0.66],
        [0.47, 0.20, 0.00, 0.52],
    ]
)
Y = np.array(
    [
        [0.10, 0.70, 0.00, 0.35],
        [0.05, 0.62, -0.10, 0.20],
        [0.40, 0.30, 0.02, 0.15],
        [0.22, 0.41, 0.12, 0.50],
        [0.47, 0.20, 0.05, 0.28],
    ]
)
RLIABLE = {
    "iqm": {"x": [0.355, 0.238, 0.479], "y": [0.232, 0.161975, 0.322]},
    "profile": {
        "x": {"point": [0.9, 0.6, 0.35, 0.15], "lo": [0.8, 0.4, 0.2, 0.0], "hi": [1.0, 0.8, 0.5, 0.3]},
        "y": {"point": [0.9, 0.45, 0.1, 0.0], "lo": [0.8, 0.25, 0.0, 0.0], "hi": [1.0, 0.6, 0.2, 0.0]},
    },
    "poi": [0.66, 0.475, 0.835],
    "poi_yx": 0.34,
}
TAUS = [0.0, 0.25, 0.5, 0.75]


def per_task(m):
    return {t: m[:, t] for t in range(m.shape[1])}


def test_point_estimates_equal_rliables():
    for name, m in (("x", X), ("y", Y)):
        v, lo, hi = agg.iqm_ci(per_task(m), np.random.default_rng(0), reps=50000)
        ref = RLIABLE["iqm"][name]
        assert v == pytest.approx(ref[0], abs=1e-12)
        # the intervals come from another random stream: equal up to the bootstrap's own error
        assert (lo, hi) == pytest.approx(ref[1:], abs=0.01)
        prof, plo, phi = agg.performance_profile(per_task(m), np.random.default_rng(0), taus=TAUS)
        assert prof.tolist() == pytest.approx(RLIABLE["profile"][name]["point"], abs=1e-12)
        assert plo.tolist() == pytest.approx(RLIABLE["profile"][name]["lo"], abs=0.05 + 1e-9)
        assert phi.tolist() == pytest.approx(RLIABLE["profile"][name]["hi"], abs=0.05 + 1e-9)
    p, lo, hi = agg.probability_of_improvement(per_task(X), per_task(Y), np.random.default_rng(0))
    assert p == pytest.approx(RLIABLE["poi"][0], abs=1e-12)
    assert (lo, hi) == pytest.approx(RLIABLE["poi"][1:], abs=0.03)
    assert agg.probability_of_improvement(per_task(Y), per_task(X))[0] == pytest.approx(RLIABLE["poi_yx"], abs=1e-12)
    assert agg.probability_of_improvement(per_task(X), per_task(X))[0] == 0.5


def test_iqm_is_scipys_trimmed_mean_and_the_bootstrap_is_seeded():
    from scipy.stats import mannwhitneyu, trim_mean

    rng = np.random.default_rng(3)
    for n in (1, 3, 4, 5, 7, 10, 24):
        x = rng.normal(size=n)
        assert agg.iqm(x) == pytest.approx(trim_mean(x, 0.25))
    a, b = rng.normal(size=6), rng.normal(size=4)
    assert agg.improvement_matrix(a, b) == pytest.approx(mannwhitneyu(a, b, alternative="greater")[0] / 24)
    run = lambda: agg.iqm_ci(per_task(X), np.random.default_rng(7), reps=500)  # noqa: E731
    assert run() == run()


def test_the_paper_reference_is_table1s_best_or_the_bound_it_reaches():
    assert norm.paper_best("walker")[0] == UPPER_BOUND["walker"] and "upper bound" in norm.paper_best("walker")[1]
    assert norm.paper_best("pusher") == (11.74, "Table 1's best mean (CuCo 11.74)")
    assert norm.paper_best("climber")[0] == TABLE1["climber"]["cppn_neat"][0] < UPPER_BOUND["climber"]
    assert norm.paper_best("lifter")[0] == 0.10


def record_file(tmp_path, scale="smoke", means=None):
    means = means or {"walker": 0.5, "pusher": 0.25}
    path = tmp_path / "random_search.json"
    path.write_text(
        json.dumps(
            {"scales": {scale: {t: {"mean": m, "runs": {"0": m - 0.1, "1": m + 0.1}} for t, m in means.items()}}}
        )
    )
    return path


def test_references_normalise_random_search_to_0_and_the_paper_to_1(tmp_path):
    refs = norm.references("smoke", ["walker", "pusher"], record_file(tmp_path))
    assert refs["walker"].normalise([0.5, UPPER_BOUND["walker"]]).tolist() == pytest.approx([0.0, 1.0])
    assert refs["pusher"].normalise([11.74]).tolist() == pytest.approx([1.0])
    assert "mean of 2 run(s) (seeds 0,1)" in refs["walker"].zero_note
    table = "\n".join(norm.reference_table(refs))
    assert "0.5000" in table and "10.45" in table and "11.74" in table
    with pytest.raises(ValueError, match="no fixed normalisation at scale 'smoke' for jumper"):
        norm.references("smoke", ["walker", "jumper"], record_file(tmp_path))
    with pytest.raises(ValueError, match="no fixed normalisation at scale 'paper'"):
        norm.references("paper", ["walker"], record_file(tmp_path))


def test_the_recorded_small_references_cover_every_task():
    from cuco_bench.reports.paper import TASKS

    refs = norm.references("small", TASKS)
    assert all(r.one > r.zero for r in refs.values())


def test_record_takes_the_finished_random_search_runs_of_a_scale(tmp_path, capsys):
    for seed, score in enumerate([0.2, 0.4]):
        fake_run(tmp_path, "walker", "random-search", seed, score)
    fake_run(tmp_path, "walker", "random-search", 2)  # started, not finished: left out
    fake_run(tmp_path, "walker", "ga", 0, 5.0)  # another method: left out
    path = tmp_path / "rec.json"
    assert norm.record(tmp_path, "smoke", path) == {
        "walker": {"mean": pytest.approx(0.3), "runs": {"0": 0.2, "1": 0.4}}
    }
    assert norm.references("smoke", ["walker"], path)["walker"].zero == pytest.approx(0.3)
    other = tmp_path / "other"
    fake_run(other, "walker", "ga", 0, 5.0)
    with pytest.raises(ValueError, match="no finished random-search run"):
        norm.record(other, "smoke", path)
    with pytest.raises(ValueError, match="no runs under"):
        norm.record(other, "small", path)
