"""Training one robot's controller with PPO: the population baselines' inner loop.

``train_controller(task, body, config, seed)`` is a pure function of its arguments (same seed and
config, same machine: same numbers), so it runs as well in a worker process or a Ray task.
"""

from __future__ import annotations

import time
import typing
from dataclasses import dataclass, field, fields, replace
from pathlib import Path

import numpy as np
import torch

from ..envs import VoxelVectorEnv, play_episode
from ..registry import resolve_task
from .normalize import ObsNormalizer
from .policy import MLPActorCritic
from .ppo import PPO, PPOConfig

def controller_config(scale: str = "paper", **overrides) -> PPOConfig:
    """The inner PPO for a scale: ``paper`` is EvoGym's (1000 updates of 4 x 128 steps, evaluation every
    50); ``small`` and ``smoke`` train for fewer updates and evaluate more often."""
    presets = {"paper": {}, "medium": {"num_updates": 400, "eval_interval": 10},
               "small": {"num_updates": 200, "eval_interval": 6}, "smoke": {"num_updates": 40, "eval_interval": 5}}
    from ..algorithm import check_scale
    check_scale(scale)
    cfg = replace(PPOConfig(), **presets[scale])
    from ..algorithm import _coerce  # the same --set parsing as the algorithms' configs
    hints = typing.get_type_hints(PPOConfig)
    for k in overrides:
        if k not in hints:
            raise ValueError(f"PPO has no setting {k!r}; valid settings: {', '.join(sorted(hints))}")
    return replace(cfg, **{k: _coerce(k, v, hints[k]) for k, v in overrides.items()})


@dataclass
class ControllerResult:
    """A trained controller and how it was trained."""

    task: str
    body: list
    fitness: float                 # best deterministic evaluation return during training
    best_update: int
    policy_spec: dict
    state_dict: dict               # policy weights at the best evaluation
    obs_norm: dict                 # observation statistics at the best evaluation
    env_steps: int                 # training steps (evaluation steps are not counted)
    eval_steps: int
    curve: list = field(default_factory=list)
    wall_time: float = 0.0
    config: dict = field(default_factory=dict)
    timings: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {f.name: getattr(self, f.name) for f in fields(self)}


def evaluate(task, body, policy, obs_norm: ObsNormalizer | None, episodes: int = 1) -> tuple[float, int]:
    """Mean return of ``episodes`` deterministic episodes (mean action), and the steps they took."""
    runs = [play_episode(task, body, MLPController(policy, obs_norm)) for _ in range(episodes)]
    return float(np.mean([r for r, _ in runs])), sum(n for _, n in runs)


def train_controller(task, body, config: PPOConfig | None = None, seed: int = 0, progress=None) -> ControllerResult:
    """Train an MLP controller for ``body`` on ``task`` with PPO; fitness = best evaluation return.

    ``progress(record)``, if given, is called after every evaluation with the curve's newest record.
    """
    cfg = config or controller_config("paper")
    cls = resolve_task(task)
    torch.set_num_threads(1)  # small networks: one thread is fastest, and reproducible
    torch.manual_seed(seed)
    np.random.seed(seed % (2 ** 32))
    env = VoxelVectorEnv(cls, [body] * cfg.num_envs)
    obs_dim = env.single_observation_space.shape[0]
    policy = MLPActorCritic(obs_dim, env.single_action_space.shape[0])
    ppo = PPO(env, policy, cfg, seed=seed)
    start = time.perf_counter()
    best, best_update, best_state, best_norm, eval_steps, curve = -np.inf, 0, None, None, 0, []
    for u in range(1, cfg.num_updates + 1):
        stats = ppo.iteration()
        if u % cfg.eval_interval == 0 or u == cfg.num_updates or u == 1:
            score, n = evaluate(cls, body, policy, ppo.obs_norm, cfg.eval_episodes)
            eval_steps += n
            recent = [r for r, _ in ppo.finished[-10:]]
            rec = {"update": u, "env_steps": env.env_steps, "eval_return": score,
                   "train_return": float(np.mean(recent)) if recent else float("nan"),
                   "wall_time": time.perf_counter() - start,
                   "env_steps_per_s": env.env_steps / max(time.perf_counter() - start, 1e-9), **stats}
            curve.append(rec)
            if score > best:
                best, best_update = score, u
                best_state = {k: v.clone() for k, v in policy.state_dict().items()}
                best_norm = ppo.obs_norm.state_dict() if ppo.obs_norm is not None else None
            if progress is not None:
                progress(rec)
    return ControllerResult(task=cls.world, body=np.asarray(body).tolist(), fitness=float(best),
                            best_update=best_update, policy_spec=policy.spec(), state_dict=best_state,
                            obs_norm=best_norm, env_steps=env.env_steps, eval_steps=eval_steps, curve=curve,
                            wall_time=time.perf_counter() - start, config=cfg.to_dict(),
                            timings=ppo.timings.as_dict())


def save_controller(result: ControllerResult, path) -> Path:
    """Write a trained controller (weights, normalisation, body, task, fitness) atomically."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    torch.save({"format": "cuco-bench-controller/1", **result.to_dict()}, tmp)
    tmp.replace(path)
    return path


def load_controller(path):
    """(policy, obs_norm, data) from a file written by :func:`save_controller`."""
    path = Path(path)
    if not path.exists():
        raise ValueError(f"controller file {str(path)!r} does not exist")
    try:
        data = torch.load(path, weights_only=False)
    except Exception as exc:
        raise ValueError(f"controller file {str(path)!r} could not be read ({exc.__class__.__name__})") from None
    if not isinstance(data, dict) or data.get("format") != "cuco-bench-controller/1":
        raise ValueError(f"{str(path)!r} is not a cuco-bench controller file")
    policy = MLPActorCritic(**data["policy_spec"])
    policy.load_state_dict(data["state_dict"])
    policy.eval()
    norm = None
    if data["obs_norm"] is not None:
        norm = ObsNormalizer(policy.obs_dim, clip=data["config"].get("norm_clip", 10.0))
        norm.load_state_dict(data["obs_norm"])
    return policy, norm, data


class MLPController:
    """A trained MLP controller as the runner tests it: ``controller(obs) -> action`` (deterministic)."""

    obs_view = "flat"

    def __init__(self, policy: MLPActorCritic, obs_norm: ObsNormalizer | None, data: dict | None = None):
        self.policy, self.obs_norm, self.data = policy, obs_norm, data or {}

    @classmethod
    def from_result(cls, result: ControllerResult) -> "MLPController":
        policy = MLPActorCritic(**result.policy_spec)
        policy.load_state_dict(result.state_dict)
        norm = None
        if result.obs_norm is not None:
            norm = ObsNormalizer(policy.obs_dim, clip=result.config.get("norm_clip", 10.0))
            norm.load_state_dict(result.obs_norm)
        return cls(policy, norm, result.to_dict())

    @classmethod
    def load(cls, path) -> "MLPController":
        policy, norm, data = load_controller(path)
        return cls(policy, norm, data)

    def __call__(self, obs):
        x = self.obs_norm(obs, update=False) if self.obs_norm is not None else obs
        with torch.no_grad():
            return self.policy.act(torch.as_tensor(x), deterministic=True)[0].numpy()

    def save(self, path) -> Path:
        return save_controller(ControllerResult(**{k: self.data[k] for k in ControllerResult.__dataclass_fields__}), path)
