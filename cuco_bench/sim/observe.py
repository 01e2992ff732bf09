"""What the tasks read from the simulator, for every world of a batch in one compiled call (docs/design.md,
"Tasks and observations")."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

PI_EVOGYM = 3.1415926  # EvoGym's own value of pi in its orientation estimate


@njit(cache=True, error_model="numpy")
def _orientation(pos, pos0, a, b):
    n = b - a
    cx = 0.0
    cy = 0.0
    c0x = 0.0
    c0y = 0.0
    for i in range(a, b):
        cx += pos[i, 0]
        cy += pos[i, 1]
        c0x += pos0[i, 0]
        c0y += pos0[i, 1]
    cx /= n
    cy /= n
    c0x /= n
    c0y /= n
    ang = 0.0
    msum = 0.0
    cross = 0.0
    for i in range(a, b):
        ux = pos[i, 0] - cx
        uy = pos[i, 1] - cy
        u0x = pos0[i, 0] - c0x
        u0y = pos0[i, 1] - c0y
        m = math.sqrt(ux * ux + uy * uy)
        m0 = math.sqrt(u0x * u0x + u0y * u0y)
        if m * m0 < 0.0000001:
            dot = 0.99999
        else:
            ux /= m
            uy /= m
            u0x /= m0
            u0y /= m0
            dot = ux * u0x + uy * u0y
            if dot > 1.0:
                dot = 0.99999
            elif dot < -1.0:
                dot = -0.99999
            cross += ux * u0y - uy * u0x
        ang += math.acos(dot) * m0
        msum += m0
    theta = ang / msum
    if cross > 0:
        theta = 2 * PI_EVOGYM - theta
    return theta


def orientation(pos, pos0) -> float:
    """EvoGym's orientation estimate of one object, in [0, 2*pi): the mean rotation of its points about
    their COM since ``pos0``, weighted by each point's initial distance to it; a small clockwise tilt reads
    as nearly 2*pi (EvoGym's convention). The compiled kernel the tasks' observations use."""
    pos, pos0 = np.ascontiguousarray(pos, dtype=np.float64), np.ascontiguousarray(pos0, dtype=np.float64)
    return float(_orientation(pos, pos0, 0, len(pos)))


@njit(cache=True, error_model="numpy")
def _mean_state(pos, vel, a, b, com, cvel, w):
    """COM (plain mean of the points) and mean velocity of points a..b into row w."""
    sx = 0.0
    sy = 0.0
    vx = 0.0
    vy = 0.0
    for i in range(a, b):
        sx += pos[i, 0]
        sy += pos[i, 1]
        vx += vel[i, 0]
        vy += vel[i, 1]
    n = b - a
    com[w, 0] = sx / n
    com[w, 1] = sy / n
    cvel[w, 0] = vx / n
    cvel[w, 1] = vy / n


@njit(cache=True, error_model="numpy")
def observe_batch(pos, vel, pos0, rob, box, ter, floor_d, com, cvel, theta, bcom, bvel, btheta, floor):
    """Per world w: robot COM, mean velocity and orientation; the same for its box (``box[w, 0] < 0``:
    none); and the floor view h(floor_d) under the robot's COM from the terrain points ``ter[w]``.
    On the calling thread: a microsecond or so per world never pays for a parallel region."""
    for w in range(rob.shape[0]):
        _mean_state(pos, vel, rob[w, 0], rob[w, 1], com, cvel, w)
        theta[w] = _orientation(pos, pos0, rob[w, 0], rob[w, 1])
        if box[w, 0] >= 0:
            _mean_state(pos, vel, box[w, 0], box[w, 1], bcom, bvel, w)
            btheta[w] = _orientation(pos, pos0, box[w, 0], box[w, 1])
        if floor_d > 0:
            x = com[w, 0]
            y = com[w, 1]
            for k in range(2 * floor_d + 1):
                floor[w, k] = -1.0  # highest terrain y below the COM in window k; -1: none yet
            for i in range(ter[w, 0], ter[w, 1]):
                py = pos[i, 1]
                if py >= y:
                    continue
                # window k covers x + (k - d - 0.5) * 0.1 < px < x + (k - d + 0.5) * 0.1 (open)
                for k in range(2 * floor_d + 1):
                    lo = x + (k - floor_d - 0.5) * 0.1
                    hi = x + (k - floor_d + 0.5) * 0.1
                    if lo < pos[i, 0] < hi and (floor[w, k] < 0.0 or py > floor[w, k]):
                        floor[w, k] = py
            for k in range(2 * floor_d + 1):
                if floor[w, k] < 0.0:
                    floor[w, k] = 0.5
                else:
                    floor[w, k] = min(max(y - floor[w, k], 0.0), 0.5)
