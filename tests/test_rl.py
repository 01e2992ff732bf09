"""PPO's pieces: GAE, time limits, normalisers, the policy interface, and learning at smoke scale."""

import numpy as np
import pytest
import torch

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
    assert adv[1, 0] == pytest.approx(1 + g * 10 - 3)   # bootstrapped from the final observation
    assert adv[1, 1] == pytest.approx(1 - 3)            # terminal: no future
    assert adv[0, 0] == pytest.approx((1 + g * 3 - 2) + g * lam * adv[1, 0])
    # the recursion stops at an episode end: what follows a done step does not leak into it
    r2 = np.array([[1.0], [100.0]])
    adv2, _ = compute_gae(r2, np.zeros((2, 1)), np.zeros((2, 1)), np.array([[True], [False]]),
                          np.zeros((2, 1), bool), g, lam)
    assert adv2[0, 0] == pytest.approx(1.0)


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
    assert rn.ret.tolist() == [1.0, 0.0]           # env 1's return restarts after its episode ended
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


@pytest.fixture(scope="module")
def smoke_result():
    return train_controller("walker", W5, controller_config("smoke"), seed=0)


def test_learning_at_smoke_scale(smoke_result):
    res = smoke_result
    first = res.curve[0]["eval_return"]
    assert res.fitness > 0.2                       # the constant-action baseline makes 0.005
    assert res.fitness > first + 0.1
    assert res.env_steps == 40 * 4 * 128
    assert all(rec["env_steps_per_s"] > 0 for rec in res.curve)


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
    with pytest.raises(ValueError, match="PPO has no setting 'lr_max'"):
        controller_config("smoke", lr_max=1)


def test_train_and_replay_from_the_cli(tmp_path):
    import json
    import subprocess
    import sys

    (tmp_path / "b.json").write_text(json.dumps(W5))
    cmd = [sys.executable, "-m", "cuco_bench"]
    out = subprocess.run(cmd + ["train", "--task", "walker", "--body", str(tmp_path / "b.json"), "--scale", "smoke",
                                "--set", "num_updates=2", "--set", "eval_interval=1", "--out", str(tmp_path / "c.pt")],
                         check=True, capture_output=True, text=True).stdout
    trained = json.loads(out.splitlines()[-1])
    assert trained["env_steps"] == 2 * 512
    out = subprocess.run(cmd + ["rollout", "--task", "walker", "--controller", str(tmp_path / "c.pt"), "--json",
                                "--gif", str(tmp_path / "c.gif")], check=True, capture_output=True, text=True).stdout
    replay = json.loads(out)
    assert replay["total_reward"] == pytest.approx(trained["fitness"], abs=1e-9)
    assert (tmp_path / "c.gif").exists()
    r = subprocess.run(cmd + ["train", "--task", "walker", "--body", str(tmp_path / "b.json"), "--set", "epochz=3"],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "PPO has no setting 'epochz'" in r.stderr
