"""CuCo's one MDP: design steps, then control, in one episode of a native vector env (paper §4.1).

Every episode starts from a seed design on the stage's S x S grid (a single rigid voxel at the centre
in the first stage). Each of the first ``design_steps`` steps applies the NCA's action: every cell
whose Moore neighbourhood (3 x 3, itself included, in a grid padded with one empty cell) holds a
non-empty cell takes the type the action gives it; the others stay empty. After every design step
the body must be connected and have an actuator, or the episode ends (terminated) with reward 0.
After the last design step the world is built with the body and control runs until the task ends;
design steps count toward the task's step limit and earn 0.

Observations (a dict, the same keys in both phases):

- ``phase``: Ψ, 1 during design, 0 during control;
- ``design``: (S*S, 9) every cell's Moore neighbourhood of types, the raw ids 0-4: the NCA reads them
  as they are and the design-step critic divides them by 3, as the official code does;
- ``tokens``, ``mask``, ``task``: the task's modular view (zeros during design), its tokens in the order
  ``token_order`` names (:data:`TOKEN_ORDERS`): ``"nonempty_first"``, the official code's, puts each
  body's non-empty cells first (in grid order), then its empty ones, and adds ``cells``, the grid cell
  of each token; ``"grid"`` (the correction) keeps the grid's row-major order;
- ``act_mask``: 1 where the grid cell is an actuator, in grid order (the action's order).

Actions: (S*S,) per grid cell: the type (0..4) during design, the actuation in [-1, 1] during control.
Which policy output becomes which action entry is the policy's (``action_map`` of
:class:`~algorithms.cuco.policy.CuCoPolicy`).
Autoreset as :class:`cuco_bench.envs.VoxelVectorEnv` (SAME_STEP, ``info["final_obs"]``).
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv

from cuco_bench.envs import OBS_BOUND, TaskBatch
from cuco_bench.registry import resolve_task
from cuco_bench.sim import H_ACT, RIGID, V_ACT, is_valid_body

DESIGN_STEPS = 10
# the control tokens' order: the official code's first (non-empty cells first), then the correction
TOKEN_ORDERS = ("nonempty_first", "grid")


def nonempty_first(tokens: np.ndarray, mask: np.ndarray):
    """(N, G, 9) tokens and (N, G) mask (1 = empty) in grid order -> the same with each sample's
    non-empty cells first (in grid order), then its empty ones, as the official code builds its
    modular observation, and (N, G) the grid cell of each token."""
    cells = np.argsort(mask, axis=1, kind="stable")
    return (np.take_along_axis(tokens, cells[..., None], axis=1), np.take_along_axis(mask, cells, axis=1), cells)


def order_tokens(obs: dict, token_order: str) -> dict:
    """``obs`` (grid-order ``tokens`` and ``mask``) with its tokens in ``token_order`` (adding ``cells``
    for ``"nonempty_first"``)."""
    if token_order == "grid":
        return obs
    if token_order != "nonempty_first":
        raise ValueError(f"token_order {token_order!r} is not valid; valid: {', '.join(TOKEN_ORDERS)}")
    out = dict(obs)
    out["tokens"], out["mask"], out["cells"] = nonempty_first(obs["tokens"], obs["mask"])
    return out


def seed_design(size: int) -> np.ndarray:
    """The first stage's seed: one rigid voxel at the centre of an empty size x size grid."""
    g = np.zeros((size, size), dtype=np.int64)
    g[(size - 1) // 2, (size - 1) // 2] = RIGID
    return g


def centre(design, size: int) -> np.ndarray:
    """``design`` placed at the centre of an empty size x size grid (the next stage's seed)."""
    d = np.asarray(design, dtype=np.int64)
    h, w = d.shape
    if h > size or w > size:
        raise ValueError(f"a {h}x{w} design does not fit a {size}x{size} grid")
    g = np.zeros((size, size), dtype=np.int64)
    r, c = (size - h) // 2, (size - w) // 2
    g[r : r + h, c : c + w] = d
    return g


def neighbourhoods(grids: np.ndarray) -> np.ndarray:
    """(N, S, S) grids -> (N, S*S, 9) Moore neighbourhoods (row-major, the cell itself in the middle)."""
    n, s, _ = grids.shape
    p = np.zeros((n, s + 2, s + 2), dtype=grids.dtype)
    p[:, 1:-1, 1:-1] = grids
    out = np.stack([p[:, dr : dr + s, dc : dc + s] for dr in range(3) for dc in range(3)], axis=-1)
    return out.reshape(n, s * s, 9)


def nca_update(grids: np.ndarray, types: np.ndarray) -> np.ndarray:
    """One NCA step: cells with a non-empty Moore neighbourhood take ``types``; the others stay empty."""
    n, s, _ = grids.shape
    alive = neighbourhoods(grids).any(axis=-1).reshape(n, s, s)
    return np.where(alive, np.asarray(types).reshape(n, s, s), 0).astype(np.int64)


class DesignControlEnv(VectorEnv):
    """N episodes of design-then-control on the stage's S x S grid, all stepped together."""

    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.SAME_STEP}

    def __init__(
        self,
        task,
        num_envs: int,
        size: int,
        seed_grid=None,
        design_steps: int = DESIGN_STEPS,
        rule: str = "nca",
        max_steps: int = 0,
        token_order: str = "grid",
    ):
        self.task = resolve_task(task)
        # the episode limit, design steps included: the task's, or a shorter one (smoke runs)
        self.max_steps = min(int(max_steps), self.task.max_steps) if max_steps else self.task.max_steps
        self.num_envs, self.size, self.design_steps = int(num_envs), int(size), int(design_steps)
        if rule not in ("nca", "direct"):
            raise ValueError(f"design rule {rule!r} is not valid; valid rules: nca, direct")
        self.rule = rule  # "direct": every cell takes the action's type (a CPPN draws the whole body)
        if token_order not in TOKEN_ORDERS:
            raise ValueError(f"token_order {token_order!r} is not valid; valid: {', '.join(TOKEN_ORDERS)}")
        self.token_order = token_order
        self.seed_grid = seed_design(size) if seed_grid is None else centre(seed_grid, size)
        placeholder = np.zeros((size, size), dtype=np.int64)
        placeholder[(size - 1) // 2, (size - 1) // 2] = H_ACT  # a valid body until the first design
        self.batch = TaskBatch(self.task, [placeholder] * self.num_envs, obs_view="modular", design_shape=(size, size))
        G, k = size * size, self.batch.single_observation_space["task"].shape[0]
        obs_spaces = {
            "phase": spaces.Box(0.0, 1.0, (1,), np.float32),
            "design": spaces.Box(0.0, 4.0, (G, 9), np.float32),
            "tokens": spaces.Box(-OBS_BOUND, OBS_BOUND, (G, 9), np.float32),
            "mask": spaces.MultiBinary(G),
            "act_mask": spaces.MultiBinary(G),
            "task": spaces.Box(-OBS_BOUND, OBS_BOUND, (k,), np.float32),
        }
        if token_order == "nonempty_first":
            obs_spaces["cells"] = spaces.Box(0, G - 1, (G,), np.int64)
        self.single_observation_space = spaces.Dict(obs_spaces)
        self.single_action_space = spaces.Box(-OBS_BOUND, OBS_BOUND, (G,), np.float32)
        self.grids = np.repeat(self.seed_grid[None], self.num_envs, axis=0)
        self.t = np.zeros(self.num_envs, dtype=np.int64)  # steps into the episode (design included)
        self.env_steps = 0
        self.designs_done = 0  # episodes that reached control
        self.designs_failed = 0  # episodes whose design became invalid
        # designs built with an empty cell: the only bodies for which the official token order and action
        # map differ from the grid order and own-cell map (docs/validation.md, the departure study)
        self.designs_with_empty = 0

    # ------------------------------------------------------------------ observations
    def _observations(self):
        design_phase = self.t < self.design_steps
        obs = self.batch.observations()
        act = np.isin(self.batch_types(), (H_ACT, V_ACT)).astype(np.int8)
        for key in ("tokens", "task"):
            obs[key][design_phase] = 0.0
        obs["mask"][design_phase] = 1
        act[design_phase] = 0
        obs["act_mask"] = act
        obs["phase"] = design_phase.astype(np.float32)[:, None]
        obs["design"] = neighbourhoods(self.grids).astype(np.float32)
        return order_tokens(obs, self.token_order)

    def batch_types(self) -> np.ndarray:
        """(N, S*S) the types of the bodies the worlds hold now."""
        return np.stack([np.asarray(b).reshape(-1) for b in self.batch.bodies])

    # ------------------------------------------------------------------ dynamics
    def reset(self, *, seed=None, options=None):
        self._reset_envs(np.arange(self.num_envs))
        return self._observations(), {}

    def _reset_envs(self, idx):
        self.grids[idx] = self.seed_grid
        self.t[idx] = 0

    def step(self, actions):
        a = np.asarray(actions, dtype=np.float64).reshape(self.num_envs, -1)
        design = self.t < self.design_steps
        n = self.num_envs
        reward = np.zeros(n)
        term, trunc = np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)
        # control envs: one simulator call for the whole batch (design-phase worlds idle along)
        ctrl_actions = np.where(design[:, None], 0.0, a)
        _, r, te, _, info = self.batch.step(ctrl_actions)
        reward[~design], term[~design] = r[~design], te[~design]
        unstable = info["unstable"] & ~design
        # design envs: the NCA's step on their grids
        built = []
        if design.any():
            d = np.flatnonzero(design)
            types = np.clip(np.rint(a[d]), 0, 4).astype(np.int64)
            if self.rule == "nca":
                self.grids[d] = nca_update(self.grids[d], types)
            else:
                self.grids[d] = types.reshape(len(d), self.size, self.size)
            for i in d:
                if not is_valid_body(self.grids[i]):
                    term[i] = True
                    self.designs_failed += 1
                elif self.t[i] + 1 == self.design_steps:
                    built.append(i)
        self.t += 1
        self.env_steps += n
        for i in built:  # the design is complete: build its world, control starts now
            self.batch.set_body(i, self.grids[i])
            self.designs_done += 1
            self.designs_with_empty += int((self.grids[i] == 0).any())
        trunc = (self.t >= self.max_steps) & ~term
        obs = self._observations()
        info = {"unstable": unstable, "design": design}
        done = term | trunc
        if done.any():
            idx = np.flatnonzero(done)
            final = np.empty(n, dtype=object)
            for i in idx:
                final[i] = {k: v[i] for k, v in obs.items()}
            info["final_obs"], info["_final_obs"] = final, done.copy()
            self._reset_envs(idx)
            obs = self._observations()
        return obs, reward, term, trunc, info

    def state_dict(self) -> dict:
        """Where every episode stands (grids, steps, the worlds' bodies and simulator state) and the
        design counters: a rebuilt env continues bit-identically after :meth:`load_state_dict`."""
        return {
            "grids": self.grids.copy(),
            "t": self.t.copy(),
            "designs_done": self.designs_done,
            "designs_failed": self.designs_failed,
            "designs_with_empty": self.designs_with_empty,
            "batch": self.batch.state_dict(),
        }

    def load_state_dict(self, d: dict) -> None:
        self.grids[...] = np.asarray(d["grids"], dtype=np.int64)
        self.t[...] = np.asarray(d["t"], dtype=np.int64)
        self.designs_done, self.designs_failed = int(d["designs_done"]), int(d["designs_failed"])
        self.designs_with_empty = int(d.get("designs_with_empty", 0))  # (not in checkpoints before 2026-12-18)
        self.batch.load_state_dict(d["batch"])
