"""Generalised advantage estimation, with a choice of what a time-limit cut means.

At a true termination the next value is 0; elsewhere it is the value of the next observation, and the
recursion never crosses an episode boundary. At a time-limit cut (truncation) ``time_limit`` decides:

- ``"terminal"``: the cut is a termination (next value 0). EvoGym 1.0's PPO (pytorch-a2c-ppo-acktr
  run without ``use_proper_time_limits``), which trained the paper's baselines' controllers;
- ``"zero"``: the cut step's advantage is 0 and its return its own value, V(s_t). CuCo's official
  buffer (``timeout`` = 0 at a cut multiplies the step's TD error by 0);
- ``"bootstrap"``: the next value is the value of the cut episode's final observation, V(s_T),
  because the episode could have gone on: the correct estimator of a cut episode's return, and
  cuco-bench's correction of both official codes (the ``+corrected`` variants).
"""

from __future__ import annotations

import numpy as np
from numba import njit

TIME_LIMITS = ("bootstrap", "zero", "terminal")


@njit(cache=True)
def _gae(rewards, values, next_values, terminated, truncated, gamma, lam, mode, adv):
    # mode: 0 bootstrap, 1 zero, 2 terminal (TIME_LIMITS' order)
    T, N = rewards.shape
    for n in range(N):
        last = 0.0
        for t in range(T - 1, -1, -1):
            cut = truncated[t, n] and not terminated[t, n]
            end = terminated[t, n] or (cut and mode == 2)
            nv = 0.0 if end else next_values[t, n]
            delta = rewards[t, n] + gamma * nv - values[t, n]
            if terminated[t, n] or truncated[t, n]:
                last = 0.0
            if cut and mode == 1:
                delta = 0.0
            last = delta + gamma * lam * last
            adv[t, n] = last


def compute_gae(
    rewards, values, next_values, terminated, truncated, gamma: float, lam: float, time_limit: str = "bootstrap"
):
    """Advantages and returns for a rollout of T steps x N envs.

    ``values[t]`` = V(s_t); ``next_values[t]`` = V of the observation that followed step t (for a
    truncated step: of that episode's final observation, read only with ``time_limit="bootstrap"``;
    its value at a termination is ignored). ``time_limit``: see the module docstring.
    """
    if time_limit not in TIME_LIMITS:
        raise ValueError(f"time_limit {time_limit!r} is not valid; valid: {', '.join(TIME_LIMITS)}")
    rewards = np.ascontiguousarray(rewards, dtype=np.float64)
    values = np.ascontiguousarray(values, dtype=np.float64)
    adv = np.zeros_like(rewards)
    _gae(
        rewards,
        values,
        np.ascontiguousarray(next_values, dtype=np.float64),
        np.ascontiguousarray(terminated, dtype=np.bool_),
        np.ascontiguousarray(truncated, dtype=np.bool_),
        float(gamma),
        float(lam),
        TIME_LIMITS.index(time_limit),
        adv,
    )
    return adv, adv + values


def normalise_advantages(adv, eps: float = 1e-5):
    """Advantages scaled to mean 0 and standard deviation 1 over the whole rollout (torch's unbiased
    std, eps 1e-5), once per update, as EvoGym's and CuCo's PPO do, not per minibatch."""
    return (adv - adv.mean()) / (adv.std() + eps)
