"""CuCo's policy (algorithms/cuco/policy.py) computes what the plain version it replaced computed.

(Since the official attention-free model became CuCo-NAT's, the reference's ``attention=False`` is that
model too: the token embedding straight into the decoder. The official token order and action map are
in the reference as their plain definitions: the outputs in the observation's token order, taken as
the actions of the grid cells of the same index, or sent to their tokens' cells.)

The plain version is kept below as the reference: TokenNet and CuCoPolicy as they were (commits
17909b2 to 455e5c8), the task obs concatenated onto every token and the encoder run through
nn.TransformerEncoderLayer, every network on every token, zeroed buffers filled with index_put. The
tests check that the parameters keep their names and shapes (a state_dict loads both ways, strictly),
that act / evaluate / value and their gradients agree on a mixed batch (design and control samples,
empty cells, a control sample without actuators and one with every cell empty), with and without
attention, with the task-obs MLP and a learned std, and that one fixed-seed CuCo iteration ends with
the same losses and parameters.

Tolerances (float32): outputs within 2e-5 relative (a TokenNet output differs from the reference's
by ~1e-6 relative: the same sums in another order, and the folded biases); a parameter's gradient
within 2e-5 of its largest entry (+1e-6). After one iteration (a rollout whose actions carry those
~1e-6 differences into the simulator, then 2 x 2 Adam steps at lr 2.5e-4) every parameter within 1e-6
absolute (seen: 1.2e-7, float32 rounding of weights of order 1): Adam's step is lr * m / (sqrt(v) +
1e-5), at most ~lr per parameter, so a relative gradient difference e moves a parameter by at most
~4 * lr * e (~1e-9 for e ~ 1e-6); the key bias, whose gradient is 0 in exact arithmetic (~1e-10 from
the reference's rounding, exactly 0 here), by at most 4 * lr * 1e-10 / 1e-5 = 1e-8. The losses agree
within 5e-5 relative (seen: 3e-6).
"""

import copy
import dataclasses
import math

import pytest
import torch
from cuco_bench.algorithms.cuco import CuCo, CuCoConfig
from cuco_bench.algorithms.cuco import algorithm as cuco_algorithm
from cuco_bench.algorithms.cuco.design_env import order_tokens
from cuco_bench.algorithms.cuco.policy import LOG_SQRT_2PI, NCA, OUTPUTS, CPPNDesign, CuCoPolicy
from torch import nn
from torch.distributions import Categorical

from cuco_bench.algorithm import Context


# ---------------------------------------------------------------------- the reference (as it was)
class RefTokenNet(nn.Module):
    def __init__(self, n_cells, task_dim, attention=True, d=64, ff=128, task_mlp=False, out="tanh"):
        super().__init__()
        self.d, self.attention, self.out = d, attention, out
        self.embed = nn.Linear(9, d)
        nn.init.uniform_(self.embed.weight, -0.1, 0.1)
        if attention:
            self.pos = nn.Parameter(torch.randn(n_cells, d))
            self.encoder = nn.TransformerEncoderLayer(
                d, nhead=1, dim_feedforward=ff, dropout=0.0, activation="relu", batch_first=True, norm_first=True
            )
        self.task_mlp = (
            nn.Sequential(nn.Linear(task_dim, 32), nn.ReLU(), nn.Linear(32, task_dim), nn.ReLU())
            if task_mlp and task_dim
            else None
        )
        hidden_act = nn.Tanh() if out == "tanh" else nn.ReLU()
        self.decoder = nn.Sequential(nn.Linear(d + task_dim + 9, 64), hidden_act, nn.Linear(64, 1))
        nn.init.uniform_(self.decoder[-1].weight, -0.1, 0.1)
        nn.init.zeros_(self.decoder[-1].bias)

    def forward(self, tokens, task, mask=None):
        x = self.embed(tokens) * math.sqrt(self.d)
        if self.attention:
            x = self.encoder(x + self.pos[None], src_key_padding_mask=mask)
        if self.task_mlp is not None:
            task = self.task_mlp(task)
        t = task[:, None, :].expand(-1, x.shape[1], -1)
        out = self.decoder(torch.cat([x, t, tokens], dim=-1)).squeeze(-1)
        return OUTPUTS[self.out](out)


class RefCuCoPolicy(nn.Module):
    def __init__(
        self,
        size,
        task_dim,
        attention=True,
        learn_std=False,
        task_mlp=False,
        init_std=0.2,
        design_policy="nca",
        value_head="relu",
        token_order="grid",
        action_map="own_cell",
    ):
        super().__init__()
        G = size * size
        self.size, self.task_dim = size, task_dim
        self.token_order, self.action_map = token_order, action_map
        self.spec_kw = dict(
            size=size,
            task_dim=task_dim,
            attention=attention,
            learn_std=learn_std,
            task_mlp=task_mlp,
            init_std=init_std,
            design_policy=design_policy,
            value_head=value_head,
            token_order=token_order,
            action_map=action_map,
        )
        self.nca = NCA() if design_policy == "nca" else CPPNDesign(size)
        self.actor = RefTokenNet(G, task_dim, attention, task_mlp=task_mlp, out="tanh")
        self.critic = RefTokenNet(G, task_dim, attention, task_mlp=task_mlp, out=value_head)
        log_std = torch.full((G,), math.log(init_std))
        if learn_std:
            self.log_std = nn.Parameter(log_std)
        else:
            self.register_buffer("log_std", log_std)

    def _control_value(self, obs):
        mask = obs["mask"].bool()
        v = self.critic(obs["tokens"], obs["task"], mask)
        keep = (~mask).float()
        return (v * keep).sum(-1) / keep.sum(-1).clamp(min=1.0)

    def _design_value(self, obs):
        design = obs["design"]
        return self.critic(design / 3.0, torch.zeros(design.shape[0], self.task_dim), None).mean(-1)

    def _gauss_logp(self, x, mean, act_mask):
        lp = -0.5 * ((x - mean) / self.log_std.exp()) ** 2 - self.log_std - LOG_SQRT_2PI
        return (lp * act_mask).sum(-1)

    def _remap(self, o):
        return self.action_map == "own_cell" and "cells" in o

    def _used(self, o):
        """1 where output k drives an actuator: act_mask read at the output's index (the official map),
        or at its token's cell."""
        am = o["act_mask"].float()
        return am.gather(1, o["cells"].long()) if self._remap(o) else am

    def act(self, obs, deterministic=False):
        d = obs["phase"][:, 0] > 0.5
        B, G = obs["design"].shape[:2]
        action, logp, value = torch.zeros(B, G), torch.zeros(B), torch.zeros(B)
        if d.any():
            o = {k: v[d] for k, v in obs.items()}
            dist = Categorical(logits=self.nca(o["design"]))
            types = dist.probs.argmax(-1) if deterministic else dist.sample()
            action[d] = types.float()
            logp[d] = dist.log_prob(types).sum(-1)
            value[d] = self._design_value(o)
        c = ~d
        if c.any():
            o = {k: v[c] for k, v in obs.items()}
            mean = self.actor(o["tokens"], o["task"], o["mask"].bool())
            a = mean if deterministic else mean + self.log_std.exp() * torch.randn_like(mean)
            action[c] = torch.zeros_like(a).scatter(1, o["cells"].long(), a) if self._remap(o) else a
            logp[c] = self._gauss_logp(a, mean, self._used(o))
            value[c] = self._control_value(o)
        return action, logp, value

    def evaluate(self, obs, action):
        d = obs["phase"][:, 0] > 0.5
        B = action.shape[0]
        logp, ent, value = torch.zeros(B), torch.zeros(B), torch.zeros(B)
        if d.any():
            o = {k: v[d] for k, v in obs.items()}
            dist = Categorical(logits=self.nca(o["design"]))
            types = action[d].round().long().clamp(0, 4)
            logp = logp.index_put((d,), dist.log_prob(types).sum(-1))
            ent = ent.index_put((d,), dist.entropy().sum(-1))
            value = value.index_put((d,), self._design_value(o))
        c = ~d
        if c.any():
            o = {k: v[c] for k, v in obs.items()}
            mean = self.actor(o["tokens"], o["task"], o["mask"].bool())
            am = self._used(o)
            a = action[c].gather(1, o["cells"].long()) if self._remap(o) else action[c]
            logp = logp.index_put((c,), self._gauss_logp(a, mean, am))
            ent = ent.index_put((c,), ((0.5 + LOG_SQRT_2PI + self.log_std).expand_as(mean) * am).sum(-1))
            value = value.index_put((c,), self._control_value(o))
        return logp, ent, value

    def value(self, obs):
        d = obs["phase"][:, 0] > 0.5
        value = torch.zeros(obs["design"].shape[0])
        if d.any():
            value[d] = self._design_value({k: v[d] for k, v in obs.items()})
        if (~d).any():
            value[~d] = self._control_value({k: v[~d] for k, v in obs.items()})
        return value


# ---------------------------------------------------------------------- helpers
CONFIGS = {  # the settings that change the networks' paths
    "cuco": {},
    "official-order": {"token_order": "nonempty_first", "action_map": "grid_index"},
    "official-order-own-cell": {"token_order": "nonempty_first", "action_map": "own_cell"},
    "cuco-nat": {"attention": False},
    "cuco-nat-official-order": {"attention": False, "token_order": "nonempty_first", "action_map": "grid_index"},
    "jumper-like": {"task_mlp": True, "learn_std": True, "init_std": 1.0},
    "cppn-linear-head": {"design_policy": "cppn", "value_head": "linear"},
}


def pair(size, task_dim, **kw):
    """A new policy and the reference, with the same weights (loaded strictly both ways)."""
    torch.manual_seed(0)
    new = CuCoPolicy(size, task_dim, **kw)
    with torch.no_grad():  # weights away from the initial zero biases, so every term is exercised
        for p in new.parameters():
            p.add_(0.1 * torch.randn_like(p))
    ref = RefCuCoPolicy(size, task_dim, **kw)
    ref.load_state_dict(new.state_dict(), strict=True)
    new.load_state_dict(ref.state_dict(), strict=True)
    return new, ref


def mixed_batch(size=5, task_dim=3, n_design=5, n_control=19, seed=0, token_order="grid"):
    """Design and control samples as the env and CuCoObsNorm give them, interleaved: design steps
    hold type-id neighbourhoods (tokens and task zero, every cell masked); control steps hold tokens
    with empty cells masked (and zeroed), some of them actuators. Control sample 0 has every cell
    empty (the env never gives one), sample 1 no actuator, sample 2 every cell a voxel. With
    ``token_order="nonempty_first"`` the tokens and mask come as the official order puts them (with
    ``cells``), the act mask in grid order: an actuator's grid index may then be an empty token's."""
    g = torch.Generator().manual_seed(seed)
    G, B = size * size, n_design + n_control
    design = torch.randint(0, 5, (B, G, 9), generator=g).float()
    empty = torch.rand(B, G, generator=g) < 0.35
    act = ~empty & (torch.rand(B, G, generator=g) < 0.5)
    phase = torch.zeros(B, 1)
    d_rows = torch.randperm(B, generator=g)[:n_design]
    phase[d_rows] = 1.0
    c_rows = (phase[:, 0] == 0).nonzero()[:, 0]
    empty[c_rows[0]], act[c_rows[0]] = True, False
    act[c_rows[1]] = False
    empty[c_rows[2]] = False
    tokens = torch.randn(B, G, 9, generator=g) * (~empty)[..., None]
    task = torch.randn(B, task_dim, generator=g)
    d = phase[:, 0] > 0.5
    tokens[d], task[d], empty[d], act[d] = 0.0, 0.0, True, False
    obs = {
        "phase": phase,
        "design": design,
        "tokens": tokens,
        "mask": empty.to(torch.int8),
        "act_mask": act.to(torch.int8),
        "task": task,
    }
    if token_order != "grid":
        o = order_tokens({k: v.numpy() for k, v in obs.items()}, token_order)
        obs = {k: torch.as_tensor(v) for k, v in o.items()}
    action = torch.randn(B, G, generator=g).clamp(-1, 1)
    action[d] = torch.randint(0, 5, (int(d.sum()), G), generator=g).float()
    return obs, action


def assert_close(a, b, rtol=2e-5, atol=1e-6, what=""):
    """|a - b| <= rtol * max |b| + atol, elementwise, and a finite."""
    assert a.shape == b.shape, what
    assert torch.isfinite(a).all(), what
    scale = b.abs().max().item() if b.numel() else 0.0
    err = (a - b).abs().max().item() if b.numel() else 0.0
    assert err <= rtol * scale + atol, f"{what}: max error {err:.3g} vs scale {scale:.3g}"


# ---------------------------------------------------------------------- the tests
def test_parameters_keep_their_names_and_shapes():
    for kw in CONFIGS.values():
        new, ref = pair(5, 3, **kw)
        assert [(k, v.shape) for k, v in new.state_dict().items()] == [
            (k, v.shape) for k, v in ref.state_dict().items()
        ]
        assert [k for k, _ in new.named_parameters()] == [k for k, _ in ref.named_parameters()]


@pytest.mark.parametrize("name", list(CONFIGS))
def test_evaluate_and_its_gradients_match_the_reference(name):
    new, ref = pair(5, 3, **CONFIGS[name])
    obs, action = mixed_batch(token_order=CONFIGS[name].get("token_order", "grid"))
    w = torch.randn(3, len(action), generator=torch.Generator().manual_seed(1))
    grads = []
    for p in (new, ref):
        p.zero_grad()
        out = p.evaluate(obs, action)
        sum((wi * o).sum() for wi, o in zip(w, out)).backward()
        grads.append({k: v.grad for k, v in p.named_parameters()})
        if p is new:
            new_out = out
    for what, a, b in zip(("logp", "entropy", "value"), new_out, out):
        assert_close(a, b, what=f"{name} {what}")
    for k, g in grads[1].items():
        if g is None:  # e.g. the CPPN's or the NAT's unused parts
            assert grads[0][k] is None or not grads[0][k].any(), k
            continue
        assert grads[0][k] is not None, k
        assert_close(grads[0][k], g, what=f"{name} grad {k}")


@pytest.mark.parametrize("name", list(CONFIGS))
def test_act_and_value_match_the_reference(name):
    new, ref = pair(5, 3, **CONFIGS[name])
    obs, _ = mixed_batch(seed=2, token_order=CONFIGS[name].get("token_order", "grid"))
    with torch.inference_mode():
        for deterministic in (False, True):
            outs = []
            for p in (new, ref):
                torch.manual_seed(7)  # the same draws: the NCA's samples, then the control noise
                outs.append(p.act(obs, deterministic=deterministic))
            for what, a, b in zip(("action", "logp", "value"), *outs):
                assert_close(a, b, what=f"{name} act {what}")
        assert_close(new.value(obs), ref.value(obs), what=f"{name} value")
        # the rollout's usual case: control samples only (no permutation), and design samples only
        c, d = (obs["phase"][:, 0] == 0).nonzero()[:, 0], (obs["phase"][:, 0] > 0).nonzero()[:, 0]
        for rows in (c[1:5], d):
            o = {k: v[rows] for k, v in obs.items()}
            torch.manual_seed(3)
            a = new.act(o)
            torch.manual_seed(3)
            b = ref.act(o)
            for x, y in zip(a, b):
                assert_close(x, y, what=f"{name} act on one phase")


def test_the_attention_free_model_is_the_official_fc():
    """CuCo-NAT (the official ``ac_type='fc'``): no position embedding, no attention, nothing between
    the token embedding and the decoder, which reads [embed(token) * sqrt(64), task obs, token]."""
    torch.manual_seed(0)
    net = CuCoPolicy(3, 2, attention=False).actor
    names = [k for k, _ in net.named_parameters()]
    assert not [k for k in names if k.startswith(("pos", "encoder"))], names
    assert {k.split(".")[0] for k in names} == {"embed", "decoder"}
    tokens, task = torch.randn(4, 9, 9), torch.randn(4, 2)
    mask = torch.rand(4, 9) < 0.3
    x = net.embed(tokens) * 8.0
    want = torch.tanh(net.decoder(torch.cat([x, task[:, None].expand(-1, 9, -1), tokens], -1)).squeeze(-1))
    assert_close(net(tokens, task, mask), want, what="fc")
    # a token's output depends on nothing but its own token and the task obs
    other = tokens.clone()
    other[:, 1:] = torch.randn(4, 8, 9)
    assert torch.allclose(net(other, task, mask)[:, 0], want[:, 0], atol=1e-6)


def test_the_official_order_puts_voxels_first_and_maps_outputs_by_index():
    """The official token order (non-empty cells first, then the empty ones) and action map (output k
    is grid cell k's action): a body whose first cells are empty reads its voxels' tokens at places
    0.., and its actuator at grid cell 4 gets the output of token 4, which is another cell's token;
    with ``action_map="own_cell"`` it gets its own token's output."""
    mask = torch.tensor([[1, 1, 0, 0, 0, 1, 1, 1, 0]], dtype=torch.int8)  # voxels at cells 2, 3, 4, 8
    tokens = torch.zeros(1, 9, 9)
    tokens[0, :, 0] = torch.arange(9, dtype=torch.float32)  # token = its cell's number
    o = order_tokens({"tokens": tokens.numpy(), "mask": mask.numpy()}, "nonempty_first")
    assert o["cells"].tolist() == [[2, 3, 4, 8, 0, 1, 5, 6, 7]]
    assert o["tokens"][0, :4, 0].tolist() == [2, 3, 4, 8] and o["mask"].tolist() == [[0, 0, 0, 0, 1, 1, 1, 1, 1]]
    for action_map, want in (("grid_index", 4), ("own_cell", 2)):
        torch.manual_seed(0)
        policy = CuCoPolicy(3, 1, token_order="nonempty_first", action_map=action_map)
        obs = {
            "phase": torch.zeros(1, 1),
            "design": torch.zeros(1, 9, 9),
            "task": torch.zeros(1, 1),
            "act_mask": torch.tensor([[0, 0, 1, 0, 0, 0, 0, 0, 0]], dtype=torch.int8),  # cell 2 acts
            **{k: torch.as_tensor(v) for k, v in o.items()},
        }
        with torch.no_grad():
            a, _, _ = policy.act(obs, deterministic=True)
            mean = policy.actor(obs["tokens"], obs["task"], obs["mask"].bool())
        # the output that drives cell 2: token 2's (cell 4's token) officially, token 0's (cell 2's) own
        assert a[0, 2] == mean[0, {4: 2, 2: 0}[want]]


@pytest.mark.parametrize("attention", [True, False])
def test_a_sample_with_every_cell_masked_behaves_as_before(attention):
    new, ref = pair(3, 2, attention=attention)
    tokens = torch.randn(3, 9, 9)
    task = torch.randn(3, 2)
    mask = torch.zeros(3, 9, dtype=torch.bool)
    mask[0] = True  # no key at all: nn.MultiheadAttention's queries attend to nothing
    mask[1, 4:] = True
    for grad in (True, False):
        with torch.set_grad_enabled(grad):
            a, b = new.actor(tokens, task, mask), ref.actor(tokens, task, mask)
            assert_close(a, b, what=f"grad {grad}")
    new.actor(tokens, task, mask).sum().backward()
    ref.actor(tokens, task, mask).sum().backward()
    for (k, p), q in zip(new.actor.named_parameters(), ref.actor.parameters()):
        assert_close(p.grad, q.grad, what=k)
    # and only some tokens' outputs (the evaluate path), in another order with their cells
    cells = torch.stack([torch.randperm(9) for _ in range(3)])
    sub = new.actor(tokens.gather(1, cells[..., None].expand(-1, -1, 9)), task, mask.gather(1, cells), cells, n_out=4)
    assert_close(sub, b.detach().gather(1, cells[:, :4]), what="reordered subset")


def test_attention_weights_still_work():
    new, ref = pair(3, 2)
    tokens, mask = torch.randn(2, 9, 9), torch.zeros(2, 9, dtype=torch.bool)
    mask[0, :3] = True
    w = new.actor.attention_weights(tokens, mask)
    assert w.shape == (2, 9, 9) and torch.allclose(w.sum(-1), torch.ones(2, 9), atol=1e-5)
    assert (w[0, :, :3] == 0).all()


def _one_iteration(monkeypatch, policy_cls, task, size, switches, rollout=None):
    """One iteration from seed 0 with ``policy_cls``: its own rollout, or the given ``rollout`` (a
    rollout and the torch generator's state after it), then the update. Returns (stats, parameters
    before, parameters after, the rollout)."""
    monkeypatch.setattr(cuco_algorithm, "CuCoPolicy", policy_cls)
    # clip_coef: no sample's ratio or value near PPO's clipping boundary, where a rounding difference
    # would switch the sample's gradient on or off: the update is a smooth function of the weights
    cfg = dataclasses.replace(
        CuCoConfig.preset("smoke"), num_steps=20, stage_sizes=size, epochs=2, minibatches=2, clip_coef=1e3, **switches
    )
    algo = CuCo(task, cfg, 0, Context(task, 10**9, "smoke"))
    before = {k: v.clone() for k, v in algo.policy.state_dict().items()}
    algo.ppo.set_lr()
    if rollout is None:
        ro = algo.ppo.collect()
        rollout = (copy.deepcopy(ro), torch.get_rng_state())
    else:
        ro = copy.deepcopy(rollout[0])
        torch.set_rng_state(rollout[1])  # the same minibatches
    stats = algo.ppo.update(ro)
    return stats, before, {k: v.clone() for k, v in algo.policy.state_dict().items()}, rollout


CORRECTED = {"token_order": "grid", "action_map": "own_cell", "time_limit": "bootstrap"}


@pytest.mark.learning
@pytest.mark.parametrize(
    "task,size,switches",
    [
        ("walker", "5", {}),
        ("walker", "5", CORRECTED),
        ("walker", "3", {"attention": False}),
        ("jumper", "3", CORRECTED),
    ],
)
def test_one_fixed_seed_iteration_matches_the_reference(monkeypatch, task, size, switches):
    """One iteration (a rollout of 4 envs x 20 steps, then 2 epochs x 2 minibatches of updates) from
    seed 0: the policy's rollout, then its update and the reference's from the same start on that
    rollout: the same losses and parameters. (Each with a rollout of its own, the ~1e-6 differences of
    the two implementations' actions and design logits reach the simulator and the categorical draws,
    where on some CPUs' kernels a draw lands the other side of a boundary: a verdict of the kernels,
    not of the implementations.)"""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        new_stats, before, new_params, rollout = _one_iteration(monkeypatch, CuCoPolicy, task, size, switches)
        ref_stats, ref_before, ref_params, _ = _one_iteration(
            monkeypatch, RefCuCoPolicy, task, size, switches, rollout=rollout
        )
    finally:
        torch.set_num_threads(threads)
    for k in ("pg_loss", "v_loss", "entropy", "approx_kl", "clipfrac"):
        assert new_stats[k] == pytest.approx(ref_stats[k], rel=5e-5, abs=1e-8), k
    assert new_params.keys() == ref_params.keys()
    assert all(torch.equal(before[k], ref_before[k]) for k in before)  # the same start
    for k, v in ref_params.items():
        err = (new_params[k] - v).abs().max().item()
        assert err <= 1e-6, f"{k}: {err:.3g}"
    # the update moved the weights far more than the tolerance: the comparison is not vacuous
    assert max((ref_params[k] - before[k]).abs().max().item() for k in before) > 1e-4


def test_the_update_is_deterministic_with_two_threads():
    """The same minibatch gives bitwise the same gradients, so a resumed run continues exactly
    (tests/test_cuco.py::test_cuco_state_round_trip_continues_exactly). Advanced indexing's backward
    (index_put with accumulate) would not: it sums a row's gradients in a varying order on 2 threads."""
    threads = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        new, _ = pair(5, 3, learn_std=True)
        obs, action = mixed_batch(n_design=8, n_control=120, seed=3)
        grads = []
        for _ in range(4):
            new.zero_grad()
            sum(o.sum() for o in new.evaluate(obs, action)).backward()
            grads.append([p.grad.clone() for p in new.parameters()])
        assert all(torch.equal(a, b) for g in grads[1:] for a, b in zip(g, grads[0]))
    finally:
        torch.set_num_threads(threads)
