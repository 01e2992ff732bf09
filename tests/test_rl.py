"""PPO's pieces: GAE, time limits, normalisers, the policy interface, and learning at smoke scale."""

import math

import numpy as np
import pytest
import torch

from cuco_bench.rl import controller as controller_module
from cuco_bench.rl.controller import controller_config, evaluate, load_controller, save_controller, train_controller
from cuco_bench.rl.gae import compute_gae
from cuco_bench.rl.normalize import ObsNormalizer, RewardNormalizer, RunningMeanStd
from cuco_bench.rl.policy import MLPActorCritic

W5 = [[1, 1, 1, 1, 1], [3, 3, 2, 3, 3], [3, 3, 2, 3, 3], [4, 4, 0, 4, 4], [4, 4, 0, 4, 4]]


def test_gae_hand_computed():
    g, lam = 0.9, 0.5
    r = np.array([[1.0], [2.0], [3.0]])
    v = np.array([[0.5], [1.0], [1.5]])
    nv = np.array([[1.0], [1.5], [2.0]])  # V(s1), V(s2), V(s3): no episode ends
    no = np.zeros((3, 1), dtype=bool)
    adv, ret = compute_gae(r, v, nv, no, no, g, lam)
    d2 = 3 + g * 2.0 - 1.5
    d1 = 2 + g * 1.5 - 1.0
    d0 = 1 + g * 1.0 - 0.5
    a2, a1 = d2, d1 + g * lam * d2
    a0 = d0 + g * lam * a1
    assert adv[:, 0] == pytest.approx([a0, a1, a2])
    assert ret[:, 0] == pytest.approx([a0 + 0.5, a1 + 1.0, a2 + 1.5])


def test_truncation_bootstraps_termination_does_not():
    g, lam = 0.99, 0.95
    r = np.array([[1.0, 1.0], [1.0, 1.0]])
    v = np.array([[2.0, 2.0], [3.0, 3.0]])
    nv = np.array([[3.0, 3.0], [10.0, 10.0]])  # env 0 is cut at t = 1 with V(final) = 10
    term = np.array([[False, False], [False, True]])
    trunc = np.array([[False, False], [True, False]])
    adv, _ = compute_gae(r, v, nv, term, trunc, g, lam)
    assert adv[1, 0] == pytest.approx(1 + g * 10 - 3)  # bootstrapped from the final observation
    assert adv[1, 1] == pytest.approx(1 - 3)  # terminal: no future
    assert adv[0, 0] == pytest.approx((1 + g * 3 - 2) + g * lam * adv[1, 0])
    # the recursion stops at an episode end: what follows a done step does not leak into it
    r2 = np.array([[1.0], [100.0]])
    adv2, _ = compute_gae(
        r2, np.zeros((2, 1)), np.zeros((2, 1)), np.array([[True], [False]]), np.zeros((2, 1), bool), g, lam
    )
    assert adv2[0, 0] == pytest.approx(1.0)


def test_a_cut_is_a_termination_for_evogyms_ppo_and_a_zero_advantage_for_cucos():
    """The official behaviours at a time-limit cut (env 0 cut at t = 1, V(final obs) = 10; env 1 ends
    at t = 1): EvoGym 1.0's PPO (``terminal``) values the cut as a termination, CuCo's buffer
    (``zero``) gives the cut step advantage 0 and return V(s_t); only ``bootstrap`` reads V(final)."""
    g, lam = 0.99, 0.95
    r = np.array([[1.0, 1.0], [1.0, 1.0]])
    v = np.array([[2.0, 2.0], [3.0, 3.0]])
    nv = np.array([[3.0, 3.0], [10.0, 10.0]])
    term = np.array([[False, False], [False, True]])
    trunc = np.array([[False, False], [True, False]])
    out = {m: compute_gae(r, v, nv, term, trunc, g, lam, time_limit=m) for m in ("bootstrap", "zero", "terminal")}
    assert out["terminal"][0][1, 0] == pytest.approx(1 - 3)
    assert out["zero"][0][1, 0] == 0.0 and out["zero"][1][1, 0] == pytest.approx(3.0)
    assert out["bootstrap"][0][1, 0] == pytest.approx(1 + g * 10 - 3)
    for m, (adv, _) in out.items():  # a true termination and the step before the cut: the same in all
        assert adv[1, 1] == pytest.approx(1 - 3), m
        assert adv[0, 0] == pytest.approx((1 + g * 3 - 2) + g * lam * adv[1, 0]), m
    with pytest.raises(ValueError, match="time_limit 'x' is not valid; valid: bootstrap, zero, terminal"):
        compute_gae(r, v, nv, term, trunc, g, lam, time_limit="x")


def test_the_official_time_limits_are_the_defaults_and_corrected_bootstraps():
    from cuco_bench.registry import resolve_algorithm

    assert controller_config("paper").time_limit == "terminal"  # EvoGym's PPO: cut = termination
    assert resolve_algorithm("ga").Config.preset("paper").ppo().time_limit == "terminal"
    assert resolve_algorithm("ga+corrected").Config.preset("small").ppo().time_limit == "bootstrap"
    assert resolve_algorithm("cuco").Config.preset("paper").ppo().time_limit == "zero"
    assert resolve_algorithm("cuco-nat+corrected").Config.preset("paper").ppo().time_limit == "bootstrap"


def test_running_mean_std_matches_numpy():
    rng = np.random.default_rng(0)
    data = rng.normal(3.0, 2.0, size=(1000, 4))
    rms = RunningMeanStd((4,), epsilon=0.0 + 1e-12)
    for chunk in np.array_split(data, 37):
        rms.update(chunk)
    assert rms.mean == pytest.approx(data.mean(0), abs=1e-9)
    assert rms.var == pytest.approx(data.var(0), abs=1e-9)


def test_obs_normalizer_clips_and_freezes():
    norm = ObsNormalizer((2,), clip=5.0)
    x = np.array([[0.0, 10.0], [2.0, 10.0], [4.0, 10.0]])
    out = norm(x, update=True)
    assert out.dtype == np.float32 and np.allclose(out[:, 0], (x[:, 0] - 2) / np.sqrt(8 / 3), atol=1e-3)
    mean = norm.rms.mean.copy()
    norm(np.full((5, 2), 1e6), update=False)
    assert np.array_equal(norm.rms.mean, mean)
    assert np.all(norm(np.full((1, 2), 1e6)) == 5.0)


def test_reward_normalizer_scales_by_return_std_and_resets():
    rn = RewardNormalizer(2, gamma=0.5, clip=10.0)
    out = rn(np.array([1.0, 2.0]), np.array([False, True]))
    assert rn.ret.tolist() == [1.0, 0.0]  # env 1's return restarts after its episode ended
    assert out == pytest.approx(np.array([1.0, 2.0]) / np.sqrt(rn.rms.var + 1e-8))


def test_policy_interface_and_fast_path_agree():
    torch.manual_seed(0)
    p = MLPActorCritic(6, 3)
    obs = np.random.default_rng(0).normal(size=(5, 6)).astype(np.float32)
    a, logp, v = p.act_np(obs)
    lp2, ent, v2 = p.evaluate(torch.as_tensor(obs), torch.as_tensor(a, dtype=torch.float32))
    assert np.allclose(logp, lp2.detach().numpy(), atol=1e-4) and np.allclose(v, v2.detach().numpy(), atol=1e-5)
    mean, _, _ = p.act(torch.as_tensor(obs), deterministic=True)
    assert torch.allclose(mean, p.actor(torch.as_tensor(obs)))
    with torch.no_grad():
        p.log_std += 1.0  # an optimiser step changes the parameters: the fast path sees it
    _, logp3, _ = p.act_np(obs)
    assert not np.allclose(logp3, logp)


def test_policy_initialisation_is_evogyms():
    # EvoGym's a2c_ppo_acktr: orthogonal weights and zero biases; gain sqrt(2) for the hidden layers and
    # the critic's output (MLPBase), gain 1 for the actor's output (DiagGaussian.fc_mean); log-std 0
    torch.manual_seed(0)
    p = MLPActorCritic(10, 4)
    gram = lambda w: w @ w.T if w.shape[0] <= w.shape[1] else w.T @ w  # noqa: E731
    for net in (p.actor, p.critic):
        for layer in (net[0], net[2]):
            assert torch.allclose(gram(layer.weight), 2 * torch.eye(min(layer.weight.shape)), atol=1e-5)
    assert torch.allclose(gram(p.actor[4].weight), torch.eye(4), atol=1e-5)
    assert p.critic[4].weight.norm().item() == pytest.approx(math.sqrt(2), abs=1e-5)
    assert all(float(m.bias.detach().abs().max()) == 0.0 for net in (p.actor, p.critic) for m in net[::2])
    assert float(p.log_std.detach().abs().max()) == 0.0
    # the numpy fast path samples around the same mean
    obs = np.random.default_rng(1).normal(size=(3, 10)).astype(np.float32)
    with torch.no_grad():
        p.log_std -= 30.0
    a, _, v = p.act_np(obs)
    mean, _, v2 = p.act(torch.as_tensor(obs), deterministic=True)
    assert np.allclose(a, mean.detach().numpy(), atol=1e-5) and np.allclose(v, v2.detach().numpy(), atol=1e-5)


class _ScriptedPPO:
    """Stands in for PPO in train_controller: no physics; training episodes end when the script says."""

    episodes_at: dict = {}

    def __init__(self, env, policy, cfg, seed=0, device="cpu"):
        from cuco_bench.rl.ppo import Timings

        self.obs_norm, self.finished, self.n, self.timings = None, [], 0, Timings()

    def iteration(self):
        self.n += 1
        self.finished += [(1.0, 500)] * self.episodes_at.get(self.n, 0)
        _ScriptedPPO.current = self.n
        return {"update": self.n, "lr": 0.0}


@pytest.mark.parametrize(
    "scale, updates, interval, episodes_at, expected",
    [
        # paper: EvoGym's rule exactly: after update j (0-indexed) when j % interval == 0 and >= 2 episodes ended
        ("paper", 12, 5, {3: 1, 6: 1}, [6, 11]),
        ("paper", 12, 5, {4: 1, 8: 1}, [11]),  # one episode at j = 5 is not enough
        ("paper", 11, 5, {1: 2}, [1, 6, 11]),  # the rule itself picks the first and the last update
        ("paper", 3, 5, {}, [3]),  # the rule gives none: the last update, so a fitness exists
        # the smaller scales: the same rule, and always after the last update
        ("smoke", 12, 5, {1: 2}, [1, 6, 11, 12]),
        ("small", 10, 6, {}, [10]),
    ],
)
def test_evaluation_schedule(monkeypatch, scale, updates, interval, episodes_at, expected):
    monkeypatch.setattr(controller_module, "PPO", _ScriptedPPO)
    monkeypatch.setattr(_ScriptedPPO, "episodes_at", episodes_at)
    scores = {6: 3.0, 11: 5.0, 1: 1.0}
    monkeypatch.setattr(
        controller_module,
        "evaluate",
        lambda task, body, policy, norm, episodes=1: (scores.get(_ScriptedPPO.current, 0.5), 7),
    )
    res = train_controller("walker", W5, controller_config(scale, num_updates=updates, eval_interval=interval))
    assert [r["update"] for r in res.curve] == expected
    assert res.fitness == max(r["eval_return"] for r in res.curve) and res.eval_steps == 7 * len(expected)
    assert res.best_update == max(res.curve, key=lambda r: r["eval_return"])["update"]


def test_result_is_plain_data_and_round_trips(tmp_path):
    from cuco_bench.rl.controller import ControllerResult
    from cuco_bench.store import check_plain

    p = MLPActorCritic(74, 8)
    norm = ObsNormalizer((74,))
    norm(np.random.default_rng(0).normal(size=(5, 74)), update=True)
    res = ControllerResult(
        task="Walker-v0",
        body=W5,
        fitness=1.5,
        best_update=3,
        policy_spec=p.spec(),
        state_dict=p.state_dict(),
        obs_norm=controller_module.plain_data(norm.state_dict()),
        env_steps=10,
        eval_steps=5,
        curve=[{"update": np.int64(3), "eval_return": np.float64(1.5)}],
        config=controller_config("smoke").to_dict(),
    )
    d = res.to_dict()
    check_plain(d)
    back = ControllerResult.from_dict(d)
    assert back.fitness == 1.5 and back.curve == [{"update": 3, "eval_return": 1.5}]
    path = save_controller(res, tmp_path / "c.pt")
    data = torch.load(path, weights_only=True)
    assert data["format"] == "cuco-bench-controller/1" and data["obs_norm"]["mean"] == norm.rms.mean.tolist()
    policy, norm2, _ = load_controller(path)
    assert np.array_equal(norm2.rms.var, norm.rms.var)
    assert all(torch.equal(policy.state_dict()[k], v) for k, v in p.state_dict().items())


@pytest.fixture(scope="module")
def smoke_result():
    return train_controller("walker", W5, controller_config("smoke", num_updates=40), seed=0)


@pytest.mark.learning
def test_learning_at_smoke_scale(smoke_result):
    """PPO on Walker's W5 (smoke, 40 updates of 512 steps, ~12 s a seed): the training return (the mean
    of the last 10 training episodes, at each of the 8 evaluations) rises from the first two
    evaluations to the last two by more than 0.35 in the mean over seeds 0-2. The training return
    averages the stochastic policy's episodes; the best deterministic evaluation (the fitness) is
    one chaotic episode a time and differs most between CPUs. Measured (AMD EPYC Zen 5, numba
    znver5, torch AVX-512), one seed's rise: seeds 0-9 0.68, 0.48, 0.93, 0.77, 1.19, 0.43, 1.20,
    0.94, 0.52, 1.29 (every 3-seed mean >= 0.48); with lr = 0, no learning (the policy still changes
    as the observation normaliser does), seeds 0-4 0.21, 0.18, -0.15, 0.10, 0.34 (every 3-seed mean
    <= 0.25), which fails. (The fitness, for comparison: 0.34-3.00 over seeds 0-9, 0.42 with lr = 0.)"""
    results = [smoke_result] + [
        train_controller("walker", W5, controller_config("smoke", num_updates=40), seed=s) for s in (1, 2)
    ]
    rises = []
    for res in results:
        train = [rec["train_return"] for rec in res.curve]
        assert len(train) == 8 and np.isfinite(train).all(), train
        rises.append(np.mean(train[-2:]) - np.mean(train[:2]))
    assert np.mean(rises) > 0.35, rises
    assert smoke_result.env_steps == 40 * 4 * 128
    assert all(rec["env_steps_per_s"] > 0 for rec in smoke_result.curve)


def test_same_seed_same_result(smoke_result):
    cfg = controller_config("smoke", num_updates=6, eval_interval=3)
    a = train_controller("walker", W5, cfg, seed=3)
    b = train_controller("walker", W5, cfg, seed=3)
    assert [r["eval_return"] for r in a.curve] == [r["eval_return"] for r in b.curve]
    assert all(torch.equal(a.state_dict[k], b.state_dict[k]) for k in a.state_dict)


def test_save_load_and_replay(smoke_result, tmp_path):
    path = save_controller(smoke_result, tmp_path / "c.pt")
    policy, norm, data = load_controller(path)
    score, steps = evaluate("walker", data["body"], policy, norm)
    assert score == pytest.approx(smoke_result.fitness, abs=1e-9) and steps == 500
    (tmp_path / "junk.pt").write_bytes(b"not a controller")
    with pytest.raises(ValueError, match="could not be read"):
        load_controller(tmp_path / "junk.pt")


def test_config_errors():
    with pytest.raises(ValueError, match="unknown scale 'huge'; valid scales: smoke, small, medium, paper"):
        controller_config("huge")
    with pytest.raises(ValueError, match="ControllerConfig has no setting 'lr_max'; valid settings: "):
        controller_config("smoke", lr_max=1)


def test_train_and_replay_from_the_cli(tmp_path):
    import json
    import subprocess
    import sys

    (tmp_path / "b.json").write_text(json.dumps(W5))
    cmd = [sys.executable, "-m", "cuco_bench"]
    out = subprocess.run(
        cmd
        + [
            "train",
            "--task",
            "walker",
            "--body",
            str(tmp_path / "b.json"),
            "--scale",
            "smoke",
            "--set",
            "num_updates=2",
            "--set",
            "eval_interval=1",
            "--out",
            str(tmp_path / "c.pt"),
        ],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    trained = json.loads(out.splitlines()[-1])
    assert trained["env_steps"] == 2 * 512
    out = subprocess.run(
        cmd
        + [
            "rollout",
            "--task",
            "walker",
            "--controller",
            str(tmp_path / "c.pt"),
            "--json",
            "--gif",
            str(tmp_path / "c.gif"),
        ],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    replay = json.loads(out)
    assert replay["total_reward"] == pytest.approx(trained["fitness"], abs=1e-9)
    assert (tmp_path / "c.gif").exists()
    r = subprocess.run(
        cmd + ["train", "--task", "walker", "--body", str(tmp_path / "b.json"), "--set", "epochz=3"],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 2 and "ControllerConfig has no setting 'epochz'" in r.stderr


def test_paper_scale_trains_a_robot_as_evogyms_loop_does():
    """EvoGym's examples/ppo/run.py runs updates j = 0..1000 (its termination test, j >= 1000, comes after
    the update and the evaluation of j), so the last update is evaluated: 1001 updates, evaluations after
    updates 1, 51, ..., 1001 (given two finished training episodes)."""
    from cuco_bench.rl.controller import evaluation_due

    cfg = controller_config("paper")
    assert cfg.num_updates == 1001 and not cfg.final_eval
    due = [j for j in range(cfg.num_updates) if evaluation_due(j, 10, cfg, 1)]
    assert due == list(range(0, 1001, 50)) and due[-1] == cfg.num_updates - 1
