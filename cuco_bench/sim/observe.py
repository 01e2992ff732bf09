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
def terrain_view(pos, rob, rng, d, below, out):
    """EvoGym's floor (``below``) or ceiling view of world w for every row w of ``rob`` (the robot's point
    range), computed as EvoGym computes it, in voxel units (a position / 0.1, as EvoGym's simulator hands
    them to its tasks), so that a window's edge falls on the same side of a terrain point as there: for
    each window k = 0 .. 2d, one voxel wide and centred at the COM's x + (k - d) voxels (open at both
    ends), the distance from the COM down to the highest (up to the lowest) of the points ``rng[w]``
    (point ranges of the objects that count as terrain) beyond it, clipped to [0, 5] voxels and given in
    length units (times 0.1): at most 0.5, where there is none."""
    for w in range(rob.shape[0]):
        n = rob[w, 1] - rob[w, 0]
        x = 0.0
        y = 0.0
        for i in range(rob[w, 0], rob[w, 1]):
            x += pos[i, 0] / 0.1
            y += pos[i, 1] / 0.1
        x /= n
        y /= n
        for k in range(2 * d + 1):
            j = k - d
            found = False
            best = 0.0
            for r in range(rng.shape[1]):
                for i in range(rng[w, r, 0], rng[w, r, 1]):
                    px = pos[i, 0] / 0.1
                    py = pos[i, 1] / 0.1
                    if not (px > x - (d + 0.5) and px < x + (d + 0.5)):
                        continue
                    if not (px > x + (j - 0.5) and px < x + (j + 0.5)):
                        continue
                    if below and py < y and (not found or py > best):
                        best = py
                        found = True
                    elif not below and py > y and (not found or py < best):
                        best = py
                        found = True
            if below:
                e = best if found else -5.0 + y
                e = y - e
            else:
                e = best if found else 5.0 + y
                e = e - y
            out[w, k] = min(max(e, 0.0), 5.0) * 0.1


@njit(cache=True, error_model="numpy")
def _cross3(pos, o, a, b):
    return (pos[a, 0] - pos[o, 0]) * (pos[b, 1] - pos[o, 1]) - (pos[a, 1] - pos[o, 1]) * (pos[b, 0] - pos[o, 0])


@njit(cache=True, error_model="numpy")
def hull_areas(pos, rng, out):
    """The area of the convex hull of the points ``rng[k]`` (a range [start, end) of ``pos``) into
    ``out[k]`` (Andrew's monotone chain; 0 for fewer than three points or all on one line)."""
    for k in range(rng.shape[0]):
        a = rng[k, 0]
        n = rng[k, 1] - a
        order = np.empty(n, dtype=np.int64)
        for i in range(n):
            order[i] = a + i
        # sort by x, then y (an insertion sort: a robot has tens of points)
        for i in range(1, n):
            j = i
            while j > 0 and (
                pos[order[j - 1], 0] > pos[order[j], 0]
                or (pos[order[j - 1], 0] == pos[order[j], 0] and pos[order[j - 1], 1] > pos[order[j], 1])
            ):
                t = order[j]
                order[j] = order[j - 1]
                order[j - 1] = t
                j -= 1
        hull = np.empty(2 * n + 1, dtype=np.int64)
        m = 0
        for i in range(n):  # lower hull
            while m >= 2 and _cross3(pos, hull[m - 2], hull[m - 1], order[i]) <= 0.0:
                m -= 1
            hull[m] = order[i]
            m += 1
        low = m + 1
        for i in range(n - 2, -1, -1):  # upper hull
            while m >= low and _cross3(pos, hull[m - 2], hull[m - 1], order[i]) <= 0.0:
                m -= 1
            hull[m] = order[i]
            m += 1
        area = 0.0
        for i in range(m - 1):
            p = hull[i]
            q = hull[i + 1]
            area += pos[p, 0] * pos[q, 1] - pos[q, 0] * pos[p, 1]
        out[k] = 0.5 * area if n >= 3 else 0.0


@njit(cache=True, error_model="numpy")
def spans(pos, rng, axis, out):
    """The extent (largest minus smallest coordinate ``axis``) of the points ``rng[k]`` into ``out[k]``."""
    for k in range(rng.shape[0]):
        lo = pos[rng[k, 0], axis]
        hi = lo
        for i in range(rng[k, 0] + 1, rng[k, 1]):
            lo = min(lo, pos[i, axis])
            hi = max(hi, pos[i, axis])
        out[k] = hi - lo
