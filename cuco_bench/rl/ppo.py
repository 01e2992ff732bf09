"""PPO over the native vector env, for any policy with the interface of :mod:`cuco_bench.rl.policy`.

Reads top to bottom like the algorithm: collect a rollout (with observation and reward
normalisation), compute GAE (a time-limit cut as ``time_limit`` says, :mod:`cuco_bench.rl.gae`), then
several epochs of minibatch updates of the clipped surrogate, the clipped value loss and the entropy bonus, with gradient-norm
clipping and Adam under a linearly decaying learning rate.
"""

from __future__ import annotations

import time
import typing
from dataclasses import dataclass, field

import numpy as np
import torch
from torch import nn

from ..settings import Settings
from . import gae
from .device import resolve_device
from .gae import compute_gae
from .normalize import ObsNormalizer, RewardNormalizer


@dataclass
class PPOConfig(Settings):
    """The settings of PPO's iteration (rollout and update; defaults: EvoGym's inner loop for the
    baselines, docs/design.md "Algorithms"). How many iterations to run and when to evaluate is the caller's
    (:class:`~cuco_bench.rl.controller.ControllerConfig`, CuCo's config)."""

    num_envs: int = 4  # parallel envs in the rollout
    num_steps: int = 128  # steps per env per rollout
    epochs: int = 4  # passes over each rollout
    minibatches: int = 4  # minibatches per epoch
    lr: float = 2.5e-4  # Adam learning rate at the start
    lr_decay_updates: int = 19531  # lr falls linearly to 0 over this many updates (EvoGym's horizon)
    adam_eps: float = 1e-5  # Adam's epsilon
    gamma: float = 0.99  # discount factor
    gae_lambda: float = 0.95  # GAE's lambda
    clip_coef: float = 0.1  # surrogate clipping
    clip_value_loss: bool = True  # clip the value update around the old values
    vf_coef: float = 0.5  # weight of the value loss
    ent_coef: float = 0.01  # weight of the entropy bonus
    max_grad_norm: float = 0.5  # gradients clipped to this norm
    norm_obs: bool = True  # running normalisation of the observations
    norm_reward: bool = True  # running normalisation of the rewards (by the return's std)
    norm_clip: float = 10.0  # clip of normalised observations and rewards
    # what a time-limit cut is to GAE (cuco_bench.rl.gae): "terminal" as EvoGym 1.0's PPO, which trained
    # the paper's baselines; "bootstrap" (V of the cut episode's final observation) is the correction
    time_limit: str = "terminal"

    LIMITS: typing.ClassVar[dict] = {
        "num_envs": (1, None),
        "num_steps": (1, None),
        "epochs": (1, None),
        "minibatches": (1, None),
        "lr": (0.0, None),
        "lr_decay_updates": (1, None),
        "adam_eps": (0.0, None),
        "gamma": (0.0, 1.0),
        "gae_lambda": (0.0, 1.0),
        "clip_coef": (0.0, None),
        "vf_coef": (0.0, None),
        "ent_coef": (0.0, None),
        "max_grad_norm": (0.0, None),
        "norm_clip": (0.0, None),
    }
    CHOICES: typing.ClassVar[dict] = {"time_limit": gae.TIME_LIMITS}

    @property
    def batch_size(self) -> int:
        return self.num_envs * self.num_steps

    @property
    def minibatch_size(self) -> int:
        return self.batch_size // self.minibatches


def _zeros_like_obs(obs, T):
    if isinstance(obs, dict):
        return {k: np.zeros((T,) + v.shape, dtype=v.dtype) for k, v in obs.items()}
    return np.zeros((T,) + obs.shape, dtype=np.float32)


def _put(buf, t, obs):
    if isinstance(buf, dict):
        for k in buf:
            buf[k][t] = obs[k]
    else:
        buf[t] = obs


def to_torch(obs, device=None):
    if isinstance(obs, dict):
        return {k: torch.as_tensor(v, device=device) for k, v in obs.items()}
    return torch.as_tensor(obs, device=device)


def to_numpy(x: torch.Tensor) -> np.ndarray:
    return x.detach().cpu().numpy()


def _flat(buf, idx=None):
    """Merge the (T, N) leading dims of a buffer; optionally take rows ``idx``."""
    if isinstance(buf, dict):
        return {k: _flat(v, idx) for k, v in buf.items()}
    out = buf.reshape((buf.shape[0] * buf.shape[1],) + buf.shape[2:])  # (not -1: a task part may be empty)
    return out if idx is None else out[idx]


@dataclass
class Timings:
    """Seconds spent in each part of training (the simulator kernel is part of ``env``)."""

    sim: float = 0.0
    env: float = 0.0
    policy: float = 0.0
    update: float = 0.0
    other: float = 0.0
    steps: int = 0
    extra: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        total = self.env + self.policy + self.update + self.other
        return {
            "env_steps": self.steps,
            "seconds": total,
            "env_steps_per_s": self.steps / max(total, 1e-9),
            "simulation_s": self.sim,
            "env_overhead_s": self.env - self.sim,
            "policy_inference_s": self.policy,
            "update_s": self.update,
            "other_s": self.other,
        }


class PPO:
    """PPO on ``env`` (a :class:`cuco_bench.envs.VoxelVectorEnv`) for ``policy``.

    ``obs_norm`` defaults to a running normaliser of the (array) observation; pass your own callable
    ``obs_norm(obs, update) -> obs`` for other observation kinds, or ``None`` with ``cfg.norm_obs=False``.
    ``device``: where the policy, its rollout inference and the update run (:mod:`cuco_bench.rl.device`);
    the policy is moved there. The minibatch permutations come from torch's CPU generator on any device.
    """

    def __init__(self, env, policy: nn.Module, cfg: PPOConfig, seed: int = 0, obs_norm=None, device="cpu"):
        self.device = resolve_device(device)
        self.env, self.policy, self.cfg = env, policy.to(self.device), cfg
        torch.manual_seed(seed)
        self.optimizer = torch.optim.Adam(policy.parameters(), lr=cfg.lr, eps=cfg.adam_eps, foreach=True)
        if obs_norm is None and cfg.norm_obs:
            obs_norm = ObsNormalizer(env.single_observation_space.shape, clip=cfg.norm_clip)
        self.obs_norm = obs_norm
        self.rew_norm = RewardNormalizer(env.num_envs, cfg.gamma, clip=cfg.norm_clip) if cfg.norm_reward else None
        self.update_idx = 0
        self.timings = Timings()
        raw, _ = env.reset(seed=seed)
        self.next_obs = self._norm(raw, update=True)
        self.ep_return = np.zeros(env.num_envs)
        self.ep_len = np.zeros(env.num_envs, dtype=np.int64)
        self.finished = []  # (return, length) of episodes that ended during training

    def _norm(self, obs, update: bool):
        return self.obs_norm(obs, update=update) if self.obs_norm is not None else obs

    def set_lr(self) -> float:
        frac = max(1.0 - self.update_idx / self.cfg.lr_decay_updates, 0.0)
        lr = frac * self.cfg.lr
        for g in self.optimizer.param_groups:
            g["lr"] = lr
        return lr

    # ------------------------------------------------------------------ rollout
    def collect(self) -> dict:
        cfg, env, tm = self.cfg, self.env, self.timings
        T, N = cfg.num_steps, env.num_envs
        obs_buf = _zeros_like_obs(self.next_obs, T)
        act_buf = np.zeros((T, N) + env.single_action_space.shape, dtype=np.float32)
        logp_buf, val_buf, rew_buf, nval_buf = (np.zeros((T, N), dtype=np.float32) for _ in range(4))
        term_buf, trunc_buf = np.zeros((T, N), dtype=bool), np.zeros((T, N), dtype=bool)
        sim = env.batch.sim
        fast = getattr(self.policy, "act_np", None) if not isinstance(self.next_obs, dict) else None
        dev = self.device
        bootstrap = cfg.time_limit == "bootstrap"  # otherwise a cut's final observation is never valued
        for t in range(T):
            t0 = time.perf_counter()
            _put(obs_buf, t, self.next_obs)
            if fast is not None:
                action, logp, value = fast(self.next_obs)
            else:
                with torch.inference_mode():
                    action, logp, value = (to_numpy(x) for x in self.policy.act(to_torch(self.next_obs, dev)))
            t1 = time.perf_counter()
            k0 = sim.kernel_seconds
            raw, reward, term, trunc, info = env.step(action)
            t2 = time.perf_counter()
            tm.sim += sim.kernel_seconds - k0
            self.ep_return += reward
            self.ep_len += 1
            done = term | trunc
            for i in np.flatnonzero(done):
                self.finished.append((float(self.ep_return[i]), int(self.ep_len[i])))
            self.ep_return[done], self.ep_len[done] = 0.0, 0
            r = self.rew_norm(reward, done) if self.rew_norm is not None else reward
            self.next_obs = self._norm(raw, update=True)
            act_buf[t], logp_buf[t], val_buf[t], rew_buf[t] = action, logp, value, r
            term_buf[t], trunc_buf[t] = term, trunc
            t3 = time.perf_counter()
            if (
                bootstrap and trunc.any()
            ):  # a time-limit cut: bootstrap from the value of the episode's final observation
                idx = np.flatnonzero(trunc)
                final = self._norm(self._stack([info["final_obs"][i] for i in idx]), update=False)
                with torch.inference_mode():
                    nval_buf[t, idx] = to_numpy(self.policy.value(to_torch(final, dev)))
            tm.policy += (t1 - t0) + (time.perf_counter() - t3)
            tm.env += t2 - t1
            tm.other += t3 - t2
        # elsewhere the value that follows step t is that of the observation at t + 1
        t0 = time.perf_counter()
        with torch.inference_mode():
            last = to_numpy(self.policy.value(to_torch(self.next_obs, dev)))
        following = np.concatenate([val_buf[1:], last[None]], axis=0)
        nval_buf = np.where(trunc_buf, nval_buf, following)
        tm.policy += time.perf_counter() - t0
        tm.steps += T * N
        return {
            "obs": obs_buf,
            "actions": act_buf,
            "logprobs": logp_buf,
            "values": val_buf,
            "rewards": rew_buf,
            "next_values": nval_buf,
            "terminated": term_buf,
            "truncated": trunc_buf,
        }

    @staticmethod
    def _stack(items):
        if isinstance(items[0], dict):
            return {k: np.stack([it[k] for it in items]) for k in items[0]}
        return np.stack(items)

    # ------------------------------------------------------------------ update
    def update(self, ro: dict) -> dict:
        cfg = self.cfg
        t0 = time.perf_counter()
        adv, ret = compute_gae(
            ro["rewards"],
            ro["values"],
            ro["next_values"],
            ro["terminated"],
            ro["truncated"],
            cfg.gamma,
            cfg.gae_lambda,
            cfg.time_limit,
        )
        dev = self.device
        b_obs = to_torch(_flat(ro["obs"]), dev)
        b_act = torch.as_tensor(_flat(ro["actions"]), device=dev)
        b_logp = torch.as_tensor(_flat(ro["logprobs"]), device=dev)
        b_adv = torch.as_tensor(_flat(adv), dtype=torch.float32, device=dev)
        b_adv = gae.normalise_advantages(b_adv)  # once over the whole rollout, as both official implementations
        b_ret = torch.as_tensor(_flat(ret), dtype=torch.float32, device=dev)
        b_val = torch.as_tensor(_flat(ro["values"]), device=dev)
        n = len(b_act)
        mb = max(n // cfg.minibatches, 1)
        clipfracs, stats = [], {}
        for _ in range(cfg.epochs):
            perm = torch.randperm(n).to(dev)  # the CPU generator: the same draws on any device
            for start in range(0, n, mb):
                mb_inds = perm[start : start + mb]
                mb_obs = {k: v[mb_inds] for k, v in b_obs.items()} if isinstance(b_obs, dict) else b_obs[mb_inds]
                new_logp, entropy, new_val = self.policy.evaluate(mb_obs, b_act[mb_inds])
                logratio = new_logp - b_logp[mb_inds]
                ratio = logratio.exp()
                with torch.no_grad():
                    approx_kl = ((ratio - 1) - logratio).mean()
                    clipfracs.append(((ratio - 1.0).abs() > cfg.clip_coef).float().mean())
                mb_adv = b_adv[mb_inds]
                pg_loss = torch.max(
                    -mb_adv * ratio, -mb_adv * torch.clamp(ratio, 1 - cfg.clip_coef, 1 + cfg.clip_coef)
                ).mean()
                if cfg.clip_value_loss:
                    v_clipped = b_val[mb_inds] + torch.clamp(new_val - b_val[mb_inds], -cfg.clip_coef, cfg.clip_coef)
                    v_loss = 0.5 * torch.max((new_val - b_ret[mb_inds]) ** 2, (v_clipped - b_ret[mb_inds]) ** 2).mean()
                else:
                    v_loss = 0.5 * ((new_val - b_ret[mb_inds]) ** 2).mean()
                ent = entropy.mean()
                loss = pg_loss - cfg.ent_coef * ent + cfg.vf_coef * v_loss
                self.optimizer.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(self.policy.parameters(), cfg.max_grad_norm, foreach=True)
                self.optimizer.step()
        stats = {
            "pg_loss": pg_loss.item(),
            "v_loss": v_loss.item(),
            "entropy": ent.item(),
            "approx_kl": approx_kl.item(),
            "clipfrac": torch.stack(clipfracs).mean().item(),
        }
        self.timings.update += time.perf_counter() - t0
        return stats

    def iteration(self) -> dict:
        """One policy iteration: a rollout and an update. Returns its statistics."""
        lr = self.set_lr()
        ro = self.collect()
        stats = self.update(ro)
        self.update_idx += 1
        return {"update": self.update_idx, "lr": lr, **stats}

    # the episodes kept in a checkpoint: enough for every running mean of recent returns read from them
    KEEP_FINISHED = 100

    def state_dict(self) -> dict:
        """Everything the next iteration depends on, as tensors and plain containers (safe to load with
        ``weights_only=True``): weights, optimiser, normalisers, the schedule, and the rollout's position
        (the normalised next observation, the running episodes). The env's own state is the env's."""
        return {
            "policy": self.policy.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "obs_norm": plain(self.obs_norm.state_dict()) if self.obs_norm is not None else None,
            "rew_norm": plain(self.rew_norm.state_dict()) if self.rew_norm is not None else None,
            "update_idx": self.update_idx,
            "next_obs": plain(self.next_obs),
            "ep_return": plain(self.ep_return),
            "ep_len": plain(self.ep_len),
            "finished": [tuple(f) for f in self.finished[-self.KEEP_FINISHED :]],
        }

    def load_state_dict(self, d: dict) -> None:
        self.policy.load_state_dict(d["policy"])
        self.optimizer.load_state_dict(d["optimizer"])
        if self.obs_norm is not None and d["obs_norm"] is not None:
            self.obs_norm.load_state_dict(unplain(d["obs_norm"]))
        if self.rew_norm is not None and d["rew_norm"] is not None:
            self.rew_norm.load_state_dict(unplain(d["rew_norm"]))
        self.update_idx = int(d["update_idx"])
        if "next_obs" in d:
            self.next_obs = unplain(d["next_obs"])
            self.ep_return, self.ep_len = unplain(d["ep_return"]), unplain(d["ep_len"])
            self.finished = [tuple(f) for f in d["finished"]]


def plain(x):
    """``x`` with every numpy array as a tensor (same dtype and values) and numpy scalars as Python
    numbers, so that ``torch.load(..., weights_only=True)`` reads it back."""
    if isinstance(x, dict):
        return {k: plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return type(x)(plain(v) for v in x)
    if isinstance(x, np.ndarray):
        return torch.from_numpy(np.ascontiguousarray(x).copy())
    if isinstance(x, np.generic):
        return x.item()
    return x


def unplain(x):
    """The inverse of :func:`plain`: tensors back to numpy arrays."""
    if isinstance(x, dict):
        return {k: unplain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return type(x)(unplain(v) for v in x)
    if isinstance(x, torch.Tensor):
        return x.cpu().numpy().copy()
    return x
