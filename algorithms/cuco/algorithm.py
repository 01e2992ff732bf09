"""CuCo (Wang et al., ICLR 2023): an NCA designs the body and a transformer controls it, trained
together with PPO in one MDP, through a curriculum of growing design spaces (paper §4, Appendix B;
the official code is ModularEvoGym's ``examples/CuCo``).

Each runner step is one PPO iteration (Table 2: 2048 steps x 4 envs, 8 epochs, 8 minibatches, design
and control transitions in one buffer). A stage runs for the budget's share of iterations; then the
stage's final deterministic design (or the plain seed, if it failed) is centred in the next, larger
grid, the NCA and the actor/critic weights are inherited, and the position embeddings, the optimiser,
the learning-rate schedule and the normalisers start afresh. The run's score is its final performance:
the last stage's final evaluation. The variants switch one thing each (see :data:`VARIANTS`).
"""

from __future__ import annotations

import copy
import dataclasses
import io
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from cuco_bench.algorithm import AlgoConfig, Algorithm, WorkUnit
from cuco_bench.atomic import atomic_write_bytes
from cuco_bench.errors import UserError
from cuco_bench.registry import with_settings
from cuco_bench.rl.gae import TIME_LIMITS
from cuco_bench.rl.normalize import RunningMeanStd
from cuco_bench.rl.ppo import PPO, PPOConfig, plain, unplain
from cuco_bench.scales import ITERATION_STEPS, settings
from cuco_bench.store import check_format

from .design_env import DESIGN_STEPS, TOKEN_ORDERS, DesignControlEnv, centre, order_tokens, seed_design
from .policy import ACTION_MAPS, CuCoPolicy
from .views import attention_png

# CuCo-NCU's single stage runs as many iterations as three curriculum stages, on every task
NCU_STAGES = 3


@dataclass(frozen=True)
class TaskSettings:
    """What CuCo does on a task, as the task's ``cuco_hints`` says (the official code sets these for
    Jumper and Thrower; docs/design.md, "Departures from the official code"); a task without hints gets
    these defaults."""

    learn_std: bool = False  # a learnable std per token (else fixed), fresh at every stage
    init_std: float = 0.2  # the std a stage starts from
    task_mlp: bool = False  # the task observation through task obs -> 32 -> task obs (ReLU)
    inherit_morphology: bool = True  # False: every stage starts from the plain seed

    @classmethod
    def of(cls, task) -> TaskSettings:
        """The settings the task class's ``cuco_hints`` (a dict of the fields above) asks for;
        ``ValueError`` naming the task and the valid hints for anything else."""
        hints = getattr(task, "cuco_hints", None) or {}
        name = getattr(task, "__name__", str(task))
        types = {f.name: type(f.default) for f in dataclasses.fields(cls)}  # bool or float
        if not isinstance(hints, dict):
            raise ValueError(f"task {name}: cuco_hints must be a dict of {', '.join(types)}, got {hints!r}")
        unknown = sorted(set(hints) - set(types))
        if unknown:
            raise ValueError(
                f"task {name}: unknown cuco_hints {', '.join(map(repr, unknown))}; valid hints: {', '.join(types)}"
            )
        out = {}
        for k, v in hints.items():
            ok = isinstance(v, bool) if types[k] is bool else isinstance(v, (int, float)) and not isinstance(v, bool)
            if not ok:
                raise ValueError(f"task {name}: cuco_hints[{k!r}] must be a {types[k].__name__}, got {v!r}")
            out[k] = types[k](v)
        return cls(**out)


@dataclass
class CuCoConfig(AlgoConfig, PPOConfig):
    """CuCo's settings: its own, and PPO's (:class:`~cuco_bench.rl.ppo.PPOConfig`, every one of them, by
    its own name: ``--set adam_eps=1e-6``) at Table 2's values where the paper gives them."""

    curriculum: bool = True  # False: one stage at the target size (CuCo-NCU)
    attention: bool = True  # False: a per-voxel MLP instead of self-attention (CuCo-NAT)
    inherit_morphology: bool = True  # False: every stage starts from the plain seed (CuCo-NIM)
    inherit_design: bool = True  # False: a fresh NCA at every stage (CuCo-NID)
    inherit_control: bool = True  # False: a fresh actor and critic at every stage (CuCo-NIC)
    design_policy: str = "nca"  # "cppn": a CPPN draws the body in one step (CuCo-CPPN)
    # The critic's per-voxel output. "relu" (the official code's) floors every value at a failed design's
    # return, 0. "linear" lets it fall below. On Walker 3x3 at the smoke preset neither collapses nor
    # rises by rule: design success over the first 20 -> last 20 of 60 iterations, seeds 0 and 1, was
    # 0.40 -> 0.78 and 0.10 -> 0.04 with "linear", 0.36 -> 0.82 and 0.08 -> 0.08 with "relu" (Zen 5).
    value_head: str = "relu"
    # PPO's settings that Table 2 sets otherwise than PPOConfig's defaults
    num_steps: int = 2048  # steps per env per rollout
    epochs: int = 8  # passes over each rollout
    minibatches: int = 8  # minibatches per epoch
    lr_decay_updates: int = 4880  # the official schedule's horizon: a stage ends near 0.8 lr
    eval_interval: int = 10  # iterations between deterministic evaluations
    design_steps: int = DESIGN_STEPS  # NCA steps that grow the body before control starts
    episode_steps: int = 0  # training episodes' limit, design included (0: the task's limit)
    stage_sizes: str = ""  # e.g. "3,5": the stages' grid sizes; empty: the task's curriculum
    # The official code's behaviour, and cuco-bench's three corrections of it (the "+corrected"
    # variants set all three; see algorithms/cuco/policy.py and cuco_bench/rl/gae.py):
    token_order: str = "nonempty_first"  # "grid": tokens in the grid's order, a position embedding per cell
    action_map: str = "grid_index"  # "own_cell": output k drives its own token's voxel
    time_limit: str = "zero"  # a cut's advantage is 0; "bootstrap": V of the cut episode's last obs

    # PPO's own limits and choices come from PPOConfig
    LIMITS = {"eval_interval": (1, None), "design_steps": (1, None), "episode_steps": (0, None)}
    CHOICES = {
        "value_head": ("relu", "linear"),
        "design_policy": ("nca", "cppn"),
        "token_order": TOKEN_ORDERS,
        "action_map": ACTION_MAPS,
        "time_limit": TIME_LIMITS,
    }

    def validate(self):
        super().validate()
        try:
            sizes = [int(x) for x in self.stage_sizes.split(",") if x.strip()]
        except ValueError:
            raise UserError(f"setting 'stage_sizes' must be grid sizes like 3,5,7, got {self.stage_sizes!r}") from None
        if any(x < 1 for x in sizes):
            raise UserError(f"setting 'stage_sizes' must be positive grid sizes, got {self.stage_sizes!r}")
        if self.minibatches > self.num_envs * self.num_steps:
            raise UserError(
                f"setting 'minibatches' ({self.minibatches}) exceeds the rollout's "
                f"{self.num_envs * self.num_steps} samples"
            )
        return self

    @classmethod
    def preset(cls, scale):
        # the evaluation interval is the scale's (cuco_bench.scales.TABLE); the lighter updates are CuCo's own
        interval = settings(scale).cuco_eval_interval
        if scale == "smoke":  # 8 short iterations per stage with light updates: minutes, for tests and CI;
            # 100-step training episodes, so an iteration holds ~10 designs to learn from, not 2
            # (the deterministic evaluations run the task's whole episode)
            return cls(num_steps=256, eval_interval=interval, epochs=2, minibatches=4, episode_steps=100)
        if scale == "small":  # 5 iterations per stage; 2 epochs of 4 minibatches: a third of the time
            return cls(eval_interval=interval, epochs=2, minibatches=4)
        return cls(eval_interval=interval)  # medium and paper: Table 2's settings

    def ppo(self) -> PPOConfig:
        """The PPO part of the settings, as PPO takes it."""
        return PPOConfig(**{f.name: getattr(self, f.name) for f in dataclasses.fields(PPOConfig)})


class CuCoObsNorm:
    """Running normalisation of the control observations, as the official ``VecNormalize`` does it: one
    mean and variance per token slot and feature (the official normalises its flat modular vector element
    by element; our slots are the design grid's cells (docs/design.md, "Algorithms"), so for a full body the two
    are the same computation), empty cells' zero tokens counted as the official counts its zero padding,
    and one per task-observation feature; updated from control steps only. Design observations are
    already in [0, 1] and pass unchanged. The slots are the token order's places (a grid cell, or the
    k-th voxel under the official non-empty-first order). With ``zero_empty`` (the grid order) empty
    cells' normalised tokens are set to 0: they are masked as keys and their outputs unused, so this
    changes nothing the policy computes; under the official order and action map an empty cell's
    padding token can drive an actuator, and it is normalised as the official normalises it."""

    def __init__(self, n_cells: int, task_dim: int, clip: float = 10.0, eps: float = 1e-8, zero_empty: bool = True):
        self.tok, self.task = RunningMeanStd((n_cells, 9)), RunningMeanStd((task_dim,))
        self.clip, self.eps, self.zero_empty = clip, eps, zero_empty

    def __call__(self, obs, update: bool = False):
        ctrl = obs["phase"][:, 0] < 0.5
        if update and ctrl.any():
            self.tok.update(obs["tokens"][ctrl])
            self.task.update(obs["task"][ctrl])
        out = dict(obs)
        tok = np.clip((obs["tokens"] - self.tok.mean) / np.sqrt(self.tok.var + self.eps), -self.clip, self.clip)
        if self.zero_empty:
            tok[obs["mask"] == 1] = 0.0
        task = np.clip((obs["task"] - self.task.mean) / np.sqrt(self.task.var + self.eps), -self.clip, self.clip)
        out["tokens"] = np.where(ctrl[:, None, None], tok, 0.0).astype(np.float32)
        out["task"] = np.where(ctrl[:, None], task, 0.0).astype(np.float32)
        return out

    def state_dict(self):
        return {"tok": self.tok.state_dict(), "task": self.task.state_dict()}

    def load_state_dict(self, d):
        self.tok.load_state_dict(d["tok"])
        self.task.load_state_dict(d["task"])


def act_deterministic(policy, obs) -> np.ndarray:
    """The policy's deterministic action for a batch of (normalised) observations, on the policy's device."""
    device = next(policy.parameters()).device
    with torch.no_grad():
        a, _, _ = policy.act({k: torch.as_tensor(v, device=device) for k, v in obs.items()}, deterministic=True)
    return a.cpu().numpy()


def rollout_deterministic(task, size, seed_grid, policy, norm, design_steps=DESIGN_STEPS, rule="nca"):
    """One deterministic episode (argmax design, mean control) within the task's step limit, design
    steps included: (return, final design, success). A failed design scores 0, the official rule."""
    env = DesignControlEnv(
        task, 1, size, seed_grid=seed_grid, design_steps=design_steps, rule=rule, token_order=policy.token_order
    )
    obs, _ = env.reset()
    total = 0.0
    while True:
        a = act_deterministic(policy, norm(obs, update=False))
        obs, r, term, trunc, _ = env.step(a)
        total += float(r[0])
        if term[0] or trunc[0]:
            break
    success = env.designs_done > 0
    return (total if success else 0.0), (env.batch.bodies[0].copy() if success else None), success


CONTROLLER_FORMAT = "cuco-bench-cuco/2"  # /2: token statistics per cell (/1 files: pooled, an older method)


class CuCoController:
    """The final policy as the runner tests it: modular observations of a body on the stage's grid.

    ``max_steps`` is the task's step limit less the design steps: a CuCo episode designs first, inside
    the same limit, so the runner's test episodes control for exactly as long as training evaluations.
    """

    obs_view = "modular"
    FORMAT = CONTROLLER_FORMAT  # the tag of the files save() writes: cuco-bench's core finds load() by it

    def __init__(self, policy: CuCoPolicy, norm: CuCoObsNorm, size: int, body=None, max_steps=None):
        self.policy, self.norm, self.size, self.body = policy, norm, size, body
        self.design_shape = (size, size)
        self.max_steps = None if max_steps is None else int(max_steps)

    def __call__(self, obs):
        n, G = obs["tokens"].shape[:2]
        full = {
            "phase": np.zeros((n, 1), np.float32),
            "design": np.zeros((n, G, 9), np.float32),
            "tokens": obs["tokens"],
            "mask": obs["mask"],
            "task": obs["task"],
            "act_mask": np.isin(np.rint(obs["tokens"][..., 8]), (3, 4)).astype(np.int8),
        }
        full = order_tokens(full, self.policy.token_order)
        return act_deterministic(self.policy, self.norm(full, update=False))

    def save(self, path):
        buf = io.BytesIO()
        torch.save(
            {
                "format": CONTROLLER_FORMAT,
                "spec": dict(self.policy.spec_kw),
                "state_dict": {k: v.cpu() for k, v in self.policy.state_dict().items()},
                "norm": plain(self.norm.state_dict()),
                "size": int(self.size),
                "max_steps": self.max_steps,
                "body": None if self.body is None else np.asarray(self.body).tolist(),
            },
            buf,
        )
        atomic_write_bytes(path, buf.getvalue())

    def views(self, task, body, out_dir, step: int = 50) -> list:
        """``cuco-bench show``'s hook: the attention matrix of the control policy at ``step`` of a replay
        (with attention; CuCo-NAT has none), as [(path, what it shows)]."""
        if not self.policy.actor.attention:
            return []

        path = attention_png(task, body, self, step, Path(out_dir) / f"attention-step{step}.png")
        return [(path, f"the control policy's attention at step {step}")]

    @classmethod
    def load(cls, path):
        """A controller written by :meth:`save`. Never runs code from the file: tensors and plain
        containers only (``weights_only=True``), the format tag checked before anything is used."""
        try:
            data = torch.load(path, map_location="cpu", weights_only=True)
        except Exception as exc:
            raise UserError(
                f"controller file {str(path)!r} could not be read as a cuco-bench file ({exc.__class__.__name__})"
            ) from None
        if isinstance(data, dict):
            check_format(data.get("format"), CONTROLLER_FORMAT, f"controller file {str(path)!r}")
        if not isinstance(data, dict) or data.get("format") != CONTROLLER_FORMAT:
            raise UserError(f"{str(path)!r} is not a cuco-bench CuCo controller file")
        try:
            policy = CuCoPolicy(**data["spec"])
            policy.load_state_dict(data["state_dict"])
            norm = CuCoObsNorm(
                data["spec"]["size"] ** 2, data["spec"]["task_dim"], zero_empty=policy.token_order == "grid"
            )
            norm.load_state_dict(unplain(data["norm"]))
        except (KeyError, TypeError, ValueError, RuntimeError) as exc:
            raise UserError(
                f"CuCo controller file {str(path)!r} is damaged "
                f"({exc.__class__.__name__}: {str(exc).splitlines()[0][:120]})"
            ) from None
        return cls(policy, norm, int(data["size"]), data["body"], data.get("max_steps"))


class CuCo(Algorithm):
    """CuCo and its variants; its Table 1 number is the final performance: the last stage's final
    deterministic evaluation (the runner re-tests that design and policy), a failed design scoring 0."""

    Config = CuCoConfig
    Controller = CuCoController  # loads the controllers best() saves
    # cuco-bench's three corrections of the official code (see CuCoConfig), as "cuco+corrected" etc.
    variants = {"corrected": {"token_order": "grid", "action_map": "own_cell", "time_limit": "bootstrap"}}

    @classmethod
    def work_unit(cls, task, scale, config):
        """One iteration (a rollout of every env, then PPO's update) is a unit and a step."""
        return WorkUnit(config.num_envs * config.num_steps, 1, "iteration", "iteration")

    @classmethod
    def budget(cls, task, scale, config):
        """The scale's budget; without a curriculum (CuCo-NCU) the official runs' 3000 iterations on
        every task (``metadata.txt``: TRAIN ITERS 3000, Thrower's included), the budget of three
        stages, which on the two-stage tasks is more than CuCo's."""
        if config.curriculum:
            return super().budget(task, scale, config)
        return NCU_STAGES * settings(scale).iterations_per_stage * ITERATION_STEPS

    def __init__(self, task, config, seed, ctx):
        super().__init__(task, config, seed, ctx)
        torch.manual_seed(self.run_seed)
        sizes = [int(x) for x in config.stage_sizes.split(",") if x.strip()] or [s[0] for s in self.task.curriculum]
        if max(sizes) > self.task.design_space[0]:
            raise UserError(
                f"stage_sizes {config.stage_sizes!r} exceed {self.task.__name__}'s design space "
                f"{self.task.design_space[0]}x{self.task.design_space[1]}"
            )
        self.stages = sizes if config.curriculum else sizes[-1:]
        steps_per_iter = config.num_envs * config.num_steps
        self.iters_per_stage = max(1, math.ceil(ctx.budget / (len(self.stages) * steps_per_iter)))
        self.task_settings = TaskSettings.of(self.task)  # the task's cuco_hints
        self.rule = "direct" if config.design_policy == "cppn" else "nca"
        self.stage, self.iter_in_stage, self.iteration = 0, 0, 0
        self.seed_grid = seed_design(self.stages[0])
        # the latest deterministic evaluation: (iteration, stage size, score, design or None if it failed);
        # at a stage's end it is the stage's final evaluation, whose design seeds the next stage
        self.last_eval = None
        self.best_by_size = {}  # stage size -> (best evaluation score, its design)
        self.best_eval = None  # (score, design, size) of the best evaluation of any stage, failed ones included
        self.ppo = self.env = self.policy = None
        self._start_stage(inherit_from=None)

    @property
    def last_design(self):
        """The latest deterministic design, None if it failed (or before the first evaluation)."""
        return None if self.last_eval is None else self.last_eval[3]

    # ------------------------------------------------------------------ stages
    def _new_policy(self, size):
        t = self.task_settings
        return CuCoPolicy(
            size,
            self._task_dim(size),
            attention=self.config.attention,
            learn_std=t.learn_std,
            design_policy=self.config.design_policy,
            value_head=self.config.value_head,
            task_mlp=t.task_mlp,
            init_std=t.init_std,
            token_order=self.config.token_order,
            action_map=self.config.action_map,
        )

    def _new_norm(self, policy):
        return CuCoObsNorm(policy.size**2, policy.task_dim, zero_empty=self.config.token_order == "grid")

    def _task_dim(self, size):
        env = DesignControlEnv(self.task, 1, size)
        return env.single_observation_space["task"].shape[0]

    def _start_stage(self, inherit_from, ppo_seed=None):
        """Build the stage's env, policy (inheriting from ``inherit_from``) and PPO. ``ppo_seed`` None:
        draw it from the run's generator (a new stage); given: a rebuild that a checkpoint then overwrites."""
        size = self.stages[self.stage]
        if self.env is not None:
            self.ctx.retire(self.env)
        self.env = DesignControlEnv(
            self.task,
            self.config.num_envs,
            size,
            seed_grid=self.seed_grid,
            design_steps=self.config.design_steps,
            rule=self.rule,
            max_steps=self.config.episode_steps,
            token_order=self.config.token_order,
        )
        self.ctx.track(self.env)
        policy = self._new_policy(size)
        if inherit_from is not None:
            old = inherit_from.state_dict()
            keep = {}
            for k, v in old.items():
                part = k.split(".")[0]
                if part == "nca" and not self.config.inherit_design:
                    continue
                if part in ("actor", "critic") and not self.config.inherit_control:
                    continue
                if k.endswith(".pos") or k == "log_std":  # position embeddings and a learnt std start afresh
                    continue
                keep[k] = v
            policy.load_state_dict(keep, strict=False)
        self.policy = policy
        self.norm = self._new_norm(policy)
        seed = int(self.rng.integers(2**31)) if ppo_seed is None else int(ppo_seed)
        self.ppo = PPO(self.env, policy, self.config.ppo(), seed=seed, obs_norm=self.norm, device=self.ctx.device)
        self.iter_in_stage = 0

    def _next_stage(self):
        self.stage += 1
        size = self.stages[self.stage]
        # the next stage starts from the stage's final evaluation's design, or the plain seed if it failed
        inherit = self.config.inherit_morphology and self.task_settings.inherit_morphology
        if inherit and self.last_design is not None:
            self.seed_grid = centre(self.last_design, size)
        else:
            self.seed_grid = seed_design(size)
        self._start_stage(inherit_from=self.policy)

    # ------------------------------------------------------------------ the runner's step
    def step(self):
        done0, failed0, empty0 = self.env.designs_done, self.env.designs_failed, self.env.designs_with_empty
        stats = self.ppo.iteration()
        done, failed = self.env.designs_done - done0, self.env.designs_failed - failed0
        with_empty = self.env.designs_with_empty - empty0
        self.iter_in_stage += 1
        self.iteration += 1
        size = self.stages[self.stage]
        recent = [r for r, _ in self.ppo.finished[-20:]]
        rec = {
            "stage": self.stage + 1,
            "size": size,
            "iteration": self.iteration,
            "train_score": float(np.mean(recent)) if recent else float("nan"),
            "design_success": done / (done + failed) if done + failed else float("nan"),
            # the share of this iteration's built designs with an empty cell
            "empty_cell_designs": with_empty / done if done else float("nan"),
            "eval_score": float("nan"),
            "rollout_s": self.ppo.timings.env + self.ppo.timings.policy + self.ppo.timings.other,
            "update_s": self.ppo.timings.update,
            "entropy": stats["entropy"],
            "approx_kl": stats["approx_kl"],
        }
        stage_end = self.iter_in_stage >= self.iters_per_stage
        if self.iter_in_stage % self.config.eval_interval == 0 or stage_end or self.ctx.remaining == 0:
            score, design = self._evaluate()
            rec["eval_score"] = score
            rec["design"] = None if design is None else design.tolist()
        best = self.best_by_size.get(max(self.best_by_size)) if self.best_by_size else None
        rec["best_score"] = best[0] if best else float("nan")
        rec["best_body"] = None if best is None or best[1] is None else best[1].tolist()
        if stage_end and self.stage < len(self.stages) - 1:
            self._next_stage()
        return rec

    def _evaluate(self):
        """The deterministic evaluation (a failed design scores 0 and counts); returns (score, design)."""
        size = self.stages[self.stage]
        score, design, ok = rollout_deterministic(
            self.task, size, self.seed_grid, self.policy, self.norm, self.config.design_steps, self.rule
        )
        self.last_eval = (self.iteration, size, score, design if ok else None)
        if size not in self.best_by_size or score > self.best_by_size[size][0]:
            self.best_by_size[size] = (score, design if ok else None)
        if self.best_eval is None or score > self.best_eval[0]:
            self.best_eval = (score, design if ok else None, size)
        return score, (design if ok else None)

    # ------------------------------------------------------------------ state
    def state_dict(self):
        """Everything the run continues from, as tensors and plain containers: the generators, the
        stage, the evaluations so far, PPO (weights, optimiser, normalisers, the rollout's position) and
        the envs mid-episode (grids, bodies, simulator state)."""

        def arr(x):
            return None if x is None else np.asarray(x).tolist()

        return plain(
            {
                "rng": self.rng_state(),
                "torch_rng": torch.get_rng_state(),
                "stage": self.stage,
                "iter_in_stage": self.iter_in_stage,
                "iteration": self.iteration,
                "seed_grid": arr(self.seed_grid),
                "last_eval": None if self.last_eval is None else [*self.last_eval[:3], arr(self.last_eval[3])],
                "best_by_size": {int(k): [v[0], arr(v[1])] for k, v in self.best_by_size.items()},
                "best_eval": None
                if self.best_eval is None
                else [self.best_eval[0], arr(self.best_eval[1]), self.best_eval[2]],
                "ppo": self.ppo.state_dict(),
                "env": self.env.state_dict(),
            }
        )

    def load_state_dict(self, s):
        def arr(x):
            return None if x is None else np.asarray(x, dtype=np.int64)

        self.stage, self.seed_grid = int(s["stage"]), arr(s["seed_grid"])
        self._start_stage(inherit_from=None, ppo_seed=0)  # rebuilt, then overwritten below: draws nothing
        self.iter_in_stage, self.iteration = int(s["iter_in_stage"]), int(s["iteration"])
        le = s["last_eval"]
        self.last_eval = None if le is None else (int(le[0]), int(le[1]), float(le[2]), arr(le[3]))
        self.best_by_size = {int(k): (float(v[0]), arr(v[1])) for k, v in s["best_by_size"].items()}
        be = s["best_eval"]
        self.best_eval = None if be is None else (float(be[0]), arr(be[1]), int(be[2]))
        self.ppo.load_state_dict(s["ppo"])
        self.env.load_state_dict(unplain(s["env"]))
        self.set_rng_state(s["rng"])
        torch.set_rng_state(s["torch_rng"])

    def summary(self) -> dict:
        """What the run's summary.json keeps beside the final score: the best evaluation of any stage."""
        le, be = self.last_eval, self.best_eval
        return {
            "final_eval_score": None if le is None else le[2],
            "final_eval_iteration": None if le is None else le[0],
            "best_eval_score": None if be is None else be[0],
            "best_eval_size": None if be is None else be[2],
            "best_eval_body": None if be is None or be[1] is None else be[1].tolist(),
        }

    def best(self):
        """The final design and the current policy: the last stage's final evaluation, re-run if the
        run stopped on an iteration without one. ``(None, None)`` when that design failed: it scores 0."""
        if (
            self.last_eval is None
            or self.last_eval[0] != self.iteration
            or self.last_eval[1] != self.stages[self.stage]
        ):
            self._evaluate()
        design = self.last_eval[3]
        if design is None:
            return None, None
        size = self.stages[self.stage]
        policy = CuCoPolicy(**self.policy.spec_kw)
        policy.load_state_dict(copy.deepcopy(self.policy.state_dict()))
        norm = self._new_norm(policy)
        norm.load_state_dict(copy.deepcopy(self.norm.state_dict()))
        limit = DesignControlEnv(self.task, 1, size, design_steps=self.config.design_steps).max_steps
        return np.asarray(design), CuCoController(
            policy, norm, size, design, max_steps=limit - self.config.design_steps
        )


# variant name -> the settings it switches (everything else is CuCo's)
VARIANTS = {
    "cuco": {},
    "cuco-ncu": {"curriculum": False},
    "cuco-nat": {"attention": False},
    "cuco-nim": {"inherit_morphology": False},
    "cuco-nid": {"inherit_design": False},
    "cuco-nic": {"inherit_control": False},
    "cuco-nidc": {"inherit_design": False, "inherit_control": False},
    # paper Appendix B.2: the CPPN and the morphology are not inherited, the actor and critic are
    "cuco-cppn": {"design_policy": "cppn", "design_steps": 1, "inherit_design": False, "inherit_morphology": False},
}


def _variant(name: str, switches: dict):
    return with_settings(CuCo, name, switches, f"{name}: CuCo with {switches or 'everything'}.")


CuCoNCU = _variant("cuco-ncu", VARIANTS["cuco-ncu"])
CuCoNAT = _variant("cuco-nat", VARIANTS["cuco-nat"])
CuCoNIM = _variant("cuco-nim", VARIANTS["cuco-nim"])
CuCoNID = _variant("cuco-nid", VARIANTS["cuco-nid"])
CuCoNIC = _variant("cuco-nic", VARIANTS["cuco-nic"])
CuCoNIDC = _variant("cuco-nidc", VARIANTS["cuco-nidc"])
CuCoCPPN = _variant("cuco-cppn", VARIANTS["cuco-cppn"])
