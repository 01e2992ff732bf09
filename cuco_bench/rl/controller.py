"""Training one robot's controller with PPO: the population baselines' inner loop.

``train_controller(task, body, config, seed)`` is a pure function of its arguments (same seed and
config, same machine: same numbers), so it runs as well in a worker process or a Ray task.
"""

from __future__ import annotations

import time
import typing
from dataclasses import MISSING, dataclass, field, fields
from pathlib import Path

import numpy as np
import torch

from ..atomic import atomic_write
from ..envs import VoxelVectorEnv, play_episode
from ..errors import UserError
from ..registry import algorithm_names, resolve_algorithm, resolve_task
from ..scales import DEFAULT_SCALE, settings
from ..store import check_format
from .normalize import ObsNormalizer
from .policy import MLPActorCritic
from .ppo import PPO, PPOConfig


@dataclass
class ControllerConfig(PPOConfig):
    """The inner PPO of the population baselines (and ``cuco-bench train``): :class:`~cuco_bench.rl.ppo.PPOConfig`,
    how many updates, and when to evaluate (see :func:`train_controller`)."""

    num_updates: int = 1001  # rollouts (policy iterations) in a training run
    eval_interval: int = 50  # deterministic evaluation every this many updates (EvoGym's rule)
    eval_episodes: int = 1  # deterministic episodes per evaluation
    final_eval: bool = False  # also evaluate after the last update (the smaller scales)

    LIMITS: typing.ClassVar[dict] = {"num_updates": (1, None), "eval_interval": (1, None), "eval_episodes": (1, None)}

    @classmethod
    def preset(cls, scale: str) -> ControllerConfig:
        """EvoGym's inner loop (updates 0..1000 of 4 x 128 steps, evaluated every 50 by EvoGym's rule) with
        the updates and evaluations of ``scale`` (:data:`cuco_bench.scales.TABLE`)."""
        s = settings(scale)
        return cls(
            num_updates=s.controller_updates,
            eval_interval=s.controller_eval_interval,
            final_eval=s.controller_final_eval,
        )


def controller_config(scale: str = DEFAULT_SCALE, **overrides) -> ControllerConfig:
    """:meth:`ControllerConfig.preset` of ``scale`` with ``overrides`` (e.g. ``num_updates=50``)."""
    return ControllerConfig.preset(scale).with_overrides(overrides)


def evaluation_due(j: int, episodes_finished: int, cfg: ControllerConfig, evaluations_so_far: int) -> bool:
    """Whether :func:`train_controller` evaluates after update ``j`` (0-indexed, so update ``j + 1``).

    EvoGym's rule (``examples/ppo/run.py``): when ``j % eval_interval == 0`` and at least two training
    episodes have finished. Besides, after the last update: always if ``cfg.final_eval`` (the smaller
    scales), and in any case if no evaluation has happened yet, so that every robot gets a fitness
    (EvoGym's would keep -inf there; at paper scale it cannot happen on our tasks: their episodes end
    within 1000 steps, so by update 51, 6528 steps per env, every env has finished several).
    """
    if j % cfg.eval_interval == 0 and episodes_finished >= 2:
        return True
    if j == cfg.num_updates - 1:
        return cfg.final_eval or evaluations_so_far == 0
    return False


@dataclass
class ControllerResult:
    """A trained controller and how it was trained."""

    task: str
    body: list
    fitness: float  # best deterministic evaluation return during training
    best_update: int
    policy_spec: dict
    state_dict: dict  # policy weights at the best evaluation
    obs_norm: dict  # observation statistics at the best evaluation
    env_steps: int  # training steps (evaluation steps are not counted)
    eval_steps: int
    curve: list = field(default_factory=list)
    wall_time: float = 0.0
    config: dict = field(default_factory=dict)
    timings: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        """The result as tensors and plain containers only (what :func:`save_controller` writes and a
        checkpoint holds: it loads with ``torch.load(..., weights_only=True)``)."""
        return {f.name: plain_data(getattr(self, f.name)) for f in fields(self)}

    @classmethod
    def from_dict(cls, d: dict) -> ControllerResult:
        """The inverse of :meth:`to_dict` (keys that are not fields, like a file's "format", are ignored)."""
        names = {f.name for f in fields(cls)}
        missing = {f.name for f in fields(cls) if f.default is MISSING and f.default_factory is MISSING} - set(d)
        if missing:
            raise ValueError(f"a trained controller needs {', '.join(sorted(missing))}")
        return cls(**{k: v for k, v in d.items() if k in names})


def plain_data(x):
    """``x`` with numpy arrays as (nested) lists and numpy scalars as Python numbers; tensors, dicts,
    lists and tuples are kept (their contents converted)."""
    if isinstance(x, torch.Tensor):
        return x
    if isinstance(x, dict):
        return {k: plain_data(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return type(x)(plain_data(v) for v in x)
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, np.generic):
        return x.item()
    return x


def evaluate(task, body, policy, obs_norm: ObsNormalizer | None, episodes: int = 1) -> tuple[float, int]:
    """Mean return of ``episodes`` deterministic episodes (mean action), and the steps they took."""
    runs = [play_episode(task, body, MLPController(policy, obs_norm)) for _ in range(episodes)]
    return float(np.mean([r for r, _ in runs])), sum(n for _, n in runs)


def train_controller(
    task, body, config: ControllerConfig | None = None, seed: int = 0, progress=None, device="cpu"
) -> ControllerResult:
    """Train an MLP controller for ``body`` on ``task`` with PPO; fitness = the best evaluation return.

    An evaluation is one deterministic episode (``eval_episodes``) of the current policy with the
    observation statistics frozen, after the updates :func:`evaluation_due` picks: at ``paper`` scale
    exactly EvoGym's loop (``examples/ppo/run.py``: updates j = 0..1000, 0-indexed, each followed by an
    evaluation when ``j % 50 == 0`` and two training episodes have finished, then its termination test
    ``j >= 1000``: updates 51, 101, ..., 951 and 1001 of 1001, and update 1 if two episodes ended within it), at
    the smaller scales the same rule with their
    ``eval_interval`` plus one evaluation after the last update; at any scale a training that the rule
    gave no evaluation is evaluated after its last update. ``progress(record)``, if given, is called
    after every evaluation with the curve's newest record. ``device``: where the policy learns (PPO's
    update and the evaluations; the rollout takes the MLP's numpy fast path on the CPU); the result's
    weights are on the CPU.
    """
    cfg = config or controller_config("paper")
    cls = resolve_task(task)
    torch.set_num_threads(1)  # small networks: one thread is fastest, and reproducible
    torch.manual_seed(seed)
    env = VoxelVectorEnv(cls, [body] * cfg.num_envs)
    obs_dim = env.single_observation_space.shape[0]
    policy = MLPActorCritic(obs_dim, env.single_action_space.shape[0])
    ppo = PPO(env, policy, cfg, seed=seed, device=device)
    start = time.perf_counter()
    best, best_update, best_state, best_norm, eval_steps, curve = -np.inf, 0, None, None, 0, []
    for j in range(cfg.num_updates):
        stats = ppo.iteration()
        if evaluation_due(j, len(ppo.finished), cfg, len(curve)):
            u = j + 1
            score, n = evaluate(cls, body, policy, ppo.obs_norm, cfg.eval_episodes)
            eval_steps += n
            recent = [r for r, _ in ppo.finished[-10:]]
            rec = plain_data(
                {
                    "update": u,
                    "env_steps": env.env_steps,
                    "eval_return": score,
                    "train_return": float(np.mean(recent)) if recent else float("nan"),
                    "train_episodes": len(ppo.finished),
                    "wall_time": time.perf_counter() - start,
                    "env_steps_per_s": env.env_steps / max(time.perf_counter() - start, 1e-9),
                    **stats,
                }
            )
            curve.append(rec)
            if score > best:
                best, best_update = score, u
                best_state = {k: v.detach().cpu().clone() for k, v in policy.state_dict().items()}
                best_norm = plain_data(ppo.obs_norm.state_dict()) if ppo.obs_norm is not None else None
            if progress is not None:
                progress(rec)
    return ControllerResult(
        task=cls.world,
        body=np.asarray(body).tolist(),
        fitness=float(best),
        best_update=best_update,
        policy_spec=policy.spec(),
        state_dict=best_state,
        obs_norm=best_norm,
        env_steps=int(env.env_steps),
        eval_steps=int(eval_steps),
        curve=curve,
        wall_time=time.perf_counter() - start,
        config=plain_data(cfg.to_dict()),
        timings=plain_data(ppo.timings.as_dict()),
    )


def train_job(task, body, config: ControllerConfig, seed: int = 0, device="cpu") -> dict:
    """One robot's training as a job of the runner's map (``ctx.map``): :func:`train_controller`'s
    :class:`ControllerResult` as plain data (its ``env_steps`` what the budget counts)."""
    return train_controller(task=task, body=body, config=config, seed=seed, device=device).to_dict()


CONTROLLER_FORMAT = "cuco-bench-controller/1"


def save_controller(result: ControllerResult, path) -> Path:
    """Write a trained controller (weights, normalisation, body, task, fitness) atomically, as tensors
    and plain containers only."""
    data = {"format": CONTROLLER_FORMAT, **result.to_dict()}
    return atomic_write(path, lambda tmp: torch.save(data, tmp))


def read_torch_file(path, what: str = "controller file"):
    """The contents of a file written by ``torch.save``, read with ``weights_only=True``: tensors and plain
    containers only, so a crafted file cannot run code. A ``UserError`` of one line naming the file
    if it is missing or cannot be read that way (not a cuco-bench file, damaged, or holding objects)."""
    path = Path(path)
    if not path.is_file():
        raise UserError(f"{what} {str(path)!r} does not exist")
    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:
        raise UserError(
            f"{what} {str(path)!r} could not be read ({exc.__class__.__name__}): it is not a "
            "cuco-bench file, or it is damaged, or it holds more than tensors and plain data"
        ) from None


def controller_from_data(data, path) -> MLPController:
    """An :class:`MLPController` from the contents of a controller file (checked: its format tag first)."""
    if isinstance(data, dict):
        check_format(data.get("format"), CONTROLLER_FORMAT, f"controller file {str(path)!r}")
    if not isinstance(data, dict) or data.get("format") != CONTROLLER_FORMAT:
        raise UserError(f"{str(path)!r} is not a cuco-bench controller file")
    try:
        result = ControllerResult.from_dict(data)
        return MLPController.from_result(result)
    except Exception as exc:
        raise UserError(
            f"controller file {str(path)!r} is damaged ({exc.__class__.__name__}: "
            f"{str(exc).splitlines()[0] if str(exc) else ''})"
        ) from None


def load_controller(path):
    """(policy, obs_norm, data) from a file written by :func:`save_controller`."""
    c = controller_from_data(read_torch_file(path), path)
    return c.policy, c.obs_norm, c.data


def load_any_controller(path):
    """A saved controller of any kind: an MLP of the baselines, or one a plugin saved (CuCo's policy),
    loaded by the ``Controller`` class of the registered algorithm whose ``Controller.FORMAT`` is the
    file's format tag.

    The file is read with ``torch.load(..., weights_only=True)`` (tensors and plain containers only, so a
    crafted file cannot run code) and its format tag checked before anything else; a file that is not
    a cuco-bench controller gives a one-line ``UserError`` naming it."""
    data = read_torch_file(path)
    fmt = data.get("format") if isinstance(data, dict) else None
    if fmt == CONTROLLER_FORMAT:
        return controller_from_data(data, path)

    check_format(fmt, CONTROLLER_FORMAT, f"controller file {str(path)!r}")
    for name in algorithm_names():  # a plugin's saved controllers: its Controller class, by format tag
        loader = getattr(resolve_algorithm(name), "Controller", None)
        if loader is not None and isinstance(getattr(loader, "FORMAT", None), str):
            check_format(fmt, loader.FORMAT, f"controller file {str(path)!r} ({name}'s)")
        if loader is None or getattr(loader, "FORMAT", None) != fmt:
            continue
        try:
            return loader.load(path)
        except ValueError:
            raise
        except Exception as exc:  # the right tag, a damaged spec
            raise UserError(
                f"controller file {str(path)!r} is damaged ({exc.__class__.__name__}: "
                f"{str(exc).splitlines()[0] if str(exc) else ''})"
            ) from None
    raise UserError(f"{str(path)!r} is not a controller file cuco-bench knows")


class MLPController:
    """A trained MLP controller as the runner tests it: ``controller(obs) -> action`` (deterministic)."""

    obs_view = "flat"

    def __init__(self, policy: MLPActorCritic, obs_norm: ObsNormalizer | None, data: dict | None = None):
        self.policy, self.obs_norm, self.data = policy, obs_norm, data or {}

    @classmethod
    def from_result(cls, result: ControllerResult) -> MLPController:
        policy = MLPActorCritic(**result.policy_spec)
        policy.load_state_dict(result.state_dict)
        policy.eval()
        norm = None
        if result.obs_norm is not None:
            norm = ObsNormalizer(policy.obs_dim, clip=result.config.get("norm_clip", 10.0))
            norm.load_state_dict(result.obs_norm)
        return cls(policy, norm, result.to_dict())

    @classmethod
    def load(cls, path) -> MLPController:
        """A controller file written by :meth:`save` (read safely: see :func:`read_torch_file`)."""
        return controller_from_data(read_torch_file(path), path)

    def __call__(self, obs):
        x = self.obs_norm(obs, update=False) if self.obs_norm is not None else obs
        device = next(self.policy.parameters()).device
        with torch.no_grad():
            return self.policy.act(torch.as_tensor(x, device=device), deterministic=True)[0].cpu().numpy()

    def save(self, path) -> Path:
        return save_controller(ControllerResult.from_dict(self.data), path)
