"""The policy interface PPO trains, and the population baselines' MLP actor-critic.

Any ``torch.nn.Module`` with these three methods (and, optionally, ``act_np(obs_array) -> numpy
(action, log_prob, value)``, a sampling fast path for rollouts) can be trained by :class:`cuco_bench.rl.ppo.PPO`
(CuCo's transformer and NCA policies implement the same interface):

- ``act(obs, deterministic=False) -> (action, log_prob, value)``: sample (or take the mean action);
- ``evaluate(obs, action) -> (log_prob, entropy, value)``: for the PPO loss;
- ``value(obs) -> value``.

``obs`` is a float tensor (N, ...) or a dict of tensors; ``log_prob``, ``entropy`` and ``value`` have
shape (N,).
"""

from __future__ import annotations

import math

import numpy as np
import torch
from torch import nn

LOG_SQRT_2PI = 0.5 * math.log(2 * math.pi)
ACTOR_OUT_GAIN = 1.0  # EvoGym's DiagGaussian.fc_mean: orthogonal, gain 1
CRITIC_OUT_GAIN = math.sqrt(2)  # EvoGym's MLPBase.critic_linear: orthogonal, gain sqrt(2)


def gaussian_log_prob(x, mean, log_std):
    """Log-density of a diagonal Gaussian, summed over the last axis (torch.distributions.Normal's
    formula, without its per-call overhead on the rollout's small tensors)."""
    return (-0.5 * ((x - mean) / log_std.exp()) ** 2 - log_std - LOG_SQRT_2PI).sum(-1)


def gaussian_entropy(log_std):
    return (0.5 + LOG_SQRT_2PI + log_std).sum(-1)


def layer_init(layer: nn.Linear, std: float = math.sqrt(2), bias: float = 0.0) -> nn.Linear:
    nn.init.orthogonal_(layer.weight, std)
    nn.init.constant_(layer.bias, bias)
    return layer


def mlp(n_in: int, n_out: int, hidden: int, out_std: float) -> nn.Sequential:
    return nn.Sequential(
        layer_init(nn.Linear(n_in, hidden)),
        nn.Tanh(),
        layer_init(nn.Linear(hidden, hidden)),
        nn.Tanh(),
        layer_init(nn.Linear(hidden, n_out), std=out_std),
    )


def run_mlp(net: nn.Sequential, x):
    """``net(x)`` for our Linear-Tanh stacks, calling the kernels directly: on the rollout's tiny
    batches the per-module call overhead of ``nn.Module`` costs as much as the arithmetic."""
    for layer in net:
        x = torch.tanh(x) if isinstance(layer, nn.Tanh) else torch.nn.functional.linear(x, layer.weight, layer.bias)
    return x


def _np_mlp(w: dict, name: str, x: np.ndarray, n_layers: int) -> np.ndarray:
    for i in range(0, n_layers, 2):
        x = x @ w[f"{name}.{i}.weight"].T + w[f"{name}.{i}.bias"]
        if i + 1 < n_layers:
            x = np.tanh(x)
    return x


class MLPActorCritic(nn.Module):
    """Separate actor and critic MLPs (2 x 64, tanh) and a learnable state-independent log-std starting
    at 0: EvoGym's baseline controller (its ``a2c_ppo_acktr`` ``MLPBase`` and ``DiagGaussian``), on the
    flat observation. Initialisation as there: orthogonal weights, zero biases; gain sqrt(2) for the
    hidden layers and the critic's output layer, gain 1 for the actor's output (the Gaussian's mean)."""

    def __init__(self, obs_dim: int, act_dim: int, hidden: int = 64, init_log_std: float = 0.0):
        super().__init__()
        self.obs_dim, self.act_dim, self.hidden = int(obs_dim), int(act_dim), int(hidden)
        self.actor = mlp(obs_dim, act_dim, hidden, out_std=ACTOR_OUT_GAIN)
        self.critic = mlp(obs_dim, 1, hidden, out_std=CRITIC_OUT_GAIN)
        self.log_std = nn.Parameter(torch.full((act_dim,), float(init_log_std)))
        self._np, self._np_key, self._named = None, None, None

    def act(self, obs, deterministic: bool = False):
        mean = run_mlp(self.actor, obs)
        value = run_mlp(self.critic, obs).squeeze(-1)
        if deterministic:
            return mean, (-self.log_std - LOG_SQRT_2PI).sum(-1).expand(mean.shape[0]), value
        noise = torch.randn_like(mean)
        logp = (-0.5 * noise * noise - self.log_std - LOG_SQRT_2PI).sum(-1)
        return mean + self.log_std.exp() * noise, logp, value

    def evaluate(self, obs, action):
        mean = run_mlp(self.actor, obs)
        entropy = gaussian_entropy(self.log_std).expand(mean.shape[0])
        return gaussian_log_prob(action, mean, self.log_std), entropy, run_mlp(self.critic, obs).squeeze(-1)

    def value(self, obs):
        return run_mlp(self.critic, obs).squeeze(-1)

    def act_np(self, obs: np.ndarray):
        """:meth:`act` (sampling) for a numpy batch, without autograd: the rollout's fast path.

        The weights are mirrored into numpy once per optimiser step (tracked by the parameters'
        version counters); the noise comes from torch's generator, so seeding torch seeds this too.
        """
        if self._named is None:
            self._named = list(self.named_parameters())
        key = tuple(p._version for _, p in self._named)
        if self._np_key != key:
            self._np = {n: p.detach().cpu().numpy().copy() for n, p in self._named}
            self._np_key = key
        w = self._np
        mean = _np_mlp(w, "actor", obs, len(self.actor))
        value = _np_mlp(w, "critic", obs, len(self.critic))[:, 0]
        noise = torch.randn(mean.shape).numpy()
        log_std = w["log_std"]
        logp = (-0.5 * noise * noise - log_std - LOG_SQRT_2PI).sum(-1)
        return mean + np.exp(log_std) * noise, logp, value

    def spec(self) -> dict:
        """What rebuilds this module: ``MLPActorCritic(**spec)``."""
        return {"obs_dim": self.obs_dim, "act_dim": self.act_dim, "hidden": self.hidden}
