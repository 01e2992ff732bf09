"""CuCo's networks (paper §4, Appendix B): the NCA design policy, the transformer control policy, and
the critic, with the official code's initialisations and activations.

Control: tokens (one per grid cell, 9 numbers) -> Linear(9, 64) * sqrt(64) -> + a learnable position
embedding indexed by the token's cell -> one pre-LayerNorm transformer encoder layer (1 head, d 64,
ff 128, ReLU, no dropout, empty cells masked as keys) -> per token, a decoder MLP (64 hidden, tanh)
over [encoder output, task obs, the token's own input] -> mean action through tanh. Gaussian with a
fixed std 0.2 per token (Jumper: a learnable one per token, initially 1.0). With ``attention=False``
(CuCo-NAT) the network is the official attention-free model (``ac_type='fc'``): no position embedding
and no encoder, the decoder reads the token embedding itself. Initialisation: token embedding weight
and the decoder's last layer U(-0.1, 0.1) (the latter with a zero bias), position embedding N(0, 1).

Critic: the same architecture with its own weights, its decoder's hidden activation ReLU; a control
step's value is the mean of the per-voxel values over non-empty voxels; a design step's value reads the
design grid's neighbourhood tokens (type ids / 3) with the task obs set to zero, no mask, mean over all
cells. The per-voxel values pass through a ReLU, as in the official code (``value_head="relu"``), so no
state is valued below a failed design's 0: with a linear head (``value_head="linear"``) the critic
learns V < 0 while early control loses ground, an invalid design (return 0) then earns a positive
advantage, and the NCA learns to fail (see :class:`algorithms.cuco.algorithm.CuCoConfig`).

Design: the NCA, a shared MLP 9 -> 64 -> 64 (tanh) -> 5 logits per cell over its Moore neighbourhood
of raw type ids 0-4. A design step's log-probability and entropy sum over all cells.

The official code's token order and action map are the defaults; two corrections are settings (the
third, bootstrapping at time-limit cuts, is :mod:`cuco_bench.rl.gae`'s ``time_limit``), all three on
in the ``+corrected`` variants:

- ``token_order`` (the env's, :mod:`algorithms.cuco.design_env`): ``"nonempty_first"`` (official) puts
  a body's non-empty cells first, so the position embedding, indexed by the token's place, belongs to
  "the k-th voxel" and changes meaning when a cell before it changes; ``"grid"`` keeps the grid's
  row-major order, so the embedding belongs to the cell;
- ``action_map``: ``"grid_index"`` (official) takes output k as the action of grid cell k, whatever
  token k is (the official ``action[~act_mask]`` over non-empty-first outputs), so under that order
  an output drives another voxel than the one it reads, or reads an empty cell's padding token;
  ``"own_cell"`` sends output k to its own token's cell. Under ``token_order="grid"`` the two are
  the same.

How it is computed (see :class:`TokenNet` and :meth:`CuCoPolicy.evaluate`) is not what it computes:
PPO's update reorders a control sample's tokens (actuators first), leaves out empty cells and computes
outputs only where they are used, each token keeping its cell's position embedding and each output
its cell; tests/test_cuco_update_equivalence.py checks the outputs, gradients and a whole iteration
against the plain computation.
"""

from __future__ import annotations

import math

import torch
from torch import nn
from torch.distributions import Categorical
from torch.nn import functional as F

LOG_SQRT_2PI = 0.5 * math.log(2 * math.pi)
# which action entry output k becomes: the official code's first (grid cell k), then the correction
ACTION_MAPS = ("grid_index", "own_cell")
CONTROL_KEYS = ("tokens", "task", "mask", "act_mask", "cells")
# a TokenNet's last activation: the actor's mean (tanh), the critic's per-voxel value (linear or relu)
OUTPUTS = {"tanh": torch.tanh, "linear": lambda x: x, "relu": torch.relu}


def _rows(table, index):
    """``table[index]`` along the first dimension, with a deterministic backward: index_select's
    (index_add), where advanced indexing's (index_put with accumulate) sums a row's gradients in an
    order that varies from run to run with 2 threads."""
    return table.index_select(0, index.reshape(-1)).view(*index.shape, *table.shape[1:])


class NCA(nn.Module):
    def __init__(self, hidden: int = 64):
        super().__init__()
        self.net = nn.Sequential(
            nn.Linear(9, hidden), nn.Tanh(), nn.Linear(hidden, hidden), nn.Tanh(), nn.Linear(hidden, 5)
        )

    def forward(self, design):  # (B, G, 9) -> (B, G, 5) logits
        return self.net(design)


class CPPNDesign(nn.Module):
    """CuCo-CPPN's design policy: an MLP over each cell's (x, y, distance to the centre), scaled to
    [-1, 1], giving 5 logits per cell: the whole body in one design step."""

    def __init__(self, size: int, hidden: int = 64):
        super().__init__()
        x, y = torch.meshgrid(
            torch.arange(size, dtype=torch.float32), torch.arange(size, dtype=torch.float32), indexing="ij"
        )
        c = (size - 1) / 2
        d = ((x - c) ** 2 + (y - c) ** 2).sqrt()
        scale = max(c, 1.0)
        self.register_buffer(
            "coords", torch.stack([(x - c) / scale, (y - c) / scale, d / (scale * 2**0.5)], -1).reshape(-1, 3)
        )
        self.net = nn.Sequential(
            nn.Linear(3, hidden), nn.Tanh(), nn.Linear(hidden, hidden), nn.Tanh(), nn.Linear(hidden, 5)
        )

    def forward(self, design):  # the grid's content does not matter to a CPPN
        return self.net(self.coords)[None].expand(design.shape[0], -1, -1)


class TokenNet(nn.Module):
    """Tokens -> one output per token (the actor's mean, or the critic's per-voxel value).

    The parameters are those of the plain modules (``embed``, ``pos``, an ``nn.TransformerEncoderLayer``
    or the NAT MLP as ``encoder``, ``task_mlp``, ``decoder``), so checkpoints and inheritance find them
    under the same names, and :meth:`attention_weights` runs the modules themselves. :meth:`forward`
    computes the same function as the modules' plain path (kept in tests/test_cuco_update_equivalence.py)
    while moving less memory, which is what PPO's update spends its time on:

    - the decoder's first Linear over [encoder output x, task obs t, token tok] is split by its column
      blocks, W_x x + W_[t,tok] [t, tok] + b: the 64-wide encoder output is not copied into a
      concatenation, only the k + 9 numbers of task obs and token are;
    - the encoder layer is written out: pre-LayerNorm, the Q, K and V projections, attention as two
      batched matrix products around a softmax (``scaled_dot_product_attention`` when no gradient is
      wanted), the empty cells masked as keys, no layout copies. Three constants fold away exactly: the
      scores' 1/sqrt(d) into the query projection; the key bias, which adds q.b_k to all of a query's
      scores and so leaves the softmax unchanged; and, a query's weights summing to 1, the value bias,
      which adds b_v to its output and is taken into the output projection's bias as W_o b_v. A sample
      whose every cell is masked keeps nn.MultiheadAttention's result: its queries attend to nothing
      (attention output 0);
    - ``cells`` lets a sample's tokens come in any order, each with its cell's position embedding, and
      ``n_out`` asks for the outputs of the first tokens only: the update puts a control sample's
      actuators first, then its other voxels, and leaves out the empty cells past the most voxels any
      sample of the minibatch has (their keys are masked, their outputs unused), so the actor's queries
      and everything after the attention run on the actuators alone and the critic's on the voxels.
    """

    def __init__(
        self,
        n_cells: int,
        task_dim: int,
        attention: bool = True,
        d: int = 64,
        ff: int = 128,
        task_mlp: bool = False,
        out: str = "tanh",
    ):
        super().__init__()
        if out not in OUTPUTS:
            raise ValueError(f"output {out!r} is not valid; valid: {', '.join(OUTPUTS)}")
        self.d, self.attention, self.out, self.task_dim = d, attention, out, task_dim
        # initialisations and activations as the official TransformerModel: the token embedding's weight
        # U(-0.1, 0.1) (its bias keeps torch's default), the position embedding N(0, 1)
        self.embed = nn.Linear(9, d)
        nn.init.uniform_(self.embed.weight, -0.1, 0.1)
        # the position embedding, indexed by the token's place in the sequence (which the token order
        # makes a grid cell, or the k-th voxel), and the encoder layer; the attention-free model
        # (CuCo-NAT, the official 'fc') has neither
        if attention:
            self.pos = nn.Parameter(torch.randn(n_cells, d))
            self.encoder = nn.TransformerEncoderLayer(
                d, nhead=1, dim_feedforward=ff, dropout=0.0, activation="relu", batch_first=True, norm_first=True
            )
        else:
            self.pos = self.encoder = None
        # Jumper's and Thrower's task-observation encoder: task obs -> 32 -> task obs, ReLU after both
        self.task_mlp = (
            nn.Sequential(nn.Linear(task_dim, 32), nn.ReLU(), nn.Linear(32, task_dim), nn.ReLU())
            if task_mlp and task_dim
            else None
        )
        # the decoder's hidden activation: tanh for the actor, ReLU for the critic; its last layer
        # U(-0.1, 0.1) with a zero bias
        hidden_act = nn.Tanh() if out == "tanh" else nn.ReLU()
        self.decoder = nn.Sequential(nn.Linear(d + task_dim + 9, 64), hidden_act, nn.Linear(64, 1))
        nn.init.uniform_(self.decoder[-1].weight, -0.1, 0.1)
        nn.init.zeros_(self.decoder[-1].bias)

    def forward(self, tokens, task, mask=None, cells=None, n_out=None):
        """tokens (B, L, 9), task (B, k) (or (1, k): one task obs for every sample), mask (B, L) True
        where a cell is empty (or None) -> (B, L). ``cells`` (B, L): the grid cell of each token, for
        its position embedding (None: token j is cell j, L = G), so a sample's tokens may come in any
        order and leave out empty cells. ``n_out``: the outputs of the first ``n_out`` tokens only,
        (B, n_out): no work is done for the other tokens' outputs (they are still keys)."""
        B, L, _ = tokens.shape
        d = self.d
        nq = L if n_out is None else int(n_out)
        s = math.sqrt(d)
        if not self.attention:  # the official 'fc' model: the decoder reads embed(tokens) * sqrt(d)
            y = F.linear(tokens[:, :nq], self.embed.weight * s, self.embed.bias * s).reshape(B * nq, d)
            return self._decode(y, tokens[:, :nq], task)
        # embed(tokens) * sqrt(d) + pos, the embedding's bias taken into the position embedding
        w_in, pos = self.embed.weight * s, self.pos + self.embed.bias * s

        def embed(n):  # the first n tokens' embeddings
            return F.linear(tokens[:, :n], w_in) + (pos[:n] if cells is None else _rows(pos, cells[:, :n]))

        x = embed(L)
        a = self._attend(x, mask, nq)  # (B * nq, d)
        x = x if nq == L else embed(nq)  # the residual, recomputed: cheaper than a slice
        y = self._feed_forward(a, x.reshape(B * nq, d))
        return self._decode(y, tokens[:, :nq], task)

    def _attend(self, x, mask, nq):
        """The encoder layer's attention block on x (B, L, d), for the first ``nq`` tokens as queries:
        W_o attention(LN1(x)) + b_o, (B * nq, d) (the residual not added)."""
        enc = self.encoder
        sa = enc.self_attn
        B, L, d = x.shape
        h = F.layer_norm(x, (d,), enc.norm1.weight, enc.norm1.bias, enc.norm1.eps)
        w, b, wo, bo = sa.in_proj_weight, sa.in_proj_bias, sa.out_proj.weight, sa.out_proj.bias
        alone = None if mask is None else mask.all(-1)  # samples whose every key is masked
        if alone is not None and bool(alone.any()):
            mask = mask.masked_fill(alone[:, None], False)  # finite scores; their outputs zeroed below
        else:
            alone = None
        if not torch.is_grad_enabled() and nq == L:  # inference (the rollout): the fewest kernels
            q, k, v = F.linear(h, w, b).view(B, 1, L, 3, d).unbind(3)
            bias = (
                None if mask is None else x.new_zeros(B, 1, 1, L).masked_fill_(mask.reshape(B, 1, 1, L), float("-inf"))
            )
            a = F.scaled_dot_product_attention(q, k, v, attn_mask=bias).view(B, L, d)
        else:
            scale = d**-0.5  # the scores' scale, taken into the query projection
            q = F.linear(h if nq == L else h[:, :nq], w[:d] * scale, b[:d] * scale)
            k = F.linear(h, w[d : 2 * d])  # the key bias does not change the softmax
            v = F.linear(h, w[2 * d :])
            if alone is None:  # every query attends to a key: fold b_v into b_o
                bo = torch.addmv(bo, wo, b[2 * d :])
            else:
                v = v + b[2 * d :]
            if mask is None:
                sc = torch.bmm(q, k.transpose(1, 2))
            else:
                bias = x.new_zeros(B, 1, L).masked_fill_(mask.reshape(B, 1, L), float("-inf"))
                sc = torch.baddbmm(bias, q, k.transpose(1, 2))
            a = torch.bmm(torch.softmax(sc, -1), v)
        if alone is not None:  # as nn.MultiheadAttention: attends to nothing
            a = a * alone.logical_not().to(a.dtype)[:, None, None]
        return F.linear(a.reshape(B * nq, d), wo, bo)

    def _feed_forward(self, a, x):
        """The rest of the encoder layer (2-D tensors, not views: in-place ops stay cheap for autograd):
        x + a, then its pre-LayerNorm feed-forward block."""
        enc = self.encoder
        x = a.add_(x)
        h = F.layer_norm(x, (self.d,), enc.norm2.weight, enc.norm2.bias, enc.norm2.eps)
        return F.linear(
            F.relu_(F.linear(h, enc.linear1.weight, enc.linear1.bias)), enc.linear2.weight, enc.linear2.bias
        ).add_(x)

    def _decode(self, y, tok, task):
        """The decoder on encoder outputs y (B * n, d) of tokens tok (B, n, 9) -> (B, n): its first
        Linear as W_x y + W_[t,tok] [t, tok] + b, the narrow [task obs, token] (k + 9 numbers, not
        d + k + 9) the only concatenation."""
        d = self.d
        B, n, _ = tok.shape
        if self.task_mlp is not None:
            m = self.task_mlp
            task = F.relu(F.linear(F.relu(F.linear(task, m[0].weight, m[0].bias)), m[2].weight, m[2].bias))
        lin, last = self.decoder[0], self.decoder[2]
        w = lin.weight
        small = torch.cat([task[:, None, :].expand(B, n, -1), tok], -1).reshape(B * n, -1)
        pre = torch.addmm(F.linear(small, w[:, d:], lin.bias), y, w[:, :d].t())
        hid = torch.tanh_(pre) if self.out == "tanh" else F.relu_(pre)
        return OUTPUTS[self.out](F.linear(hid, last.weight, last.bias).view(B, n))

    def attention_weights(self, tokens, mask=None):
        """(B, G, G) the encoder's attention matrix (rows: queries) for these tokens."""
        if not self.attention:
            raise ValueError("this policy has no attention (CuCo-NAT)")
        x = self.embed(tokens) * math.sqrt(self.d) + self.pos[None]
        h = self.encoder.norm1(x)
        _, w = self.encoder.self_attn(h, h, h, key_padding_mask=mask, need_weights=True)
        return w


class CuCoPolicy(nn.Module):
    """The design and control policies and the critic, behind PPO's act / evaluate / value interface.

    :meth:`evaluate` (PPO's update) runs each network on the samples and tokens whose outputs it uses:
    the NCA and the design critic on the design samples, the actor on the actuators and the critic on
    the voxels of the control samples (see :class:`TokenNet` and :meth:`_compact`); the two phases'
    results are put back in the minibatch's order with one permutation, not written into zeroed
    buffers. :meth:`act` computes every cell's mean, as the actions hold one per cell.
    """

    # (the defaults of token_order and action_map are those of controller files written before they
    # were settings; CuCo's config passes the official ones)
    def __init__(
        self,
        size: int,
        task_dim: int,
        attention: bool = True,
        learn_std: bool = False,
        task_mlp: bool = False,
        init_std: float = 0.2,
        design_policy: str = "nca",
        value_head: str = "relu",
        token_order: str = "grid",
        action_map: str = "own_cell",
    ):
        super().__init__()
        G = size * size
        self.size, self.task_dim = size, task_dim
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
        if design_policy not in ("nca", "cppn"):
            raise ValueError(f"design_policy {design_policy!r} is not valid; valid: nca, cppn")
        if action_map not in ACTION_MAPS:
            raise ValueError(f"action_map {action_map!r} is not valid; valid: {', '.join(ACTION_MAPS)}")
        self.token_order, self.action_map = token_order, action_map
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
        """(indices of the design samples, indices of the control samples)."""
        d = obs["phase"][:, 0] > 0.5
        return d.nonzero()[:, 0], d.logical_not().nonzero()[:, 0]

    def _design_dist(self, design):
        return Categorical(logits=self.nca(design), validate_args=False)

    def _design_value(self, design):
        # the official design critic reads the type ids divided by 3 (the NCA reads them raw), the task
        # obs set to zero: one zero row, broadcast over the samples
        return self.critic(design / 3.0, design.new_zeros(1, self.task_dim), None).mean(-1)

    def _control(self, obs, idx, n_design):
        """The control samples' observations (``idx`` of the batch; all of it when ``n_design`` is 0)
        and whether their outputs go back to their tokens' cells (``action_map="own_cell"`` under a
        token order that is not the grid's): then :meth:`_to_tokens` / :meth:`_to_cells` move actions
        between the cells' order and the outputs'."""
        o = obs if n_design == 0 else {k: obs[k][idx] for k in CONTROL_KEYS if k in obs}
        return o, self.action_map == "own_cell" and "cells" in o

    @staticmethod
    def _to_tokens(x, o):
        """(B, G) per grid cell -> per output (output k belongs to the token of cell ``cells[k]``)."""
        return x.gather(1, o["cells"].long())

    @staticmethod
    def _to_cells(x, o):
        return torch.empty_like(x).scatter_(1, o["cells"].long(), x)

    @staticmethod
    def _compact(tokens, mask, act_mask):
        """The control samples' tokens reordered per sample: those whose output drives an actuator,
        its other voxels, then its empty cells (each in sequence order), cut after the last voxel or
        used output of any sample. Returns (tokens, mask, cells (B, L) the tokens' places in the
        sequence, the most used outputs any sample has). (Under the official action map a used output
        can be an empty cell's padding token.)"""
        act = act_mask.bool()
        key = torch.where(act, 0, 1 + mask.to(torch.int8)).to(torch.int8)
        order = key.argsort(dim=1, stable=True)
        L = max(int((key < 2).sum(-1).max()), 1)
        cells = order[:, :L]
        tokens = tokens.gather(1, cells[..., None].expand(-1, -1, tokens.shape[-1]))
        return tokens, mask.gather(1, cells), cells, int(act.sum(-1).max())

    def _control_value(self, tokens, task, mask, cells=None):
        """The mean of the per-voxel values over the non-empty cells."""
        v = self.critic(tokens, task, mask, cells)
        keep = mask.logical_not().to(v.dtype)
        return (v * keep).sum(-1) / keep.sum(-1).clamp(min=1.0)

    def _gauss_logp(self, x, mean, act_mask):
        ls = self.log_std
        lp = -0.5 * ((x - mean) / ls.exp()) ** 2 - ls - LOG_SQRT_2PI
        return (lp * act_mask).sum(-1)

    @staticmethod
    def _cat(parts, inv):
        """The design and control samples' results (in that order) back in the minibatch's order."""
        return parts[0] if len(parts) == 1 else _rows(torch.cat(parts), inv)

    # ------------------------------------------------------------------ PPO's interface
    def act(self, obs, deterministic: bool = False):
        di, ci = self._split(obs)
        B, G = obs["design"].shape[:2]
        actions, logps, values = [], [], []
        if len(di):
            design = obs["design"] if len(ci) == 0 else obs["design"][di]
            dist = self._design_dist(design)
            types = dist.probs.argmax(-1) if deterministic else dist.sample()
            actions.append(types.float())
            logps.append(dist.log_prob(types).sum(-1))
            values.append(self._design_value(design))
        if len(ci):
            o, remap = self._control(obs, ci, len(di))
            mask = o["mask"].bool()
            mean = self.actor(o["tokens"], o["task"], mask)
            a = mean if deterministic else mean + self.log_std.exp() * torch.randn_like(mean)
            am = o["act_mask"].float()
            logps.append(self._gauss_logp(a, mean, self._to_tokens(am, o) if remap else am))
            actions.append(self._to_cells(a, o) if remap else a)
            keep = mask.logical_not().to(mean.dtype)
            v = self.critic(o["tokens"], o["task"], mask)
            values.append((v * keep).sum(-1) / keep.sum(-1).clamp(min=1.0))
        inv = torch.cat([di, ci]).argsort() if len(di) and len(ci) else None
        return self._cat(actions, inv), self._cat(logps, inv), self._cat(values, inv)

    def evaluate(self, obs, action):
        di, ci = self._split(obs)
        logps, ents, values = [], [], []
        if len(di):
            design = obs["design"] if len(ci) == 0 else obs["design"][di]
            dist = self._design_dist(design)
            types = (action if len(ci) == 0 else action[di]).round().long().clamp(0, 4)
            logps.append(dist.log_prob(types).sum(-1))
            ents.append(dist.entropy().sum(-1))
            values.append(self._design_value(design))
        if len(ci):
            o, remap = self._control(obs, ci, len(di))
            a = action if len(di) == 0 else action[ci]
            am = o["act_mask"].float()
            if remap:
                a, am = self._to_tokens(a, o), self._to_tokens(am, o)
            tokens, mask, cells, n_act = self._compact(o["tokens"], o["mask"].bool(), am)
            # the actor's mean only where it drives an actuator (elsewhere its log-probability is
            # masked), the critic's value only at the voxels
            if n_act:
                sel = cells[:, :n_act]
                mean = self.actor(tokens, o["task"], mask, cells, n_out=n_act)
                ls = _rows(self.log_std, sel)
                lp = -0.5 * ((a.gather(1, sel) - mean) / ls.exp()) ** 2 - ls - LOG_SQRT_2PI
                logps.append((lp * am.gather(1, sel)).sum(-1))
            else:
                logps.append(am.new_zeros(len(ci)))
            ents.append(((0.5 + LOG_SQRT_2PI + self.log_std) * am).sum(-1))
            values.append(self._control_value(tokens, o["task"], mask, cells))
        inv = torch.cat([di, ci]).argsort() if len(di) and len(ci) else None
        return self._cat(logps, inv), self._cat(ents, inv), self._cat(values, inv)

    def value(self, obs):
        di, ci = self._split(obs)
        values = []
        if len(di):
            values.append(self._design_value(obs["design"] if len(ci) == 0 else obs["design"][di]))
        if len(ci):
            o, remap = self._control(obs, ci, len(di))
            am = self._to_tokens(o["act_mask"], o) if remap else o["act_mask"]
            tokens, mask, cells, _ = self._compact(o["tokens"], o["mask"].bool(), am)
            values.append(self._control_value(tokens, o["task"], mask, cells))
        inv = torch.cat([di, ci]).argsort() if len(di) and len(ci) else None
        return self._cat(values, inv)
