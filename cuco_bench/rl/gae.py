"""Generalised advantage estimation with time limits handled correctly.

At a true termination the next value is 0; at a time-limit cut (truncation) it is the value of the
final observation of the cut episode, V(s_T), because the episode could have gone on; elsewhere it
is the value of the next observation. The recursion never crosses an episode boundary.

Departure from both official implementations, on purpose and for every method: CuCo's code gives a
time-limit cut zero advantage and EvoGym's baselines treat it as a termination; bootstrapping from
V(s_T) is the correct estimator of the return of a cut episode.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def _gae(rewards, values, next_values, terminated, truncated, gamma, lam, adv):
    T, N = rewards.shape
    for n in range(N):
        last = 0.0
        for t in range(T - 1, -1, -1):
            nv = 0.0 if terminated[t, n] else next_values[t, n]
            delta = rewards[t, n] + gamma * nv - values[t, n]
            if terminated[t, n] or truncated[t, n]:
                last = 0.0
            last = delta + gamma * lam * last
            adv[t, n] = last


def compute_gae(rewards, values, next_values, terminated, truncated, gamma: float, lam: float):
    """Advantages and returns for a rollout of T steps x N envs.

    ``values[t]`` = V(s_t); ``next_values[t]`` = V of the observation that followed step t (for a
    truncated step: of that episode's final observation; its value at a termination is ignored).
    """
    rewards = np.ascontiguousarray(rewards, dtype=np.float64)
    values = np.ascontiguousarray(values, dtype=np.float64)
    adv = np.zeros_like(rewards)
    _gae(rewards, values, np.ascontiguousarray(next_values, dtype=np.float64),
         np.ascontiguousarray(terminated, dtype=np.bool_), np.ascontiguousarray(truncated, dtype=np.bool_),
         float(gamma), float(lam), adv)
    return adv, adv + values


def normalise_advantages(adv, eps: float = 1e-5):
    """Advantages scaled to mean 0 and standard deviation 1 over the whole rollout (torch's unbiased
    std, eps 1e-5), once per update, as EvoGym's and CuCo's PPO do, not per minibatch."""
    return (adv - adv.mean()) / (adv.std() + eps)
