"""Running normalisation of observations and rewards (as OpenAI baselines' VecNormalize, which
EvoGym's and CuCo's PPO use): observations by running mean and variance, rewards by the running
standard deviation of the discounted return; both clipped to +-clip."""

from __future__ import annotations

import numpy as np


class RunningMeanStd:
    """Mean and variance of a stream of batches (Chan et al.'s parallel update)."""

    def __init__(self, shape=(), epsilon: float = 1e-4):
        self.mean = np.zeros(shape, dtype=np.float64)
        self.var = np.ones(shape, dtype=np.float64)
        self.count = float(epsilon)

    def update(self, x: np.ndarray) -> None:
        x = np.asarray(x, dtype=np.float64)
        b_count = x.shape[0]
        if b_count == 0:
            return
        b_mean = x.sum(axis=0) / b_count
        d = x - b_mean
        b_var = (d * d).sum(axis=0) / b_count
        delta = b_mean - self.mean
        total = self.count + b_count
        self.mean = self.mean + delta * b_count / total
        m2 = self.var * self.count + b_var * b_count + delta**2 * self.count * b_count / total
        self.var = m2 / total
        self.count = total

    def state_dict(self) -> dict:
        return {"mean": self.mean.copy(), "var": self.var.copy(), "count": self.count}

    def load_state_dict(self, d: dict) -> None:
        self.mean, self.var, self.count = (
            np.array(d["mean"], dtype=np.float64),
            np.array(d["var"], dtype=np.float64),
            float(d["count"]),
        )


class ObsNormalizer:
    """(obs - mean) / sqrt(var + eps), clipped; statistics updated only when ``update=True``."""

    def __init__(self, shape, clip: float = 10.0, epsilon: float = 1e-8):
        self.rms = RunningMeanStd(shape)
        self.clip, self.epsilon = clip, epsilon

    def __call__(self, obs: np.ndarray, update: bool = False) -> np.ndarray:
        if update:
            self.rms.update(obs)
        out = (obs - self.rms.mean) / np.sqrt(self.rms.var + self.epsilon)
        return np.clip(out, -self.clip, self.clip).astype(np.float32)

    def state_dict(self) -> dict:
        return self.rms.state_dict()

    def load_state_dict(self, d: dict) -> None:
        self.rms.load_state_dict(d)


class RewardNormalizer:
    """r / sqrt(var(discounted return) + eps), clipped; the return restarts where an episode ends."""

    def __init__(self, num_envs: int, gamma: float, clip: float = 10.0, epsilon: float = 1e-8):
        self.rms = RunningMeanStd(())
        self.ret = np.zeros(num_envs, dtype=np.float64)
        self.gamma, self.clip, self.epsilon = gamma, clip, epsilon

    def __call__(self, reward: np.ndarray, done: np.ndarray) -> np.ndarray:
        self.ret = self.ret * self.gamma + reward
        self.rms.update(self.ret)
        out = np.clip(reward / np.sqrt(self.rms.var + self.epsilon), -self.clip, self.clip)
        self.ret[np.asarray(done, dtype=bool)] = 0.0
        return out

    def state_dict(self) -> dict:
        return {"rms": self.rms.state_dict(), "ret": self.ret.copy()}

    def load_state_dict(self, d: dict) -> None:
        self.rms.load_state_dict(d["rms"])
        self.ret = np.array(d["ret"], dtype=np.float64)
