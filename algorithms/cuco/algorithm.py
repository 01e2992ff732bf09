"""CuCo (Wang et al., ICLR 2023): an NCA designs the body and a transformer controls it, trained
together with PPO in one MDP, through a curriculum of growing design spaces (DESIGN §5, paper §4).

Each runner step is one PPO iteration (Table 2: 2048 steps x 4 envs, 8 epochs, 8 minibatches, design
and control transitions in one buffer). A stage runs for the budget's share of iterations; then the
last deterministic design (or the plain seed, if it failed) is centred in the next, larger grid, the
NCA and the actor/critic weights are inherited, and the position embeddings, the optimiser, the
learning-rate schedule and the normalisers start afresh. The variants switch one thing each (see
:data:`VARIANTS`).
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass

import numpy as np
import torch

from cuco_bench.algorithm import AlgoConfig, Algorithm, check_scale
from cuco_bench.rl.normalize import RunningMeanStd
from cuco_bench.rl.ppo import PPO, PPOConfig

from .design_env import DESIGN_STEPS, DesignControlEnv, centre, seed_design
from .policy import CuCoPolicy


@dataclass
class CuCoConfig(AlgoConfig):
    curriculum: bool = True          # False: one stage at the target size (CuCo-NCU)
    attention: bool = True           # False: a per-voxel MLP instead of self-attention (CuCo-NAT)
    inherit_morphology: bool = True  # False: every stage starts from the plain seed (CuCo-NIM)
    inherit_design: bool = True      # False: a fresh NCA at every stage (CuCo-NID)
    inherit_control: bool = True     # False: a fresh actor and critic at every stage (CuCo-NIC)
    design_policy: str = "nca"       # "cppn": a CPPN draws the body in one step (CuCo-CPPN)
    # The critic's per-voxel output. "relu" (the official code's) floors every value at a failed design's
    # return, 0. With "linear" (DESIGN section 5) Walker 3x3 runs often collapse to designing invalid
    # bodies (smoke preset, seed 0: design success 0.13 -> 0.02 over 80 iterations; "relu": 0.28 -> 0.64).
    value_head: str = "relu"
    num_envs: int = 4
    num_steps: int = 2048            # steps per env per rollout
    epochs: int = 8
    minibatches: int = 8
    lr: float = 2.5e-4
    lr_decay_updates: int = 4880     # the official schedule's horizon: a stage ends near 0.8 lr
    clip_coef: float = 0.1
    ent_coef: float = 0.01
    vf_coef: float = 0.5
    gamma: float = 0.99
    gae_lambda: float = 0.95
    max_grad_norm: float = 0.5
    eval_interval: int = 10          # iterations between deterministic evaluations
    design_steps: int = DESIGN_STEPS
    episode_steps: int = 0           # training episodes' limit, design included (0: the task's limit)
    stage_sizes: str = ""            # e.g. "3,5": the stages' grid sizes; empty: the task's curriculum

    @classmethod
    def preset(cls, scale):
        check_scale(scale)
        if scale == "smoke":  # 8 short iterations per stage with light updates: minutes, for tests and CI;
            # 100-step training episodes, so an iteration holds ~10 designs to learn from, not 2
            # (the deterministic evaluations run the task's whole episode)
            return cls(num_steps=256, eval_interval=4, epochs=2, minibatches=4, episode_steps=100)
        if scale == "small":  # 5 iterations per stage; 2 epochs of 4 minibatches: a third of the time
            return cls(eval_interval=2, epochs=2, minibatches=4)
        if scale == "medium":  # 40 iterations per stage, Table 2's settings
            return cls(eval_interval=5)
        return cls()

    def ppo(self) -> PPOConfig:
        return PPOConfig(num_envs=self.num_envs, num_steps=self.num_steps, epochs=self.epochs,
                         minibatches=self.minibatches, lr=self.lr, lr_decay_updates=self.lr_decay_updates,
                         clip_coef=self.clip_coef, ent_coef=self.ent_coef, vf_coef=self.vf_coef,
                         gamma=self.gamma, gae_lambda=self.gae_lambda, max_grad_norm=self.max_grad_norm,
                         eval_interval=self.eval_interval)


class CuCoObsNorm:
    """Running normalisation of the control tokens (per feature, non-empty cells) and task obs, updated
    from control steps only; design observations are already in [0, 1] and pass unchanged."""

    def __init__(self, task_dim: int, clip: float = 10.0, eps: float = 1e-8):
        self.tok, self.task = RunningMeanStd((9,)), RunningMeanStd((task_dim,))
        self.clip, self.eps = clip, eps

    def __call__(self, obs, update: bool = False):
        ctrl = obs["phase"][:, 0] < 0.5
        if update and ctrl.any():
            filled = obs["mask"][ctrl] == 0
            self.tok.update(obs["tokens"][ctrl][filled])
            self.task.update(obs["task"][ctrl])
        out = dict(obs)
        tok = np.clip((obs["tokens"] - self.tok.mean) / np.sqrt(self.tok.var + self.eps), -self.clip, self.clip)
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


def rollout_deterministic(task, size, seed_grid, policy, norm, design_steps=DESIGN_STEPS, rule="nca"):
    """One deterministic episode (argmax design, mean control): (return, final design, success)."""
    env = DesignControlEnv(task, 1, size, seed_grid=seed_grid, design_steps=design_steps, rule=rule)
    obs, _ = env.reset()
    total = 0.0
    while True:
        x = norm(obs, update=False)
        with torch.no_grad():
            a, _, _ = policy.act({k: torch.as_tensor(v) for k, v in x.items()}, deterministic=True)
        obs, r, term, trunc, _ = env.step(a.numpy())
        total += float(r[0])
        if term[0] or trunc[0]:
            break
    success = env.designs_done > 0
    return (total if success else 0.0), (env.batch.bodies[0].copy() if success else None), success


class CuCoController:
    """The final policy as the runner tests it: modular observations of a body on the stage's grid."""

    obs_view = "modular"

    def __init__(self, policy: CuCoPolicy, norm: CuCoObsNorm, size: int, body=None):
        self.policy, self.norm, self.size, self.body = policy, norm, size, body
        self.design_shape = (size, size)

    def __call__(self, obs):
        n, G = obs["tokens"].shape[:2]
        full = {"phase": np.zeros((n, 1), np.float32), "design": np.zeros((n, G, 9), np.float32),
                "tokens": obs["tokens"], "mask": obs["mask"], "task": obs["task"],
                "act_mask": np.isin(np.rint(obs["tokens"][..., 8]), (3, 4)).astype(np.int8)}
        x = self.norm(full, update=False)
        with torch.no_grad():
            a, _, _ = self.policy.act({k: torch.as_tensor(v) for k, v in x.items()}, deterministic=True)
        return a.numpy()

    def save(self, path):
        from cuco_bench.store import atomic_write_bytes
        import io
        buf = io.BytesIO()
        torch.save({"format": "cuco-bench-cuco/1", "spec": self.policy.spec_kw, "state_dict": self.policy.state_dict(),
                    "norm": self.norm.state_dict(), "size": self.size,
                    "body": None if self.body is None else np.asarray(self.body).tolist()}, buf)
        atomic_write_bytes(path, buf.getvalue())

    @classmethod
    def load(cls, path):
        data = torch.load(path, weights_only=False)
        policy = CuCoPolicy(**data["spec"])
        policy.load_state_dict(data["state_dict"])
        norm = CuCoObsNorm(data["spec"]["task_dim"])
        norm.load_state_dict(data["norm"])
        return cls(policy, norm, data["size"], data["body"])


class CuCo(Algorithm):
    Config = CuCoConfig

    def __init__(self, task, config, seed, ctx):
        super().__init__(task, config, seed, ctx)
        torch.manual_seed(self.seed)
        sizes = [int(x) for x in config.stage_sizes.split(",") if x.strip()] or [s[0] for s in self.task.curriculum]
        if max(sizes) > self.task.design_space[0]:
            raise ValueError(f"stage_sizes {config.stage_sizes!r} exceed {self.task.__name__}'s design space "
                             f"{self.task.design_space[0]}x{self.task.design_space[1]}")
        self.stages = sizes if config.curriculum else sizes[-1:]
        steps_per_iter = config.num_envs * config.num_steps
        self.iters_per_stage = max(1, math.ceil(ctx.budget / (len(self.stages) * steps_per_iter)))
        self.jumper = self.task.__name__ == "Jumper"
        self.rule = "direct" if config.design_policy == "cppn" else "nca"
        self.stage, self.iter_in_stage, self.iteration = 0, 0, 0
        self.seed_grid = seed_design(self.stages[0])
        self.last_design = None      # the latest deterministic design (the next stage's seed)
        self.best_by_size = {}       # stage size -> (score, body, policy state, norm state, policy spec)
        self.ppo = self.env = self.policy = None
        self._start_stage(inherit_from=None)

    # ------------------------------------------------------------------ stages
    def _new_policy(self, size):
        return CuCoPolicy(size, self._task_dim(size), attention=self.config.attention, learn_std=self.jumper,
                          design_policy=self.config.design_policy, value_head=self.config.value_head,
                          task_mlp=self.task.__name__ in ("Jumper", "Thrower"), init_std=1.0 if self.jumper else 0.2)

    def _task_dim(self, size):
        env = DesignControlEnv(self.task, 1, size)
        return env.single_observation_space["task"].shape[0]

    def _start_stage(self, inherit_from):
        size = self.stages[self.stage]
        if self.env is not None:
            self.ctx.retire(self.env)
        self.env = DesignControlEnv(self.task, self.config.num_envs, size, seed_grid=self.seed_grid,
                                    design_steps=self.config.design_steps, rule=self.rule,
                                    max_steps=self.config.episode_steps)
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
                if k.endswith(".pos") or k == "log_std":  # position embeddings and Jumper's std start afresh
                    continue
                keep[k] = v
            policy.load_state_dict(keep, strict=False)
        self.policy = policy
        self.norm = CuCoObsNorm(policy.task_dim)
        self.ppo = PPO(self.env, policy, self.config.ppo(), seed=int(self.rng.integers(2 ** 31)), obs_norm=self.norm)
        self.iter_in_stage = 0

    def _next_stage(self):
        self.stage += 1
        size = self.stages[self.stage]
        if self.config.inherit_morphology and not self.jumper and self.last_design is not None:
            self.seed_grid = centre(self.last_design, size)
        else:
            self.seed_grid = seed_design(size)
        self._start_stage(inherit_from=self.policy)

    # ------------------------------------------------------------------ the runner's step
    def step(self):
        done0, failed0 = self.env.designs_done, self.env.designs_failed
        stats = self.ppo.iteration()
        done, failed = self.env.designs_done - done0, self.env.designs_failed - failed0
        self.iter_in_stage += 1
        self.iteration += 1
        size = self.stages[self.stage]
        recent = [r for r, _ in self.ppo.finished[-20:]]
        rec = {"stage": self.stage + 1, "size": size, "iteration": self.iteration,
               "train_score": float(np.mean(recent)) if recent else float("nan"),
               "design_success": done / (done + failed) if done + failed else float("nan"),
               "eval_score": float("nan"),
               "rollout_s": self.ppo.timings.env + self.ppo.timings.policy + self.ppo.timings.other,
               "update_s": self.ppo.timings.update, "entropy": stats["entropy"], "approx_kl": stats["approx_kl"]}
        stage_end = self.iter_in_stage >= self.iters_per_stage
        if self.iter_in_stage % self.config.eval_interval == 0 or stage_end or self.ctx.remaining == 0:
            score, design, ok = rollout_deterministic(self.task, size, self.seed_grid, self.policy, self.norm,
                                                      self.config.design_steps, self.rule)
            rec["eval_score"] = score
            rec["design"] = design.tolist() if ok else None
            if ok:
                self.last_design = design
                if size not in self.best_by_size or score > self.best_by_size[size][0]:
                    self.best_by_size[size] = (score, design, copy.deepcopy(self.policy.state_dict()),
                                               copy.deepcopy(self.norm.state_dict()), dict(self.policy.spec_kw))
        best = self._best_entry()
        rec["best_score"] = best[0] if best else float("nan")
        rec["best_body"] = best[1].tolist() if best else None
        if stage_end and self.stage < len(self.stages) - 1:
            self._next_stage()
        return rec

    # ------------------------------------------------------------------ state
    def state_dict(self):
        return {"rng": self.rng_state(), "torch_rng": torch.get_rng_state(), "stage": self.stage,
                "iter_in_stage": self.iter_in_stage, "iteration": self.iteration, "seed_grid": self.seed_grid,
                "last_design": self.last_design, "best_by_size": self.best_by_size, "ppo": self.ppo.state_dict(),
                "env": {"designs_done": self.env.designs_done, "designs_failed": self.env.designs_failed}}

    def load_state_dict(self, s):
        self.set_rng_state(s["rng"])
        self.stage, self.seed_grid = s["stage"], s["seed_grid"]
        self._start_stage(inherit_from=None)
        self.iter_in_stage, self.iteration = s["iter_in_stage"], s["iteration"]
        self.last_design, self.best_by_size = s["last_design"], s["best_by_size"]
        p = s["ppo"]
        self.policy.load_state_dict(p["policy"])
        self.ppo.optimizer.load_state_dict(p["optimizer"])
        self.norm.load_state_dict(p["obs_norm"])
        if p["rew_norm"] is not None:
            self.ppo.rew_norm.load_state_dict(p["rew_norm"])
        self.ppo.update_idx = p["update_idx"]
        self.env.designs_done, self.env.designs_failed = s["env"]["designs_done"], s["env"]["designs_failed"]
        torch.set_rng_state(s["torch_rng"])

    def _best_entry(self):
        """The best evaluation of the largest stage reached (the target design space, at the end)."""
        return self.best_by_size[max(self.best_by_size)] if self.best_by_size else None

    def best(self):
        if not self.best_by_size:  # no deterministic design was ever valid: that policy scores 0
            return None, None
        size = max(self.best_by_size)
        score, body, state, norm_state, spec = self.best_by_size[size]
        policy = CuCoPolicy(**spec)
        policy.load_state_dict(state)
        norm = CuCoObsNorm(policy.task_dim)
        norm.load_state_dict(norm_state)
        return np.asarray(body), CuCoController(policy, norm, size, body)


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
    "cuco-cppn": {"design_policy": "cppn", "design_steps": 1, "inherit_design": False,
                  "inherit_morphology": False},
}


def _variant(name: str, switches: dict):
    base = CuCoConfig

    @dataclass
    class Config(base):
        @classmethod
        def preset(cls, scale):
            import dataclasses
            return dataclasses.replace(base.preset(scale), **switches)

    Config.__name__ = Config.__qualname__ = "".join(p.capitalize() for p in name.split("-")) + "Config"
    cls = type("".join(p.upper() if i else "CuCo" for i, p in enumerate(name.split("-"))), (CuCo,),
               {"Config": Config, "__doc__": f"{name}: CuCo with {switches or 'everything'}."})
    return cls


CuCoNCU = _variant("cuco-ncu", VARIANTS["cuco-ncu"])
CuCoNAT = _variant("cuco-nat", VARIANTS["cuco-nat"])
CuCoNIM = _variant("cuco-nim", VARIANTS["cuco-nim"])
CuCoNID = _variant("cuco-nid", VARIANTS["cuco-nid"])
CuCoNIC = _variant("cuco-nic", VARIANTS["cuco-nic"])
CuCoNIDC = _variant("cuco-nidc", VARIANTS["cuco-nidc"])
CuCoCPPN = _variant("cuco-cppn", VARIANTS["cuco-cppn"])
