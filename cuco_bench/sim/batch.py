"""Many worlds stepped by one compiled call; one world is a batch of one.

>>> from cuco_bench.sim import BatchSim, walker_world
>>> sim = BatchSim([walker_world([[3, 3], [3, 3]])])
>>> unstable = sim.step([np.full(4, 1.2)])       # one action array (EvoGym ratios) per world
>>> sim.com(0)                                    # robot centre of mass of world 0

Actions are EvoGym actuation ratios, clipped to [0.6, 1.6]; one array per world with one entry per
actuator (actuator i = the i-th actuator of the body in row-major order).
"""

from __future__ import annotations

import time

import numba
import numpy as np

from .kernels import BIN_SCRATCH_PER_VOXEL, BIN_SCRATCH_PER_WORLD, clip_actions, step_batch, step_batch_serial
from .observe import orientation
from .world import World

# A call with less work than this (springs x environment steps, over the whole batch: about 40 Walker W5
# world-steps, some 7 ms of one core) runs on the calling thread alone. A parallel region waits at its
# end for every thread; one environment step of a few worlds is a fraction of a millisecond of work,
# and on a busy machine a thread the OS has descheduled makes that wait many times longer than the
# work (with one competing process, 4 worlds ran 4x slower on 2 threads than on one).
PARALLEL_MIN_WORK = 4096
# Point and spring indices the kernels only index with are unsigned: numba checks every signed index for
# a negative value to wrap around, and skipping that makes a step 10-15 % faster (docs/performance.md).
INDEX = np.uint64


def _cat(arrays, width_shape, dtype):
    arrays = [np.asarray(a) for a in arrays]
    if not arrays:
        return np.zeros((0,) + width_shape, dtype=dtype)
    return np.ascontiguousarray(np.concatenate(arrays).astype(dtype, copy=False))


def _offsets(sizes):
    return np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)


class BatchSim:
    """A batch of independent worlds (any mix of bodies and terrains) with flat struct-of-arrays state."""

    # None: each call runs on numba's threads only if its work pays for it (PARALLEL_MIN_WORK);
    # True / False: always / never (benchmarks). The numbers are the same either way.
    parallel: bool | None = None

    def __init__(self, worlds: list[World]):
        if len(worlds) == 0:
            raise ValueError("a BatchSim needs at least one world")
        self.worlds = list(worlds)
        self._build()

    # ------------------------------------------------------------------ construction
    def _build(self):
        ws = self.worlds
        nmov = np.array([w.n_points for w in ws], dtype=np.int64)
        nter = np.array([len(w.tpos) for w in ws], dtype=np.int64)
        self.w_pts = _offsets(nmov + nter)
        self.w_nmov = nmov
        self.w_spr = _offsets([len(w.spring_L0) for w in ws])
        self.w_act = _offsets([w.n_actuators for w in ws])
        self.w_rig = _offsets([len(w.rigid_sides) for w in ws])
        self.w_vox = _offsets([len(w.vox_type) for w in ws])
        self.w_obj = _offsets([len(w.obj_vox) for w in ws])
        w_tvox = _offsets([len(w.tvox_pts) for w in ws])
        self.w_grid = _offsets([w.width * w.height for w in ws])[:-1]
        self.w_gw = np.array([w.width for w in ws], dtype=np.int64)
        self.w_gh = np.array([w.height for w in ws], dtype=np.int64)
        self.w_vert = _offsets([len(w.vert_start) for w in ws])[:-1]
        w_items = _offsets([len(w.vert_items) for w in ws])

        p = self.w_pts
        # moving points of world i are p[i] .. p[i]+nmov[i]; its terrain points follow them
        self.pos0 = _cat([np.concatenate([w.pos0, w.tpos]) for w in ws], (2,), np.float64)
        # pinned: the fixed voxels' points of moving objects (terrain points are never integrated)
        self.pinned = _cat([np.concatenate([w.pinned, np.zeros(len(w.tpos), bool)]) for w in ws], (), np.bool_)
        self.sa = _cat([w.spring_ab[:, 0] + p[i] for i, w in enumerate(ws)], (), INDEX)
        self.sb = _cat([w.spring_ab[:, 1] + p[i] for i, w in enumerate(ws)], (), INDEX)
        self.L0 = _cat([w.spring_L0 for w in ws], (), np.float64)
        self.ks = _cat([w.spring_k for w in ws], (), np.float64)
        self.act_springs = _cat([w.act_springs + self.w_spr[i] for i, w in enumerate(ws)], (2,), INDEX)
        self.rigid = _cat([w.rigid_sides + self.w_spr[i] for i, w in enumerate(ws)], (), INDEX)
        self.vox_pts = _cat([w.vox_pts + p[i] for i, w in enumerate(ws)], (4,), INDEX)
        self.vox_surf = _cat([w.vox_side_surf for w in ws], (4,), np.bool_)
        self.vox_ab = _cat([w.vox_side_ab + p[i] for i, w in enumerate(ws)], (4, 2), INDEX)
        self.vox_rc = _cat([w.vox_rc for w in ws], (2,), np.int64)
        self.vox_surface = _cat([w.vox_surface for w in ws], (), np.bool_)
        self.obj_vox = _cat([w.obj_vox + self.w_vox[i] for i, w in enumerate(ws)], (2,), np.int64)
        self.obj_robot = _cat([w.obj_is_robot for w in ws], (), np.bool_)
        self.obj_nsurf = _cat([w.obj_n_surface for w in ws], (), np.int64)
        tp = [p[i] + nmov[i] for i in range(len(ws))]  # first terrain point of each world
        self.tvox_pts = _cat([w.tvox_pts + tp[i] for i, w in enumerate(ws)], (4,), INDEX)
        self.tvox_surf = _cat([w.tvox_side_surf for w in ws], (4,), np.bool_)
        self.tvox_ab = _cat([w.tvox_side_ab + tp[i] for i, w in enumerate(ws)], (4, 2), INDEX)
        self.cell_tvox = _cat(
            [np.where(w.cell_tvox >= 0, w.cell_tvox + w_tvox[i], -1).ravel() for i, w in enumerate(ws)], (), np.int64
        )
        self.vert_start = _cat([w.vert_start + w_items[i] for i, w in enumerate(ws)], (), np.int64)
        self.vert_items = _cat([w.vert_items + np.array([w_tvox[i], 0]) for i, w in enumerate(ws)], (2,), np.int64)

        n, s, v = len(self.pos0), len(self.L0), len(self.vox_pts)
        self.pos = self.pos0.copy()
        self.vel = np.zeros((n, 2))
        self.vtrue = np.zeros((n, 2))
        self._snap_pos = np.zeros((n, 2))
        self._snap_vel = np.zeros((n, 2))
        self.scratch = [np.zeros((n, 2)) for _ in range(8)]  # stage x, v, acc, k sums, contact, delta, start
        self.contact_boxes = np.zeros((max(v, 1), 4))
        self.contact_object_boxes = np.zeros((max(len(self.obj_vox), 1), 5))  # box, and 1.0 when it holds no NaN
        self.contact_bins = np.zeros(BIN_SCRATCH_PER_VOXEL * v + BIN_SCRATCH_PER_WORLD * len(ws), dtype=np.int64)
        self.goal = self.L0.copy()
        self._leq = self.L0.copy()
        self._act_count = np.zeros(s, dtype=np.int64)
        self.unstable = np.zeros(len(ws), dtype=np.bool_)
        self._actions = np.ones(int(self.w_act[-1]))
        self.kernel_seconds = getattr(self, "kernel_seconds", 0.0)  # time spent in the compiled step

    # ------------------------------------------------------------------ stepping
    @property
    def n_worlds(self) -> int:
        return len(self.worlds)

    def n_actuators(self, w: int) -> int:
        return int(self.w_act[w + 1] - self.w_act[w])

    def set_actions(self, actions) -> None:
        """Set every world's actions: a list with one array per world, or one flat array of all of them."""
        if isinstance(actions, np.ndarray) and actions.ndim == 1 and actions.dtype != object:
            flat = np.asarray(actions, dtype=np.float64)
            if flat.shape != self._actions.shape:
                raise ValueError(
                    f"expected {len(self._actions)} actions in all (one per actuator of every "
                    f"world), got an array of shape {flat.shape}"
                )
        else:
            actions = list(actions)
            if len(actions) != self.n_worlds:
                raise ValueError(f"expected one action array per world ({self.n_worlds}), got {len(actions)}")
            parts = []
            for w, a in enumerate(actions):
                a = np.asarray(a, dtype=np.float64).reshape(-1) if np.ndim(a) <= 1 else np.asarray(a)
                if a.shape != (self.n_actuators(w),):
                    raise ValueError(
                        f"world {w}: expected an action of shape ({self.n_actuators(w)},) "
                        f"(one per actuator), got shape {np.shape(a)}"
                    )
                parts.append(a)
            flat = np.concatenate(parts) if parts else np.zeros(0)
        bad = clip_actions(flat, self._actions)
        if bad >= 0:
            raise ValueError(f"actions must be finite; got {flat[bad]} at position {bad}")

    def step(self, actions=None, n_steps: int = 1) -> np.ndarray:
        """Advance every world by ``n_steps`` environment steps; returns the per-world unstable flags."""
        if actions is not None:
            self.set_actions(actions)
        sx = self.scratch
        kernel = step_batch if self.uses_threads(n_steps) else step_batch_serial
        t0 = time.perf_counter()
        kernel(
            int(n_steps),
            self._actions,
            self.unstable,
            self.pos,
            self.vel,
            self.vtrue,
            self._snap_pos,
            self._snap_vel,
            sx[0],
            sx[1],
            sx[2],
            sx[3],
            sx[4],
            sx[5],
            sx[6],
            sx[7],
            self.contact_boxes,
            self.contact_object_boxes,
            self.goal,
            self._leq,
            self._act_count,
            self.w_pts,
            self.w_nmov,
            self.w_spr,
            self.w_act,
            self.w_rig,
            self.w_vox,
            self.w_obj,
            self.sa,
            self.sb,
            self.L0,
            self.ks,
            self.pinned,
            self.act_springs,
            self.rigid,
            self.vox_pts,
            self.vox_surf,
            self.vox_ab,
            self.vox_rc,
            self.vox_surface,
            self.obj_vox,
            self.obj_robot,
            self.obj_nsurf,
            self.tvox_pts,
            self.tvox_surf,
            self.tvox_ab,
            self.w_grid,
            self.w_gw,
            self.w_gh,
            self.cell_tvox,
            self.w_vert,
            self.vert_start,
            self.vert_items,
            self.contact_bins,
        )
        self.kernel_seconds += time.perf_counter() - t0
        return self.unstable.copy()

    def uses_threads(self, n_steps: int = 1) -> bool:
        """Does a call of ``n_steps`` environment steps spread the worlds over numba's threads?"""
        if self.parallel is not None:
            return self.parallel
        return len(self.L0) * int(n_steps) >= PARALLEL_MIN_WORK and numba.get_num_threads() > 1

    def reset(self, worlds=None) -> None:
        """Return the given worlds (all by default) to their initial state (at rest, goals at rest length)."""
        idx = range(self.n_worlds) if worlds is None else np.atleast_1d(worlds)
        for w in idx:
            a, b = self._point_range(w)
            self.pos[a:b] = self.pos0[a:b]
            self.vel[a:b] = 0.0
            self.vtrue[a:b] = 0.0
            s0, s1 = self.w_spr[w], self.w_spr[w + 1]
            self.goal[s0:s1] = self.L0[s0:s1]
            self.unstable[w] = False

    def replace_world(self, w: int, world: World) -> None:
        """Put a new world in slot ``w`` (e.g. a new body); every world is reset to its initial state
        only where it is new: the others keep their state."""
        pos, vel, vtrue, goal = self.pos.copy(), self.vel.copy(), self.vtrue.copy(), self.goal.copy()
        old = [(self._point_range(i), (self.w_spr[i], self.w_spr[i + 1])) for i in range(self.n_worlds)]
        self.worlds[w] = world
        self._build()
        for i in range(self.n_worlds):
            if i == w:
                continue
            (a, b), (s0, s1) = old[i]
            c, d = self._point_range(i)
            self.pos[c:d], self.vel[c:d], self.vtrue[c:d] = pos[a:b], vel[a:b], vtrue[a:b]
            t0 = self.w_spr[i]
            self.goal[t0 : t0 + (s1 - s0)] = goal[s0:s1]

    # the arrays that carry a batch's state from one environment step to the next (the rest is built from
    # the worlds, or is scratch that every step overwrites)
    STATE = ("pos", "vel", "vtrue", "goal", "_leq", "unstable")

    @property
    def leq(self) -> np.ndarray:
        """Every spring's relaxed rest length, as the last substep left it (the kernel's working array)."""
        return self._leq

    def state_dict(self) -> dict:
        """The batch's dynamic state (copies): with the same worlds, :meth:`load_state_dict` continues
        bit-identically from here."""
        return {k: getattr(self, k).copy() for k in self.STATE}

    def load_state_dict(self, d: dict) -> None:
        for k in self.STATE:
            cur = getattr(self, k)
            new = np.asarray(d[k], dtype=cur.dtype)
            if new.shape != cur.shape:
                raise ValueError(f"simulator state {k!r} has shape {new.shape}, these worlds need {cur.shape}")
            cur[...] = new

    # ------------------------------------------------------------------ state access
    def _point_range(self, w: int) -> tuple[int, int]:
        a = int(self.w_pts[w])
        return a, a + int(self.w_nmov[w])

    def object_slice(self, w: int, obj=0) -> slice:
        """The points of one object of world w among the batch's: a moving object by its index (0 = the
        robot) or any object, moving or static, by its name."""
        a = int(self.w_pts[w])
        if isinstance(obj, str):
            lo, hi = self.worlds[w].point_range(obj)
        else:
            lo, hi = self.worlds[w].obj_points[obj]
        return slice(a + int(lo), a + int(hi))

    def positions(self, w: int, obj=None) -> np.ndarray:
        """(n, 2) positions of the moving points of world w (or of one of its objects: an index, 0 = the
        robot, or a name)."""
        sl = slice(*self._point_range(w)) if obj is None else self.object_slice(w, obj)
        return self.pos[sl].copy()

    def velocities(self, w: int, obj=None) -> np.ndarray:
        """(n, 2) integrator velocities of the moving points of world w (or of one object)."""
        sl = slice(*self._point_range(w)) if obj is None else self.object_slice(w, obj)
        return self.vel[sl].copy()

    def com(self, w: int, obj=0) -> np.ndarray:
        """Centre of mass of an object: the plain mean of its points (all masses are equal)."""
        return self.pos[self.object_slice(w, obj)].mean(axis=0)

    def com_velocity(self, w: int, obj=0) -> np.ndarray:
        """Mean integrator velocity of an object's points."""
        return self.vel[self.object_slice(w, obj)].mean(axis=0)

    def orientation(self, w: int, obj=0) -> float:
        """EvoGym's orientation estimate of an object in [0, 2*pi)."""
        sl = self.object_slice(w, obj)
        return orientation(self.pos[sl], self.pos0[sl])

    def voxel_corners(self, w: int, obj: int = 0) -> np.ndarray:
        """(v, 4, 2) corner positions (TL, TR, BR, BL) of an object's voxels, in row-major body order."""
        lo, hi = self.worlds[w].obj_vox[obj]
        pts = self.vox_pts[int(self.w_vox[w]) + lo : int(self.w_vox[w]) + hi]
        return self.pos[pts].copy()
