"""CuCo's networks (paper §4, Appendix B): the NCA design policy, the transformer control policy, and
the critic, with the official code's initialisations and activations.

Control: tokens (one per grid cell, 9 numbers) -> Linear(9, 64) * sqrt(64) -> + a learnable position
embedding indexed by the token's cell -> one pre-LayerNorm transformer encoder layer (1 head, d 64,
ff 128, ReLU, no dropout, empty cells masked as keys) -> per token, a decoder MLP (64 hidden, tanh)
over [encoder output, task obs, the token's own input] -> mean action through tanh. Gaussian with a
fixed std 0.2 per token (Jumper: a learnable one per token, initially 1.0). With ``attention=False``
(CuCo-NAT) the encoder is a per-token MLP instead. Initialisation: token embedding weight and the
decoder's last layer U(-0.1, 0.1) (the latter with a zero bias), position embedding N(0, 1).

Critic: the same architecture with its own weights, its decoder's hidden activation ReLU; a control
step's value is the mean of the per-voxel values over non-empty voxels; a design step's value reads the
design grid's neighbourhood tokens (type ids / 3) with the task obs set to zero, no mask, mean over all
cells. The per-voxel values pass through a ReLU, as in the official code (``value_head="relu"``), so no
state is valued below a failed design's 0: with a linear head (``value_head="linear"``) the critic
learns V < 0 while early control loses ground, an invalid design (return 0) then earns a positive
advantage, and the NCA learns to fail (see :class:`algorithms.cuco.algorithm.CuCoConfig`).

Design: the NCA, a shared MLP 9 -> 64 -> 64 (tanh) -> 5 logits per cell over its Moore neighbourhood
of raw type ids 0-4. A design step's log-probability and entropy sum over all cells.

Two departures from the official code, on purpose (the third, bootstrapping at time-limit cuts, is in
:mod:`cuco_bench.rl.gae`): tokens stay in the grid's row-major order and output k drives the voxel of
token k (the official code orders tokens non-empty-first but maps its outputs by grid cell, so outputs
drive the wrong voxels), and the position embedding is indexed by the cell (see :class:`TokenNet`).
"""

from __future__ import annotations

import math

import torch
from torch import nn
from torch.distributions import Categorical

LOG_SQRT_2PI = 0.5 * math.log(2 * math.pi)
# a TokenNet's last activation: the actor's mean (tanh), the critic's per-voxel value (linear or relu)
OUTPUTS = {"tanh": torch.tanh, "linear": lambda x: x, "relu": torch.relu}


class NCA(nn.Module):
    def __init__(self, hidden: int = 64):
        super().__init__()
        self.net = nn.Sequential(nn.Linear(9, hidden), nn.Tanh(), nn.Linear(hidden, hidden), nn.Tanh(),
                                 nn.Linear(hidden, 5))

    def forward(self, design):  # (B, G, 9) -> (B, G, 5) logits
        return self.net(design)


class CPPNDesign(nn.Module):
    """CuCo-CPPN's design policy: an MLP over each cell's (x, y, distance to the centre), scaled to
    [-1, 1], giving 5 logits per cell: the whole body in one design step."""

    def __init__(self, size: int, hidden: int = 64):
        super().__init__()
        x, y = torch.meshgrid(torch.arange(size, dtype=torch.float32), torch.arange(size, dtype=torch.float32),
                              indexing="ij")
        c = (size - 1) / 2
        d = ((x - c) ** 2 + (y - c) ** 2).sqrt()
        scale = max(c, 1.0)
        self.register_buffer("coords", torch.stack([(x - c) / scale, (y - c) / scale, d / (scale * 2 ** 0.5)],
                                                   -1).reshape(-1, 3))
        self.net = nn.Sequential(nn.Linear(3, hidden), nn.Tanh(), nn.Linear(hidden, hidden), nn.Tanh(),
                                 nn.Linear(hidden, 5))

    def forward(self, design):  # the grid's content does not matter to a CPPN
        return self.net(self.coords)[None].expand(design.shape[0], -1, -1)


class TokenNet(nn.Module):
    """Tokens -> one output per token (the actor's mean, or the critic's per-voxel value)."""

    def __init__(self, n_cells: int, task_dim: int, attention: bool = True, d: int = 64, ff: int = 128,
                 task_mlp: bool = False, out: str = "tanh"):
        super().__init__()
        if out not in OUTPUTS:
            raise ValueError(f"output {out!r} is not valid; valid: {', '.join(OUTPUTS)}")
        self.d, self.attention, self.out = d, attention, out
        # initialisations and activations as the official TransformerModel: the token embedding's weight
        # U(-0.1, 0.1) (its bias keeps torch's default), the position embedding N(0, 1)
        self.embed = nn.Linear(9, d)
        nn.init.uniform_(self.embed.weight, -0.1, 0.1)
        # Departure from the official code, on purpose: the embedding is indexed by the token's cell in
        # the design grid (the official one by the token's place among non-empty-first tokens), so a
        # voxel keeps its embedding when other cells change.
        self.pos = nn.Parameter(torch.randn(n_cells, d))
        if attention:
            self.encoder = nn.TransformerEncoderLayer(d, nhead=1, dim_feedforward=ff, dropout=0.0,
                                                      activation="relu", batch_first=True, norm_first=True)
        else:
            self.encoder = nn.Sequential(nn.LayerNorm(d), nn.Linear(d, ff), nn.ReLU(), nn.Linear(ff, d))
        # Jumper's and Thrower's task-observation encoder: task obs -> 32 -> task obs, ReLU after both
        self.task_mlp = nn.Sequential(nn.Linear(task_dim, 32), nn.ReLU(), nn.Linear(32, task_dim), nn.ReLU()) \
            if task_mlp and task_dim else None
        # the decoder's hidden activation: tanh for the actor, ReLU for the critic; its last layer
        # U(-0.1, 0.1) with a zero bias
        hidden_act = nn.Tanh() if out == "tanh" else nn.ReLU()
        self.decoder = nn.Sequential(nn.Linear(d + task_dim + 9, 64), hidden_act, nn.Linear(64, 1))
        nn.init.uniform_(self.decoder[-1].weight, -0.1, 0.1)
        nn.init.zeros_(self.decoder[-1].bias)

    def forward(self, tokens, task, mask=None):
        """tokens (B, G, 9), task (B, k), mask (B, G) True where empty (or None) -> (B, G)."""
        x = self.embed(tokens) * math.sqrt(self.d) + self.pos[None]
        if self.attention:
            x = self.encoder(x, src_key_padding_mask=mask)
        else:
            x = x + self.encoder(x)
        if self.task_mlp is not None:
            task = self.task_mlp(task)
        t = task[:, None, :].expand(-1, x.shape[1], -1)
        out = self.decoder(torch.cat([x, t, tokens], dim=-1)).squeeze(-1)
        return OUTPUTS[self.out](out)

    def attention_weights(self, tokens, mask=None):
        """(B, G, G) the encoder's attention matrix (rows: queries) for these tokens."""
        if not self.attention:
            raise ValueError("this policy has no attention (CuCo-NAT)")
        x = self.embed(tokens) * math.sqrt(self.d) + self.pos[None]
        h = self.encoder.norm1(x)
        _, w = self.encoder.self_attn(h, h, h, key_padding_mask=mask, need_weights=True)
        return w


class CuCoPolicy(nn.Module):
    """The design and control policies and the critic, behind PPO's act / evaluate / value interface."""

    def __init__(self, size: int, task_dim: int, attention: bool = True, learn_std: bool = False,
                 task_mlp: bool = False, init_std: float = 0.2, design_policy: str = "nca",
                 value_head: str = "relu"):
        super().__init__()
        G = size * size
        self.size, self.task_dim = size, task_dim
        self.spec_kw = dict(size=size, task_dim=task_dim, attention=attention, learn_std=learn_std,
                            task_mlp=task_mlp, init_std=init_std, design_policy=design_policy,
                            value_head=value_head)
        if design_policy not in ("nca", "cppn"):
            raise ValueError(f"design_policy {design_policy!r} is not valid; valid: nca, cppn")
        self.nca = NCA() if design_policy == "nca" else CPPNDesign(size)  # "nca": the design policy
        self.actor = TokenNet(G, task_dim, attention, task_mlp=task_mlp, out="tanh")
        self.critic = TokenNet(G, task_dim, attention, task_mlp=task_mlp, out=value_head)
        log_std = torch.full((G,), math.log(init_std))  # one per token (output), as the official
        if learn_std:
            self.log_std = nn.Parameter(log_std)
        else:
            self.register_buffer("log_std", log_std)

    # ------------------------------------------------------------------ pieces
    @staticmethod
    def _split(obs):
        return obs["phase"][:, 0] > 0.5

    def _control_dist(self, obs):
        mean = self.actor(obs["tokens"], obs["task"], obs["mask"].bool())
        return mean, obs["act_mask"].float()

    def _control_value(self, obs):
        mask = obs["mask"].bool()
        v = self.critic(obs["tokens"], obs["task"], mask)
        keep = (~mask).float()
        return (v * keep).sum(-1) / keep.sum(-1).clamp(min=1.0)

    def _design_value(self, obs):
        design = obs["design"]
        zeros = torch.zeros(design.shape[0], self.task_dim, dtype=design.dtype)
        # the official design critic reads the type ids divided by 3 (the NCA reads them raw)
        return self.critic(design / 3.0, zeros, None).mean(-1)

    def _gauss_logp(self, x, mean, act_mask):
        ls = self.log_std
        lp = -0.5 * ((x - mean) / ls.exp()) ** 2 - ls - LOG_SQRT_2PI
        return (lp * act_mask).sum(-1)

    @staticmethod
    def _take(obs, idx):
        return {k: v[idx] for k, v in obs.items()}

    # ------------------------------------------------------------------ PPO's interface
    def act(self, obs, deterministic: bool = False):
        d = self._split(obs)
        B, G = obs["design"].shape[:2]
        action = torch.zeros(B, G)
        logp = torch.zeros(B)
        value = torch.zeros(B)
        if d.any():
            o = self._take(obs, d)
            dist = Categorical(logits=self.nca(o["design"]))
            types = dist.probs.argmax(-1) if deterministic else dist.sample()
            action[d] = types.float()
            logp[d] = dist.log_prob(types).sum(-1)
            value[d] = self._design_value(o)
        c = ~d
        if c.any():
            o = self._take(obs, c)
            mean, am = self._control_dist(o)
            a = mean if deterministic else mean + self.log_std.exp() * torch.randn_like(mean)
            action[c] = a
            logp[c] = self._gauss_logp(a, mean, am)
            value[c] = self._control_value(o)
        return action, logp, value

    def evaluate(self, obs, action):
        d = self._split(obs)
        B = action.shape[0]
        logp, ent, value = torch.zeros(B), torch.zeros(B), torch.zeros(B)
        if d.any():
            o = self._take(obs, d)
            dist = Categorical(logits=self.nca(o["design"]))
            types = action[d].round().long().clamp(0, 4)
            logp = logp.index_put((d,), dist.log_prob(types).sum(-1))
            ent = ent.index_put((d,), dist.entropy().sum(-1))
            value = value.index_put((d,), self._design_value(o))
        c = ~d
        if c.any():
            o = self._take(obs, c)
            mean, am = self._control_dist(o)
            logp = logp.index_put((c,), self._gauss_logp(action[c], mean, am))
            per_cell = (0.5 + LOG_SQRT_2PI + self.log_std).expand_as(mean)
            ent = ent.index_put((c,), (per_cell * am).sum(-1))
            value = value.index_put((c,), self._control_value(o))
        return logp, ent, value

    def value(self, obs):
        d = self._split(obs)
        value = torch.zeros(obs["design"].shape[0])
        if d.any():
            value[d] = self._design_value(self._take(obs, d))
        if (~d).any():
            value[~d] = self._control_value(self._take(obs, ~d))
        return value
