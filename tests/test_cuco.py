"""CuCo: the design MDP, the networks, the curriculum and the variants."""

import dataclasses

import numpy as np
import pytest
import torch
from cuco_bench.algorithms.cuco import VARIANTS, CuCo, CuCoConfig, CuCoNCU
from cuco_bench.algorithms.cuco.design_env import DesignControlEnv, centre, nca_update, neighbourhoods, seed_design
from cuco_bench.algorithms.cuco.policy import CuCoPolicy, TokenNet
from cuco_bench.tasks.walker import Walker

from cuco_bench.algorithm import Context
from cuco_bench.registry import resolve_algorithm, resolve_task


def test_nca_updates_only_where_the_neighbourhood_is_alive():
    g = seed_design(5)[None]
    assert g[0, 2, 2] == 1 and g.sum() == 1
    new = nca_update(g, np.full((1, 25), 3))
    expect = np.zeros((5, 5), int)
    expect[1:4, 1:4] = 3
    assert np.array_equal(new[0], expect)
    # a neighbourhood is read row-major with the cell in the middle, from a grid padded with empties
    nb = neighbourhoods(np.array([[[1, 2], [3, 4]]]))
    assert nb[0, 0].tolist() == [0, 0, 0, 0, 1, 2, 0, 3, 4]
    assert nb[0, 3].tolist() == [1, 2, 0, 3, 4, 0, 0, 0, 0]


def test_invalid_design_ends_the_episode_with_zero_reward():
    env = DesignControlEnv("walker", 2, 3)
    obs, _ = env.reset()
    assert obs["phase"].ravel().tolist() == [1.0, 1.0]
    acts = np.zeros((2, 9))
    acts[0, :] = 1  # all rigid: no actuator, invalid
    acts[1, :] = 3  # all horizontal actuators: valid
    obs, r, term, trunc, info = env.step(acts)
    assert term.tolist() == [True, False] and r.tolist() == [0.0, 0.0]
    assert info["_final_obs"].tolist() == [True, False]
    assert np.array_equal(env.grids[0], seed_design(3))  # env 0 starts over from the seed
    for _ in range(9):  # env 1 completes its design and control begins
        obs, r, term, trunc, info = env.step(np.full((2, 9), 3.0))
    assert obs["phase"][1, 0] == 0.0 and (env.batch.bodies[1] == 3).all()
    assert obs["act_mask"][1].sum() == 9 and env.t[1] == 10


def test_the_env_counts_the_built_designs_with_an_empty_cell():
    """designs_with_empty: the bodies for which the official token order and action map differ from
    ours (progress column empty_cell_designs); a checkpoint from before the counter loads as 0."""
    env = DesignControlEnv("walker", 2, 3)
    env.reset()
    acts = np.full((2, 9), 3.0)
    acts[1, 0] = 0.0  # env 1 leaves its corner empty
    for _ in range(10):
        env.step(acts)
    assert env.designs_done == 2 and env.designs_with_empty == 1
    assert (env.batch.bodies[1] == 0).sum() == 1 and (env.batch.bodies[0] == 3).all()
    old = env.state_dict()
    del old["designs_with_empty"]
    again = DesignControlEnv("walker", 2, 3)
    again.load_state_dict(old)
    assert again.designs_with_empty == 0 and again.designs_done == 2


def test_inheritance_centres_the_design():
    d = np.array([[3, 3], [4, 0]])
    g = centre(d, 5)
    assert g[1:3, 1:3].tolist() == d.tolist() and g.sum() == d.sum()
    assert centre(np.full((3, 3), 2), 7)[2:5, 2:5].tolist() == np.full((3, 3), 2).tolist()


def tokens_for(cells, G=9, seed=0):
    rng = np.random.default_rng(seed)
    tok = torch.zeros(1, G, 9)
    mask = torch.ones(1, G, dtype=torch.bool)
    for c in cells:
        tok[0, c] = torch.as_tensor(rng.normal(size=9), dtype=torch.float32)
        mask[0, c] = False
    return tok, mask


def test_encoder_is_permutation_equivariant_without_position_embedding():
    torch.manual_seed(0)
    net = TokenNet(9, 2)
    with torch.no_grad():
        net.pos.zero_()
    tok, mask = tokens_for([0, 3, 4, 8])
    task = torch.randn(1, 2)
    perm = torch.randperm(9)
    out = net(tok, task, mask)
    out_p = net(tok[:, perm], task, mask[:, perm])
    assert torch.allclose(out[:, perm], out_p, atol=1e-6)


def test_position_embedding_is_indexed_by_cell():
    torch.manual_seed(0)
    net = TokenNet(9, 2)
    task = torch.zeros(1, 2)
    a_tok, a_mask = tokens_for([4])
    b_tok, b_mask = torch.zeros_like(a_tok), torch.ones_like(a_mask)
    b_tok[0, 7], b_mask[0, 7] = a_tok[0, 4], False  # the same voxel, alone, in another cell
    assert not torch.allclose(net(a_tok, task, a_mask)[0, 4], net(b_tok, task, b_mask)[0, 7])
    with torch.no_grad():
        net.pos.zero_()
    assert torch.allclose(net(a_tok, task, a_mask)[0, 4], net(b_tok, task, b_mask)[0, 7], atol=1e-6)


@pytest.mark.parametrize("attention", [True, False])
def test_masked_cells_do_not_influence_outputs(attention):
    torch.manual_seed(1)
    net = TokenNet(9, 3, attention=attention)
    tok, mask = tokens_for([1, 2, 5])
    task = torch.randn(1, 3)
    out = net(tok, task, mask)
    junk = tok.clone()
    junk[0, mask[0]] = torch.randn(int(mask.sum()), 9) * 10
    out2 = net(junk, task, mask)
    assert torch.allclose(out[0, ~mask[0]], out2[0, ~mask[0]], atol=1e-5)


def test_policy_interface_on_a_mixed_batch():
    env = DesignControlEnv("walker", 3, 3)
    obs, _ = env.reset()
    for _ in range(10):
        obs, *_ = env.step(np.full((3, 9), 3.0))
    env.t[0] = 0  # make env 0 look like a design step again
    obs = env._observations()
    policy = CuCoPolicy(3, obs["task"].shape[1])
    t = {k: torch.as_tensor(v) for k, v in obs.items()}
    a, logp, v = policy.act(t)
    assert a.shape == (3, 9) and a[0].eq(a[0].round()).all()  # design actions are cell types
    lp2, ent, v2 = policy.evaluate(t, a)
    assert torch.allclose(logp, lp2, atol=1e-4) and torch.allclose(v, v2, atol=1e-5)
    assert torch.allclose(policy.value(t), v, atol=1e-5)


def test_every_variant_switches_exactly_its_setting():
    base = dataclasses.asdict(CuCoConfig.preset("small"))
    for name, switches in VARIANTS.items():
        cfg = dataclasses.asdict(resolve_algorithm(name).Config.preset("small"))
        diff = {k: v for k, v in cfg.items() if base[k] != v}
        assert diff == switches, name


def test_curriculum_inherits_and_ncu_stays():
    cfg = dataclasses.replace(
        CuCoConfig.preset("smoke"), num_steps=64, eval_interval=1, stage_sizes="3,5", epochs=1, minibatches=2
    )
    ctx = Context("walker", 4 * 64 * 4, "smoke")
    algo = CuCo("walker", cfg, 0, ctx)
    nca0 = algo.policy.nca.net[0].weight.detach().clone()
    first = algo.policy
    recs = [algo.step() for _ in range(2)]
    assert algo.stages == [3, 5] and algo.stage == 1 and algo.env.size == 5 and algo.policy is not first
    trained = first.nca.net[0].weight
    assert not torch.equal(nca0, trained)  # stage 1 trained the NCA ...
    assert torch.equal(algo.policy.nca.net[0].weight, trained)  # ... and stage 2 inherits it
    assert torch.equal(algo.policy.actor.decoder[0].weight, first.actor.decoder[0].weight)
    assert algo.policy.actor.pos.shape == (25, 64)  # a fresh, larger position embedding
    if algo.last_design is not None:
        assert np.array_equal(algo.seed_grid, centre(algo.last_design, 5))
    assert [r["size"] for r in recs] == [3, 3]
    ncu = resolve_algorithm("cuco-ncu")(
        "walker",
        dataclasses.replace(resolve_algorithm("cuco-ncu").Config.preset("smoke"), stage_sizes="3,5"),
        0,
        Context("walker", 10, "smoke"),
    )
    assert ncu.stages == [5]


def test_cppn_variant_draws_the_whole_body_in_one_step():
    cls = resolve_algorithm("cuco-cppn")
    cfg = dataclasses.replace(cls.Config.preset("smoke"), num_steps=32, stage_sizes="3,5", epochs=1, minibatches=1)
    algo = cls("walker", cfg, 0, Context("walker", 4 * 32 * 2, "smoke"))
    assert algo.env.rule == "direct" and algo.env.design_steps == 1
    from cuco_bench.algorithms.cuco.policy import CPPNDesign

    assert isinstance(algo.policy.nca, CPPNDesign)
    first = algo.policy
    algo.step()  # one iteration per stage here: stage 2 starts right after it
    assert algo.stage == 1 and np.array_equal(algo.seed_grid, seed_design(5))  # no morphology inherited
    assert torch.equal(algo.policy.actor.decoder[0].weight, first.actor.decoder[0].weight)  # actor inherited
    assert algo.policy.nca.coords.shape == (25, 3)  # a new CPPN


def _weights_only_round_trip(obj):
    import io

    buf = io.BytesIO()
    torch.save(obj, buf)
    buf.seek(0)
    return torch.load(buf, weights_only=True)


def test_cuco_state_round_trip_continues_exactly():
    """Through torch.save / torch.load(weights_only=True), mid-episode: the next iteration is the same."""
    cfg = dataclasses.replace(CuCoConfig.preset("smoke"), num_steps=32, stage_sizes="3", epochs=1, minibatches=1)
    a = CuCo("walker", cfg, 0, Context("walker", 10**6, "smoke"))
    a.step()
    state = _weights_only_round_trip(a.state_dict())
    b = CuCo("walker", cfg, 5, Context("walker", 10**6, "smoke"))
    b.load_state_dict(state)
    assert b.iteration == 1 and b.ppo.update_idx == a.ppo.update_idx
    for k, v in a.policy.state_dict().items():
        assert torch.equal(v, b.policy.state_dict()[k])
    assert np.array_equal(a.norm.tok.mean, b.norm.tok.mean)
    assert np.array_equal(a.env.t, b.env.t) and np.array_equal(a.env.batch.sim.pos, b.env.batch.sim.pos)
    rng = torch.get_rng_state()  # the two runs share torch's global generator in this process
    ra = a.step()
    torch.set_rng_state(rng)
    rb = b.step()
    keep = lambda r: repr({k: v for k, v in r.items() if k not in ("rollout_s", "update_s")})  # noqa: E731
    assert keep(ra) == keep(rb)
    for k, v in a.policy.state_dict().items():
        assert torch.equal(v, b.policy.state_dict()[k])


def test_each_task_draws_its_own_initial_networks():
    """Every generator derives from (task, algorithm, seed): seed 0 on Walker and on Pusher (and CuCo
    and CuCo-NCU on one task) start from different NCAs."""
    cfg = dataclasses.replace(CuCoConfig.preset("smoke"), num_steps=32, stage_sizes="3")
    nca = lambda algo, task: algo(task, cfg, 0, Context(task, 10**6, "smoke")).policy.nca.net[0].weight  # noqa: E731
    w = nca(CuCo, "walker")
    assert not torch.equal(w, nca(CuCo, "pusher"))
    assert not torch.equal(w, nca(resolve_algorithm("cuco-ncu"), "walker"))
    assert torch.equal(w, nca(CuCo, "walker"))  # and the same run draws the same


def test_the_nca_reads_raw_type_ids_and_its_critic_a_third_of_them():
    env = DesignControlEnv("walker", 1, 3, seed_grid=np.array([[0, 4, 0], [3, 1, 2], [0, 0, 0]]))
    obs, _ = env.reset()
    assert obs["design"][0, 4].tolist() == [0, 4, 0, 3, 1, 2, 0, 0, 0]  # the centre cell's neighbourhood
    policy = CuCoPolicy(3, obs["task"].shape[1])
    seen = {}
    real = policy.critic.forward

    def spy(tokens, task, mask=None):
        seen["x"] = tokens
        return real(tokens, task, mask)

    policy.critic.forward = spy
    policy.act({k: torch.as_tensor(v) for k, v in obs.items()})
    assert torch.allclose(seen["x"][0, 4], torch.tensor([0, 4, 0, 3, 1, 2, 0, 0, 0]) / 3.0)


def test_networks_are_initialised_and_activated_as_the_official_ones():
    torch.manual_seed(0)
    p = CuCoPolicy(7, 8, task_mlp=True, learn_std=True, init_std=1.0)
    for net in (p.actor, p.critic):
        assert 0.9 < net.pos.std().item() < 1.1  # N(0, 1)
        assert net.embed.weight.abs().max() <= 0.1
        last = net.decoder[-1]
        assert last.weight.abs().max() <= 0.1 and torch.count_nonzero(last.bias) == 0
        assert isinstance(net.task_mlp[-1], torch.nn.ReLU)  # the task-obs MLP ends in a ReLU
    assert isinstance(p.actor.decoder[1], torch.nn.Tanh) and isinstance(p.critic.decoder[1], torch.nn.ReLU)
    assert p.log_std.shape == (49,) and torch.all(p.log_std == 0)  # Jumper: one learnable std per token


def _small_cuco(task="walker", stage_sizes="3,5"):
    cfg = dataclasses.replace(
        CuCoConfig.preset("smoke"), num_steps=32, stage_sizes=stage_sizes, epochs=1, minibatches=1
    )
    return CuCo(task, cfg, 0, Context(task, 10**6, "smoke"))


def _force_design(algo, material):
    """Make the NCA's argmax ``material`` everywhere (rigid: every design fails, no actuator)."""
    with torch.no_grad():
        last = algo.policy.nca.net[-1]
        last.weight.zero_()
        last.bias.fill_(-10.0)
        last.bias[material] = 10.0


def test_a_failed_evaluation_scores_zero_and_the_next_stage_starts_from_the_plain_seed():
    algo = _small_cuco()
    _force_design(algo, 3)  # all horizontal actuators: a valid design
    score, design = algo._evaluate()
    assert design is not None
    _force_design(algo, 1)  # all rigid: fails
    algo.iters_per_stage = 1
    rec = algo.step()  # the stage's final evaluation fails ...
    assert rec["eval_score"] == 0.0 and rec["design"] is None
    assert algo.stage == 1 and np.array_equal(algo.seed_grid, seed_design(5))  # ... so: the plain seed


def test_final_performance_is_the_final_evaluation_and_its_test_counts_the_design_steps():
    from cuco_bench.envs import play_episode

    algo = _small_cuco(stage_sizes="3")
    _force_design(algo, 3)
    algo.iters_per_stage = 1
    rec = algo.step()
    body, controller = algo.best()
    assert np.array_equal(body, np.array(rec["design"]))
    assert controller.max_steps == Walker.max_steps - algo.config.design_steps
    total, steps = play_episode("walker", body, controller)
    assert steps == Walker.max_steps - algo.config.design_steps and abs(total - rec["eval_score"]) < 1e-9
    assert algo.summary()["final_eval_score"] == rec["eval_score"]
    _force_design(algo, 1)  # the next final evaluation fails: the run scores 0
    algo.step()
    assert algo.best() == (None, None) and algo.summary()["final_eval_score"] == 0.0
    assert algo.summary()["best_eval_score"] == max(rec["eval_score"], 0.0)


def _smoke_run(task, iterations, seed=0, body=None, **switches):
    """``iterations`` smoke iterations of CuCo (with ``switches``) on the task's 3x3 stage, one thread
    (as in a runner's worker). ``body``: a material the NCA draws everywhere, whatever it sees
    (:func:`_force_design`), so that the run learns control of one fixed body."""
    import numba

    threads = torch.get_num_threads(), numba.get_num_threads()
    torch.set_num_threads(1)
    numba.set_num_threads(1)
    try:
        cfg = dataclasses.replace(CuCoConfig.preset("smoke"), stage_sizes="3", **switches)
        algo = CuCo(task, cfg, seed, Context(task, 10**9, "smoke"))
        if body is not None:
            _force_design(algo, body)
        return [algo.step() for _ in range(iterations)]
    finally:
        torch.set_num_threads(threads[0])
        numba.set_num_threads(threads[1])


class AliveWalker(Walker):
    """Walker with 0.01 a step for a built body: a valid design always pays more than a failed one
    (0), so that how fast the design policy learns to build valid bodies does not hang on whether a
    gait has been found yet."""

    world = "AliveWalker-v0"

    @classmethod
    def world_map(cls):
        return Walker.world_map()

    @classmethod
    def reward(cls, prev, cur, options):
        r, done = Walker.reward(prev, cur, options)
        return r + 0.01, done


@pytest.mark.slow
@pytest.mark.learning
def test_smoke_run_learns_control_of_a_fixed_body():
    """CuCo's control learning on one valid body (Walker's 3x3 stage, the NCA forced to draw horizontal
    actuators everywhere; smoke preset, 40 iterations, ~45 s a seed): the training score (the mean
    return of the last 20 training episodes) rises from its first ten iterations to its last ten, by
    more than 0.02 in the mean over seeds 0-2. The training score averages ~400 episodes where one
    deterministic evaluation is one chaotic 500-step episode, so its trend is what holds on every
    CPU. Measured, one seed's rise (AMD EPYC Zen 5, numba znver5, torch AVX-512): seeds 0-7 0.083,
    0.098, 0.050, 0.047, 0.039, 0.088, 0.030, 0.099 (every 3-seed mean >= 0.039); with lr = 0 (no
    learning; seeds 0-4) -0.003, 0.002, -0.002, 0.004, 0.001, which fails."""
    rises = []
    for seed in range(3):
        train = np.array([r["train_score"] for r in _smoke_run("walker", 40, seed=seed, body=3)])
        assert np.isfinite(train[5:]).all(), train
        rises.append(np.nanmean(train[-10:]) - np.nanmean(train[:10]))
    assert np.mean(rises) > 0.02, rises


@pytest.mark.slow
@pytest.mark.learning
def test_smoke_run_learns_to_design_valid_bodies():
    """CuCo's design learning where a valid body always pays (:class:`AliveWalker`, 3x3 stage, smoke
    preset, 30 iterations, ~35 s): the share of valid designs over the last ten iterations exceeds
    0.6 and its first ten iterations' share by 0.3. Measured (AMD EPYC Zen 5, numba znver5, torch
    AVX-512), first ten -> last ten: seeds 0-4 0.41 -> 0.86, 0.23 -> 0.83, 0.29 -> 0.82, 0.38 -> 0.88,
    0.37 -> 0.85; with lr = 0 (no learning) seed 0 0.20 -> 0.18, which fails. The deterministic design
    (the NCA's argmax, evaluated every 4 iterations) was valid at iteration 28 in 4 of the 5 seeds, so
    the test does not ask it: the sampled designs' share is the statistic. On Walker itself, where a
    valid body's return is ~0 until a gait is found, the 60-iteration rise ranged from -0.01 to 0.47
    over seeds 0-4 (valid final design in 3 of 5), too seed-dependent for a verdict."""
    recs = _smoke_run(AliveWalker, 30, seed=0)
    success = np.array([r["design_success"] for r in recs], dtype=float)
    early, late = np.nanmean(success[:10]), np.nanmean(success[-10:])
    assert late > 0.6 and late > early + 0.3, (early, late)


def test_tokens_are_normalised_per_cell_and_feature_as_the_official_flat_vector():
    """The official VecNormalize keeps one mean and variance per element of the flat modular vector
    (slot x feature), its zero padding included; for a full body its slots are our cells."""
    from cuco_bench.algorithms.cuco.algorithm import CuCoObsNorm

    from cuco_bench.rl.normalize import RunningMeanStd

    rng = np.random.default_rng(0)
    G, n = 9, 64
    tokens = rng.normal(size=(n, G, 9)) * rng.uniform(0.01, 2.0, size=(G, 9)) + rng.normal(size=(G, 9))
    mask = np.zeros((n, G), np.int8)
    mask[:16, 4] = 1  # cell 4 empty in some samples: a zero token, counted as the official's padding
    tokens[mask == 1] = 0.0
    obs = {
        "phase": np.zeros((n, 1), np.float32),
        "tokens": tokens.astype(np.float32),
        "mask": mask,
        "task": rng.normal(size=(n, 2)).astype(np.float32),
        "design": np.zeros((n, G, 9), np.float32),
    }
    norm = CuCoObsNorm(G, 2)
    out = norm(obs, update=True)
    flat = RunningMeanStd((G * 9,))
    flat.update(obs["tokens"].reshape(n, -1))
    expect = np.clip((obs["tokens"].reshape(n, -1) - flat.mean) / np.sqrt(flat.var + 1e-8), -10, 10).reshape(n, G, 9)
    expect[mask == 1] = 0.0
    assert norm.tok.mean.shape == (G, 9)
    assert np.allclose(out["tokens"], expect, atol=1e-5)
    # each cell's features come out at unit scale, whatever the spread of the other cells
    always_full = np.arange(G) != 4
    assert np.allclose(out["tokens"][:, always_full].std(axis=0), 1.0, atol=0.05)  # the prior count of 1e-4 aside


def test_show_draws_cucos_attention_through_the_controllers_views_hook(tmp_path):
    from cuco_bench.algorithms.cuco.algorithm import CuCoController, CuCoObsNorm

    body = np.array([[3, 3, 3], [1, 2, 1], [4, 0, 4]])
    views = {}
    for attention in (True, False):
        policy = CuCoPolicy(3, 2, attention=attention)
        controller = CuCoController(policy, CuCoObsNorm(9, 2), 3, body, max_steps=100)
        views[attention] = controller.views("walker", body, tmp_path, step=5)
    [(path, what)] = views[True]
    assert path == tmp_path / "attention-step5.png" and path.read_bytes()[:4] == b"\x89PNG" and "attention" in what
    assert views[False] == []  # CuCo-NAT has no attention to show


def test_show_refuses_an_attention_step_past_the_replays_end(tmp_path, capsys):
    """``show --attention-step`` past the replay's last step: one line with the replay's length, exit 2."""
    import json

    from cuco_bench.algorithms.cuco.algorithm import CuCoController, CuCoObsNorm

    from cuco_bench.cli import main

    body = np.array([[3, 3, 3], [1, 2, 1], [4, 0, 4]])
    run = tmp_path / "run"
    run.mkdir()
    (run / "config.json").write_text(
        json.dumps({"task": "walker", "algo": "cuco", "seed": 0, "scale": "smoke", "budget": 100})
    )
    (run / "summary.json").write_text(
        json.dumps(
            {
                "final_score": 0.1,
                "test_returns": [0.1],
                "env_steps": 100,
                "overshoot": 0,
                "units": 1,
                "wall_time": 1.0,
                "best_body": body.tolist(),
            }
        )
    )
    (run / "best_body.json").write_text(json.dumps(body.tolist()))
    CuCoController(CuCoPolicy(3, 2), CuCoObsNorm(9, 2), 3, body, max_steps=30).save(run / "best_controller.pt")
    assert main(["show", str(run), "--attention-step", "31"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == "cuco-bench: error: --attention-step 31 is past the replay's end: it has 30 steps; give 0 to 30"
    assert not list(run.glob("attention-step*.png"))
    assert main(["show", str(run), "--attention-step", "30", "--out", str(tmp_path / "views")]) == 0
    assert (tmp_path / "views" / "attention-step30.png").exists()


def test_cuco_ncu_runs_the_official_3000_iterations_on_every_task():
    """Every official CuCo-NCU run (metadata.txt: TRAIN ITERS 3000) runs 3000 iterations, Thrower's
    (a two-stage task, where CuCo runs 2 x 1000) included: NCU's budget is then 1.5 x CuCo's there."""
    from cuco_bench.jobs import Job, job_config

    for task, stages in (("thrower", 2), ("pusher", 3)):
        ncu = job_config(Job(task, "cuco-ncu", 0, scale="paper"))
        cuco = job_config(Job(task, "cuco", 0, scale="paper"))
        assert ncu["budget"] == 3000 * 8192 and cuco["budget"] == stages * 1000 * 8192
        algo = CuCoNCU(task, CuCoNCU.Config.preset("paper"), 0, Context(task, ncu["budget"], "paper"))
        assert algo.stages == [resolve_task(task).design_space[0]] and algo.iters_per_stage == 3000
    # at every scale: Climber's smoke budget (the contract run's, tests/test_runner.py) is 1.5 x CuCo's
    assert (
        job_config(Job("climber", "cuco-ncu", 0, scale="smoke"))["budget"]
        == 1.5 * job_config(Job("climber", "cuco", 0, scale="smoke"))["budget"]
    )


@pytest.mark.parametrize(
    "token_order,action_map", [("nonempty_first", "grid_index"), ("nonempty_first", "own_cell"), ("grid", "own_cell")]
)
def test_the_runners_test_episode_sees_and_acts_as_training_does(token_order, action_map):
    """The controller the runner tests (fed the task's grid-order modular view) orders the tokens and
    maps the outputs as the training env and policy did, on a body whose first cells are empty (so
    the official order is not the grid's): the same actions for the same state."""
    from cuco_bench.algorithms.cuco.algorithm import CuCoController, CuCoObsNorm, act_deterministic

    from cuco_bench.envs import TaskBatch

    body = np.array([[0, 0, 3], [1, 4, 3], [0, 2, 4]])
    torch.manual_seed(0)
    task_dim = DesignControlEnv("walker", 1, 3).single_observation_space["task"].shape[0]
    policy = CuCoPolicy(3, task_dim, token_order=token_order, action_map=action_map)
    norm = CuCoObsNorm(9, policy.task_dim, zero_empty=token_order == "grid")
    env = DesignControlEnv("walker", 1, 3, token_order=token_order)
    env.reset()
    env.batch.set_body(0, body)
    env.t[:] = env.design_steps  # control from here, as after a finished design
    obs = env._observations()
    norm(obs, update=True)  # some statistics, so the normalisation matters
    want = act_deterministic(policy, norm(obs))
    if token_order == "nonempty_first":
        assert obs["cells"][0, :6].tolist() == [2, 3, 4, 5, 7, 8]
    task_obs = TaskBatch(env.task, [body], obs_view="modular", design_shape=(3, 3)).observations()
    got = CuCoController(policy, norm, 3, body)(task_obs)
    assert np.array_equal(got, want)
