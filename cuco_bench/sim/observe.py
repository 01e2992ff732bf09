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
def observe_objects(pos, vel, pos0, rng, com, cvel, theta):
    """Per row k of ``rng`` (point ranges [start, end), one per object of every world): the object's COM
    (the plain mean of its points), mean velocity and orientation into row k of ``com``, ``cvel`` and
    ``theta``. On the calling thread: a microsecond or so per object never pays for a parallel region."""
    for k in range(rng.shape[0]):
        _mean_state(pos, vel, rng[k, 0], rng[k, 1], com, cvel, k)
        theta[k] = _orientation(pos, pos0, rng[k, 0], rng[k, 1])


@njit(cache=True, error_model="numpy")
def terrain_view(pos, com, rng, d, below, out):
    """EvoGym's floor (``below``) or ceiling view of world w for every row w of ``com`` (the robot's COM):
    for each window k = 0 .. 2d, one voxel wide and centred at the COM's x + (k - d) * 0.1 (open), the
    distance from the COM down to the highest (up to the lowest) of the terrain points ``rng[w]`` (point
    ranges of the objects that count as terrain) beyond it, clipped to [0, 0.5]; 0.5 where there is none."""
    for w in range(com.shape[0]):
        x = com[w, 0]
        y = com[w, 1]
        for k in range(2 * d + 1):
            found = False
            best = 0.0
            lo = x + (k - d - 0.5) * 0.1
            hi = x + (k - d + 0.5) * 0.1
            for j in range(rng.shape[1]):
                for i in range(rng[w, j, 0], rng[w, j, 1]):
                    py = pos[i, 1]
                    if below:
                        if py >= y or not (lo < pos[i, 0] < hi):
                            continue
                        if not found or py > best:
                            best = py
                            found = True
                    else:
                        if py <= y or not (lo < pos[i, 0] < hi):
                            continue
                        if not found or py < best:
                            best = py
                            found = True
            if not found:
                out[w, k] = 0.5
            elif below:
                out[w, k] = min(max(y - best, 0.0), 0.5)
            else:
                out[w, k] = min(max(best - y, 0.0), 0.5)
