"""The compiled hot path: EvoGym's substep, for a batch of heterogeneous worlds in one call.

Every array is flat over the whole batch and every index in it is global; ``w_*`` arrays hold each
world's range (world ``w`` owns points ``w_pts[w] .. w_pts[w+1]``, of which the first ``w_nmov[w]``
move and the rest are its fixed terrain points). Worlds are independent: :func:`step_batch` spreads
them over numba's threads (``prange``), :func:`step_batch_serial` runs them on the calling thread,
and a world's numbers depend neither on what else is in the batch nor on which of the two ran it.

One substep (docs/design.md, "The simulator"), in EvoGym's order:
contact forces (held over the RK4 stages) -> rest-length relaxation -> RK4 (springs, drag, gravity,
contact, ground) -> pinned points back -> strain limits -> rigid-side limits -> finite-difference
velocity. The instability rule is checked on the bounding boxes taken at the start of the substep;
an unstable environment step is undone (positions and velocities of the last completed step are
restored).

Pinned points (those of a moving object's fixed voxels) take part in the RK4 stages as any point does,
and are then put back where the substep found them, at rest; the strain limits leave them where they
are, while the rigid-side limits move them as any point (so a fixed voxel beside a rigid one yields
to it), as EvoGym's own simulator does.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from . import constants as C

# The kernels allocate nothing, so numba's reference counting of arrays is off (``_nrt``): with it, each
# call from one kernel to another increments and then decrements a count per array argument, atomically,
# some 70 times a substep (3-11 % of a step, docs/performance.md).
JIT = {"cache": True, "error_model": "numpy", "_nrt": False}
_EPS_GRID = 1e-7  # slack when mapping a coordinate to grid cells/vertices; the exact tests decide
BIN_MIN_PAIRS = 2048  # object pairs with this many surface-voxel pairs are binned (a few big objects)
BIN_SCRATCH_PER_VOXEL = 15  # integers of contact_kernel's ``bins`` scratch per voxel ...
BIN_SCRATCH_PER_WORLD = 17  # ... and per world


@njit(inline="always", **JIT)
def _cross(ax, ay, bx, by):
    return ax * by - ay * bx


@njit(inline="always", **JIT)
def _inside(pos, quad, q, px, py):
    """EvoGym's point-in-voxel test: p in triangle TL-TR-BR or TL-BR-BL, boundary included."""
    tlx = pos[quad[q, 0], 0] - px
    tly = pos[quad[q, 0], 1] - py
    trx = pos[quad[q, 1], 0] - px
    try_ = pos[quad[q, 1], 1] - py
    brx = pos[quad[q, 2], 0] - px
    bry = pos[quad[q, 2], 1] - py
    blx = pos[quad[q, 3], 0] - px
    bly = pos[quad[q, 3], 1] - py
    a = _cross(tlx, tly, trx, try_)
    b = _cross(trx, try_, brx, bry)
    c = _cross(brx, bry, tlx, tly)
    if c * a >= 0.0 and c * b >= 0.0:
        return True
    d = _cross(tlx, tly, blx, bly)
    e = _cross(blx, bly, brx, bry)
    return c * d >= 0.0 and c * e >= 0.0


@njit(**JIT)
def _intersecting(pos, a1, b1, a2, b2):
    """Do segments a1-b1 and a2-b2 cross (ends included)? Near-parallel pairs do not."""
    d1x = pos[b1, 0] - pos[a1, 0]
    d1y = pos[b1, 1] - pos[a1, 1]
    d2x = pos[b2, 0] - pos[a2, 0]
    d2y = pos[b2, 1] - pos[a2, 1]
    det = -d1x * d2y + d2x * d1y
    if abs(det) < C.PARALLEL_TOL:
        return False
    xd = pos[a2, 0] - pos[a1, 0]
    yd = pos[a2, 1] - pos[a1, 1]
    t = (-d2y * xd + d2x * yd) / det
    s = (-d1y * xd + d1x * yd) / det
    return 0.0 <= t and t <= 1.0 and 0.0 <= s and s <= 1.0


@njit(**JIT)
def _dist_line(pos, p, a, b):
    """Distance from point p to the infinite line through a and b (1000 for a degenerate side)."""
    bx = pos[b, 0] - pos[a, 0]
    by = pos[b, 1] - pos[a, 1]
    base = math.sqrt(bx * bx + by * by)
    if base < 0.000001:
        return 1000.0
    sx = pos[p, 0] - pos[a, 0]
    sy = pos[p, 1] - pos[a, 1]
    return abs(bx * sy - sx * by) / base


@njit(**JIT)
def _contact(pos, vtrue, cf, a_pts, a_ab, ai, slot, b_pts, b_surf, b_ab, bi, weight):
    """Corner ``slot`` of voxel A (row ``ai`` of a_pts), inside voxel B: EvoGym's point-in-voxel contact.

    Callers test first (:func:`_touches`): most candidate corners are shared or outside.
    """
    p = a_pts[ai, slot]
    # A's two sides that meet at p: top/left, top/right, bottom/right, bottom/left
    s1 = 0
    s2 = 3
    if slot == 1:
        s2 = 1
    elif slot == 2:
        s1 = 2
        s2 = 1
    elif slot == 3:
        s1 = 2
    best = -1
    best_d = 0.0
    for t in range(4):  # B's surface sides crossing one of them; the nearest wins, ties to the first
        if not b_surf[bi, t]:
            continue
        ea = b_ab[bi, t, 0]
        eb = b_ab[bi, t, 1]
        if not (
            _intersecting(pos, a_ab[ai, s1, 0], a_ab[ai, s1, 1], ea, eb)
            or _intersecting(pos, a_ab[ai, s2, 0], a_ab[ai, s2, 1], ea, eb)
        ):
            continue
        d = _dist_line(pos, p, ea, eb)
        if best < 0 or d < best_d:
            best = t
            best_d = d
    if best < 0:
        return
    ea = b_ab[bi, best, 0]
    eb = b_ab[bi, best, 1]
    sx = pos[eb, 0] - pos[ea, 0]
    sy = pos[eb, 1] - pos[ea, 1]
    sl = math.sqrt(sx * sx + sy * sy)
    nx = -sy / sl  # the side's direction rotated +90 degrees
    ny = sx / sl
    fn = C.CONTACT_K * (C.CONTACT_BASE + best_d)
    # normal force and damping of each point's own normal velocity
    dp = C.CONTACT_DAMPING * (nx * vtrue[p, 0] + ny * vtrue[p, 1])
    da = C.CONTACT_DAMPING * (nx * vtrue[ea, 0] + ny * vtrue[ea, 1])
    db = C.CONTACT_DAMPING * (nx * vtrue[eb, 0] + ny * vtrue[eb, 1])
    # friction along the point's tangential velocity
    tx = -ny
    ty = nx
    vt = tx * vtrue[p, 0] + ty * vtrue[p, 1]
    if vt < 0.0:
        vt = -vt
        tx = -tx
        ty = -ty
    ff = -C.CONTACT_FRICTION * C.FRICTION_DYN * fn * math.tanh(vt / (C.FRICTION_DYN * fn))
    fx = fn * nx + ff * tx
    fy = fn * ny + ff * ty
    cf[p, 0] += weight * (fx - dp * nx)
    cf[p, 1] += weight * (fy - dp * ny)
    cf[ea, 0] -= weight * (0.5 * fx + 0.5 * da * nx)
    cf[ea, 1] -= weight * (0.5 * fy + 0.5 * da * ny)
    cf[eb, 0] -= weight * (0.5 * fx + 0.5 * db * nx)
    cf[eb, 1] -= weight * (0.5 * fy + 0.5 * db * ny)


@njit(inline="always", **JIT)
def _touches(pos, a_pts, ai, slot, b_pts, bi):
    """Is corner ``slot`` of voxel A inside voxel B, and not one of B's own points?"""
    p = a_pts[ai, slot]
    if b_pts[bi, 0] == p or b_pts[bi, 1] == p or b_pts[bi, 2] == p or b_pts[bi, 3] == p:
        return False
    return _inside(pos, b_pts, bi, pos[p, 0], pos[p, 1])


@njit(inline="always", **JIT)
def _overlap(bb, i, j):
    return not (bb[i, 0] > bb[j, 2] or bb[i, 2] < bb[j, 0] or bb[i, 1] > bb[j, 3] or bb[i, 3] < bb[j, 1])


@njit(inline="always", **JIT)
def _box_is_finite(bb, v):
    return math.isfinite(bb[v, 0]) and math.isfinite(bb[v, 1]) and math.isfinite(bb[v, 2]) and math.isfinite(bb[v, 3])


@njit(inline="always", **JIT)
def _object_boxes(bb, vox_surface, obj_vox, obj_bb, o0, o1):
    """Each object's box around its surface voxels' boxes into ``obj_bb[o, :4]``, and in ``obj_bb[o, 4]``
    1.0 when none of those boxes holds a NaN, else 0.0."""
    for o in range(o0, o1):
        lox = math.inf
        loy = math.inf
        hix = -math.inf
        hiy = -math.inf
        numbers = True
        for v in range(obj_vox[o, 0], obj_vox[o, 1]):
            if vox_surface[v]:
                numbers = numbers and bb[v, 0] == bb[v, 0] and bb[v, 1] == bb[v, 1]
                numbers = numbers and bb[v, 2] == bb[v, 2] and bb[v, 3] == bb[v, 3]
                lox = min(lox, bb[v, 0])
                loy = min(loy, bb[v, 1])
                hix = max(hix, bb[v, 2])
                hiy = max(hiy, bb[v, 3])
        obj_bb[o, 0] = lox
        obj_bb[o, 1] = loy
        obj_bb[o, 2] = hix
        obj_bb[o, 3] = hiy
        obj_bb[o, 4] = 1.0 if numbers else 0.0


@njit(inline="always", **JIT)
def _apart(obj_bb, oa, ob):
    """Are objects oa and ob surely out of contact: do their boxes (:func:`_object_boxes`) not meet?
    Each voxel box lies inside its object's, so no voxel box of one then meets one of the other's.
    False when a box holds a NaN (a comparison with NaN decides nothing)."""
    if obj_bb[oa, 4] == 0.0 or obj_bb[ob, 4] == 0.0:
        return False
    return not _overlap(obj_bb, oa, ob)


@njit(inline="always", **JIT)
def _cell(x, lo, h, n):
    """The bin (0 .. n-1) of coordinate x in bins of width h from lo; never decreases as x grows."""
    return int(min(max((x - lo) / h, 0.0), n - 1.0))


@njit(**JIT)
def _object_pair_binned(
    pos,
    vtrue,
    cf,
    bb,
    obj_bb,
    vox_pts,
    vox_surf,
    vox_ab,
    vox_rc,
    vox_surface,
    obj_vox,
    oa,
    ob,
    weight,
    bins,
    base,
    n,
    v0,
):
    """Contacts between the surface voxels of objects oa and ob (of one with itself when oa == ob), with
    ob's surface voxels binned in a grid, so that each i of oa tests only the voxels in the bins its box
    covers: the same pairs as testing every one, in the same order (i in order, and j after i in order),
    and the same self-overlap count, which it returns. Returns -1, having done nothing, when one of ob's
    boxes is not finite, when ob is too spread out for the scratch, or when no scratch is given.

    Bins are as wide as ob's widest voxel box. Voxels whose boxes meet share a point (the larger of
    their low corners), and the bin of a coordinate never decreases as it grows, so that point's bin is
    in the range of both. ``bins[base:]``: bin starts (4 n + 17), binned voxels (9 n), marks (n) and
    candidates (n), for a world of n voxels whose first is v0."""
    if base + BIN_SCRATCH_PER_VOXEL * n + BIN_SCRATCH_PER_WORLD > len(bins):
        return -1  # no scratch given (an empty ``bins`` turns binning off)
    same = oa == ob
    lox = obj_bb[ob, 0]
    loy = obj_bb[ob, 1]
    hix = obj_bb[ob, 2]
    hiy = obj_bb[ob, 3]
    h = 0.0
    for j in range(obj_vox[ob, 0], obj_vox[ob, 1]):
        if vox_surface[j]:
            h = max(h, bb[j, 2] - bb[j, 0], bb[j, 3] - bb[j, 1])
    if not (obj_bb[ob, 4] == 1.0 and h > 0.0):  # a NaN, or an infinite box (then h or fx is not finite)
        return -1
    fx = (hix - lox) / h + 1.0
    fy = (hiy - loy) / h + 1.0
    if not fx * fy <= 4.0 * n + 16.0:
        return -1
    nx = int(fx)
    ny = int(fy)
    nc = nx * ny
    starts = base
    items = base + 4 * n + 17
    mark = items + 9 * n
    cand = mark + n
    for c in range(nc + 1):
        bins[starts + c] = 0
    for j in range(obj_vox[ob, 0], obj_vox[ob, 1]):  # count each bin's voxels
        if vox_surface[j]:
            bins[mark + j - v0] = -1
            for cy in range(_cell(bb[j, 1], loy, h, ny), _cell(bb[j, 3], loy, h, ny) + 1):
                for cx in range(_cell(bb[j, 0], lox, h, nx), _cell(bb[j, 2], lox, h, nx) + 1):
                    bins[starts + cy * nx + cx + 1] += 1
    for c in range(nc):
        bins[starts + c + 1] += bins[starts + c]
    if bins[starts + nc] > 9 * n:
        return -1
    for j in range(obj_vox[ob, 0], obj_vox[ob, 1]):  # fill, advancing each bin's start past its voxels
        if vox_surface[j]:
            for cy in range(_cell(bb[j, 1], loy, h, ny), _cell(bb[j, 3], loy, h, ny) + 1):
                for cx in range(_cell(bb[j, 0], lox, h, nx), _cell(bb[j, 2], lox, h, nx) + 1):
                    c = starts + cy * nx + cx
                    bins[items + bins[c]] = j
                    bins[c] += 1
    for c in range(nc, 0, -1):  # each bin's start back where it was
        bins[starts + c] = bins[starts + c - 1]
    bins[starts] = 0

    count = 0
    for i in range(obj_vox[oa, 0], obj_vox[oa, 1]):
        if not vox_surface[i]:
            continue
        k = 0
        if not _box_is_finite(bb, i):  # its bins are unknown: every j, as the plain loop has them
            for j in range(i + 1 if same else obj_vox[ob, 0], obj_vox[ob, 1]):
                if vox_surface[j]:
                    bins[cand + k] = j
                    k += 1
        else:
            for cy in range(_cell(bb[i, 1], loy, h, ny), _cell(bb[i, 3], loy, h, ny) + 1):
                for cx in range(_cell(bb[i, 0], lox, h, nx), _cell(bb[i, 2], lox, h, nx) + 1):
                    c = starts + cy * nx + cx
                    for it in range(bins[c], bins[c + 1]):
                        j = bins[items + it]
                        if (same and j <= i) or bins[mark + j - v0] == i:
                            continue
                        bins[mark + j - v0] = i
                        q = k  # j into the candidates, kept in order
                        while q > 0 and bins[cand + q - 1] > j:
                            bins[cand + q] = bins[cand + q - 1]
                            q -= 1
                        bins[cand + q] = j
                        k += 1
        for q in range(k):
            j = bins[cand + q]
            if not _overlap(bb, i, j):
                continue
            if same and (abs(vox_rc[i, 0] - vox_rc[j, 0]) > 1 or abs(vox_rc[i, 1] - vox_rc[j, 1]) > 1):
                count += 2  # ordered pairs of non-adjacent surface voxels whose boxes overlap
            for s in range(4):
                if _touches(pos, vox_pts, i, s, vox_pts, j):
                    _contact(pos, vtrue, cf, vox_pts, vox_ab, i, s, vox_pts, vox_surf, vox_ab, j, weight)
                if _touches(pos, vox_pts, j, s, vox_pts, i):
                    _contact(pos, vtrue, cf, vox_pts, vox_ab, j, s, vox_pts, vox_surf, vox_ab, i, weight)
    return count


@njit(**JIT)
def contact_kernel(
    w,
    pos,
    vtrue,
    cf,
    bb,
    obj_bb,
    w_vox,
    w_obj,
    vox_pts,
    vox_surf,
    vox_ab,
    vox_rc,
    vox_surface,
    obj_vox,
    obj_robot,
    obj_nsurf,
    tvox_pts,
    tvox_surf,
    tvox_ab,
    w_grid,
    w_gw,
    w_gh,
    cell_tvox,
    w_vert,
    vert_start,
    vert_items,
    bins,
):
    """Contact forces of world w into cf; returns False when the robot is unstable (self-overlap rule).

    ``bins``: integer scratch for the bins of large object pairs, ``BIN_SCRATCH_PER_VOXEL`` per voxel
    and ``BIN_SCRATCH_PER_WORLD`` per world of the batch."""
    v0 = w_vox[w]
    v1 = w_vox[w + 1]
    for v in range(v0, v1):
        x0 = pos[vox_pts[v, 0], 0]
        y0 = pos[vox_pts[v, 0], 1]
        bb[v, 0] = x0
        bb[v, 1] = y0
        bb[v, 2] = x0
        bb[v, 3] = y0
        for k in range(1, 4):
            x = pos[vox_pts[v, k], 0]
            y = pos[vox_pts[v, k], 1]
            bb[v, 0] = min(bb[v, 0], x)
            bb[v, 1] = min(bb[v, 1], y)
            bb[v, 2] = max(bb[v, 2], x)
            bb[v, 3] = max(bb[v, 3], y)

    stable = True
    o0 = w_obj[w]
    o1 = w_obj[w + 1]
    _object_boxes(bb, vox_surface, obj_vox, obj_bb, o0, o1)
    base = BIN_SCRATCH_PER_VOXEL * v0 + BIN_SCRATCH_PER_WORLD * w
    for oa in range(o0, o1):
        for ob in range(oa, o1):
            same = oa == ob
            if not same and _apart(obj_bb, oa, ob):
                continue
            weight = 2.0 if same else 1.0  # EvoGym visits each self pair twice
            count = -1
            if obj_nsurf[oa] * obj_nsurf[ob] >= BIN_MIN_PAIRS:
                count = _object_pair_binned(
                    pos, vtrue, cf, bb, obj_bb, vox_pts, vox_surf, vox_ab, vox_rc, vox_surface, obj_vox, oa, ob,
                    weight, bins, base, v1 - v0, v0,
                )  # fmt: skip
            if count < 0:  # every pair of surface voxels: small objects, and any pair the bins cannot hold
                # this body is also written out in _object_pair_binned: as a function of its own, inlined
                # or not, numba compiles the contact search 2-3x slower (`bench sim --profile`)
                count = 0
                for i in range(obj_vox[oa, 0], obj_vox[oa, 1]):
                    if not vox_surface[i]:
                        continue
                    jstart = i + 1 if same else obj_vox[ob, 0]
                    for j in range(jstart, obj_vox[ob, 1]):
                        if not vox_surface[j] or not _overlap(bb, i, j):
                            continue
                        if same and (abs(vox_rc[i, 0] - vox_rc[j, 0]) > 1 or abs(vox_rc[i, 1] - vox_rc[j, 1]) > 1):
                            count += 2  # ordered pairs of non-adjacent surface voxels whose boxes overlap
                        for s in range(4):
                            if _touches(pos, vox_pts, i, s, vox_pts, j):
                                _contact(pos, vtrue, cf, vox_pts, vox_ab, i, s, vox_pts, vox_surf, vox_ab, j, weight)
                            if _touches(pos, vox_pts, j, s, vox_pts, i):
                                _contact(pos, vtrue, cf, vox_pts, vox_ab, j, s, vox_pts, vox_surf, vox_ab, i, weight)
            if same and obj_robot[oa] and count > obj_nsurf[oa]:
                stable = False

    # terrain, found through the grid instead of a tree
    gw = w_gw[w]
    gh = w_gh[w]
    g0 = w_grid[w]
    vbase = w_vert[w]
    for v in range(v0, v1):
        if not vox_surface[v]:
            continue
        # moving corner inside a terrain voxel
        for s in range(4):
            p = vox_pts[v, s]
            fx = pos[p, 0] / C.CELL
            fy = pos[p, 1] / C.CELL
            ix0 = int(math.floor(fx - _EPS_GRID))
            ix1 = int(math.floor(fx + _EPS_GRID))
            iy0 = int(math.floor(fy - _EPS_GRID))
            iy1 = int(math.floor(fy + _EPS_GRID))
            for iy in range(max(iy0, 0), min(iy1, gh - 1) + 1):
                for ix in range(max(ix0, 0), min(ix1, gw - 1) + 1):
                    tv = cell_tvox[g0 + iy * gw + ix]
                    if tv >= 0 and _touches(pos, vox_pts, v, s, tvox_pts, tv):
                        _contact(pos, vtrue, cf, vox_pts, vox_ab, v, s, tvox_pts, tvox_surf, tvox_ab, tv, 1.0)
        # terrain corners inside this voxel
        gx0 = max(int(math.ceil(bb[v, 0] / C.CELL - _EPS_GRID)), 0)
        gx1 = min(int(math.floor(bb[v, 2] / C.CELL + _EPS_GRID)), gw)
        gy0 = max(int(math.ceil(bb[v, 1] / C.CELL - _EPS_GRID)), 0)
        gy1 = min(int(math.floor(bb[v, 3] / C.CELL + _EPS_GRID)), gh)
        for gy in range(gy0, gy1 + 1):
            for gx in range(gx0, gx1 + 1):
                key = vbase + gy * (gw + 1) + gx
                for it in range(vert_start[key], vert_start[key + 1]):
                    tv = vert_items[it, 0]
                    slot = vert_items[it, 1]
                    if _touches(pos, tvox_pts, tv, slot, vox_pts, v):
                        _contact(pos, vtrue, cf, tvox_pts, tvox_ab, tv, slot, vox_pts, vox_surf, vox_ab, v, 1.0)
    return stable


@njit(inline="always", **JIT)
def relax_kernel(pos, sa, sb, goal, leq, s0, s1):
    """Rest-length relaxation of springs s0..s1 toward their goal: L_eq <- d + RELAX * (L_goal - d)."""
    for s in range(s0, s1):
        a = sa[s]
        b = sb[s]
        dx = pos[a, 0] - pos[b, 0]
        dy = pos[a, 1] - pos[b, 1]
        d = math.sqrt(dx * dx + dy * dy)
        leq[s] = d + (goal[s] - d) * C.RELAX


@njit(**JIT)
def _accel(p0, p1, xs, vs, acc, cf, s0, s1, sa, sb, leq, ks):
    """acc = force / mass for moving points p0..p1 at stage state (xs, vs)."""
    for i in range(p0, p1):
        acc[i, 0] = 0.0
        acc[i, 1] = 0.0
    for s in range(s0, s1):
        a = sa[s]
        b = sb[s]
        dx = xs[a, 0] - xs[b, 0]
        dy = xs[a, 1] - xs[b, 1]
        d = math.sqrt(dx * dx + dy * dy)
        m = (d - leq[s]) * ks[s] / d
        acc[a, 0] -= dx * m
        acc[a, 1] -= dy * m
        acc[b, 0] += dx * m
        acc[b, 1] += dy * m
    for i in range(p0, p1):
        fx = acc[i, 0] - C.DRAG * vs[i, 0] + cf[i, 0]
        fy = acc[i, 1] - C.DRAG * vs[i, 1] - C.MASS * C.GRAVITY + cf[i, 1]
        y = xs[i, 1]
        if y < 0.0:  # the implicit ground plane, evaluated at every stage
            n = -C.GROUND_K * y
            fy += n
            fx += -10.0 * C.FRICTION_DYN * n * math.tanh(vs[i, 0] * n * C.FRICTION_DYN)
        acc[i, 0] = fx / C.MASS
        acc[i, 1] = fy / C.MASS


@njit(**JIT)
def rk4_kernel(p0, p1, pos, vel, xs, vs, acc, ksx, ksv, cf, s0, s1, sa, sb, leq, ks):
    """One classical RK4 step of dt; k sums accumulate as EvoGym's (k1 + 2 k2 + 2 k3 + k4) / 6."""
    dt = C.DT
    _accel(p0, p1, pos, vel, acc, cf, s0, s1, sa, sb, leq, ks)
    for i in range(p0, p1):
        for d in range(2):
            kx = vel[i, d] * dt
            kv = acc[i, d] * dt
            ksx[i, d] = kx
            ksv[i, d] = kv
            xs[i, d] = pos[i, d] + kx * 0.5
            vs[i, d] = vel[i, d] + kv * 0.5
    _accel(p0, p1, xs, vs, acc, cf, s0, s1, sa, sb, leq, ks)
    for i in range(p0, p1):
        for d in range(2):
            kx = vs[i, d] * dt
            kv = acc[i, d] * dt
            ksx[i, d] += 2.0 * kx
            ksv[i, d] += 2.0 * kv
            xs[i, d] = pos[i, d] + kx * 0.5
            vs[i, d] = vel[i, d] + kv * 0.5
    _accel(p0, p1, xs, vs, acc, cf, s0, s1, sa, sb, leq, ks)
    for i in range(p0, p1):
        for d in range(2):
            kx = vs[i, d] * dt
            kv = acc[i, d] * dt
            ksx[i, d] += 2.0 * kx
            ksv[i, d] += 2.0 * kv
            xs[i, d] = pos[i, d] + kx
            vs[i, d] = vel[i, d] + kv
    _accel(p0, p1, xs, vs, acc, cf, s0, s1, sa, sb, leq, ks)
    for i in range(p0, p1):
        for d in range(2):
            pos[i, d] += (ksx[i, d] + vs[i, d] * dt) / 6.0
            vel[i, d] += (ksv[i, d] + acc[i, d] * dt) / 6.0


@njit(inline="always", **JIT)
def _project(pos, out, a, b, L0, strain, gain):
    """Move a spring's endpoints (in ``out``) toward its length limit L0 * (1 +- strain), if outside it.

    Each endpoint moves ``gain * (d - limit) / 2`` along the spring.
    """
    dx = pos[a, 0] - pos[b, 0]
    dy = pos[a, 1] - pos[b, 1]
    d = math.sqrt(dx * dx + dy * dy)
    stress = d / L0
    if stress > 1.0 + strain:
        m = gain * (d - L0 * (1.0 + strain)) / (d * 2.0)
    elif stress < 1.0 - strain:
        m = gain * (d - L0 * (1.0 - strain)) / (d * 2.0)
    else:
        return
    out[a, 0] -= dx * m
    out[a, 1] -= dy * m
    out[b, 0] += dx * m
    out[b, 1] += dy * m


@njit(**JIT)
def limits_kernel(p0, p1, pos, delta, s0, s1, sa, sb, L0, r0, r1, rigid, pinned):
    """Strain limits on every spring (all computed from the same positions; pinned points stay), then
    rigid sides in turn."""
    for i in range(p0, p1):
        delta[i, 0] = 0.0
        delta[i, 1] = 0.0
    for s in range(s0, s1):
        _project(pos, delta, sa[s], sb[s], L0[s], C.STRAIN_MAX, C.STRAIN_GAIN)
    for i in range(p0, p1):
        if not pinned[i]:
            pos[i, 0] += delta[i, 0]
            pos[i, 1] += delta[i, 1]
    for r in range(r0, r1):  # sequential: each projection sees the previous ones
        s = rigid[r]
        _project(pos, pos, sa[s], sb[s], L0[s], C.RIGID_STRAIN_MAX, C.RIGID_GAIN)


@njit(**JIT)
def _step_world(
    w,
    n_steps,
    actions,
    unstable,
    pos,
    vel,
    vtrue,
    snap_pos,
    snap_vel,
    scratch_x,
    scratch_v,
    scratch_a,
    scratch_kx,
    scratch_kv,
    cf,
    delta,
    start,
    bb,
    obj_bb,
    goal,
    leq,
    act_count,
    w_pts,
    w_nmov,
    w_spr,
    w_act,
    w_rig,
    w_vox,
    w_obj,
    sa,
    sb,
    L0,
    ks,
    pinned,
    act_springs,
    rigid,
    vox_pts,
    vox_surf,
    vox_ab,
    vox_rc,
    vox_surface,
    obj_vox,
    obj_robot,
    obj_nsurf,
    tvox_pts,
    tvox_surf,
    tvox_ab,
    w_grid,
    w_gw,
    w_gh,
    cell_tvox,
    w_vert,
    vert_start,
    vert_items,
    bins,
):
    """World ``w`` of the batch: its actuation goals, then ``n_steps`` environment steps (see :func:`step_batch`)."""
    unstable[w] = False
    # unsigned, as the index arrays are (batch.INDEX): the point and spring loops skip numba's wraparound
    p0 = np.uint64(w_pts[w])
    p1 = p0 + np.uint64(w_nmov[w])
    s0 = np.uint64(w_spr[w])
    s1 = np.uint64(w_spr[w + 1])
    # actuation goals: a driven side takes the mean of its actuators' ratios times its rest length
    for j in range(w_act[w], w_act[w + 1]):
        for q in range(2):
            goal[act_springs[j, q]] = 0.0
            act_count[act_springs[j, q]] = 0
    for j in range(w_act[w], w_act[w + 1]):
        for q in range(2):
            goal[act_springs[j, q]] += actions[j]
            act_count[act_springs[j, q]] += 1
    for j in range(w_act[w], w_act[w + 1]):
        for q in range(2):
            s = act_springs[j, q]
            if act_count[s] > 0:
                goal[s] = goal[s] * L0[s] / act_count[s]
                act_count[s] = 0
    for _step in range(n_steps):
        for i in range(p0, p1):
            for d in range(2):
                snap_pos[i, d] = pos[i, d]
                snap_vel[i, d] = vel[i, d]
        ok = True
        for _sub in range(C.SUBSTEPS):
            for i in range(p0, np.uint64(w_pts[w + 1])):
                cf[i, 0] = 0.0
                cf[i, 1] = 0.0
            if not contact_kernel(
                w,
                pos,
                vtrue,
                cf,
                bb,
                obj_bb,
                w_vox,
                w_obj,
                vox_pts,
                vox_surf,
                vox_ab,
                vox_rc,
                vox_surface,
                obj_vox,
                obj_robot,
                obj_nsurf,
                tvox_pts,
                tvox_surf,
                tvox_ab,
                w_grid,
                w_gw,
                w_gh,
                cell_tvox,
                w_vert,
                vert_start,
                vert_items,
                bins,
            ):
                ok = False
                break
            relax_kernel(pos, sa, sb, goal, leq, s0, s1)
            for i in range(p0, p1):
                start[i, 0] = pos[i, 0]
                start[i, 1] = pos[i, 1]
            rk4_kernel(
                p0, p1, pos, vel, scratch_x, scratch_v, scratch_a, scratch_kx, scratch_kv, cf, s0, s1, sa, sb, leq, ks
            )
            for i in range(p0, p1):
                if pinned[i]:
                    pos[i, 0] = start[i, 0]
                    pos[i, 1] = start[i, 1]
                    vel[i, 0] = 0.0
                    vel[i, 1] = 0.0
            limits_kernel(p0, p1, pos, delta, s0, s1, sa, sb, L0, w_rig[w], w_rig[w + 1], rigid, pinned)
            for i in range(p0, p1):
                vtrue[i, 0] = (pos[i, 0] - start[i, 0]) / C.DT
                vtrue[i, 1] = (pos[i, 1] - start[i, 1]) / C.DT
        if not ok:
            for i in range(p0, p1):
                for d in range(2):
                    pos[i, d] = snap_pos[i, d]
                    vel[i, d] = snap_vel[i, d]
                    vtrue[i, d] = snap_vel[i, d]
            unstable[w] = True
            break


@njit(**JIT)
def clip_actions(actions, out):
    """``out[:] = actions`` clipped to the actuation range (as ``np.clip`` does), unless one of them is not
    finite: then ``out`` is left as it was and the index of the first such action is returned, else -1."""
    for k in range(len(actions)):
        if not math.isfinite(actions[k]):
            return k
    for k in range(len(actions)):
        out[k] = min(max(actions[k], C.ACTION_MIN), C.ACTION_MAX)
    return -1


@njit(parallel=True, **JIT)
def step_batch(
    n_steps,
    actions,
    unstable,
    pos,
    vel,
    vtrue,
    snap_pos,
    snap_vel,
    scratch_x,
    scratch_v,
    scratch_a,
    scratch_kx,
    scratch_kv,
    cf,
    delta,
    start,
    bb,
    obj_bb,
    goal,
    leq,
    act_count,
    w_pts,
    w_nmov,
    w_spr,
    w_act,
    w_rig,
    w_vox,
    w_obj,
    sa,
    sb,
    L0,
    ks,
    pinned,
    act_springs,
    rigid,
    vox_pts,
    vox_surf,
    vox_ab,
    vox_rc,
    vox_surface,
    obj_vox,
    obj_robot,
    obj_nsurf,
    tvox_pts,
    tvox_surf,
    tvox_ab,
    w_grid,
    w_gw,
    w_gh,
    cell_tvox,
    w_vert,
    vert_start,
    vert_items,
    bins,
):
    """Advance every world by ``n_steps`` environment steps under ``actions`` (clipped ratios per actuator),
    the worlds spread over numba's threads.

    ``unstable[w]`` is set when world w's step was unstable; that world is then left at the state of
    its last completed step and its remaining steps in this call are skipped.
    """
    for w in prange(len(w_pts) - 1):
        _step_world(
            w,
            n_steps,
            actions,
            unstable,
            pos,
            vel,
            vtrue,
            snap_pos,
            snap_vel,
            scratch_x,
            scratch_v,
            scratch_a,
            scratch_kx,
            scratch_kv,
            cf,
            delta,
            start,
            bb,
            obj_bb,
            goal,
            leq,
            act_count,
            w_pts,
            w_nmov,
            w_spr,
            w_act,
            w_rig,
            w_vox,
            w_obj,
            sa,
            sb,
            L0,
            ks,
            pinned,
            act_springs,
            rigid,
            vox_pts,
            vox_surf,
            vox_ab,
            vox_rc,
            vox_surface,
            obj_vox,
            obj_robot,
            obj_nsurf,
            tvox_pts,
            tvox_surf,
            tvox_ab,
            w_grid,
            w_gw,
            w_gh,
            cell_tvox,
            w_vert,
            vert_start,
            vert_items,
            bins,
        )


@njit(**JIT)
def step_batch_serial(
    n_steps,
    actions,
    unstable,
    pos,
    vel,
    vtrue,
    snap_pos,
    snap_vel,
    scratch_x,
    scratch_v,
    scratch_a,
    scratch_kx,
    scratch_kv,
    cf,
    delta,
    start,
    bb,
    obj_bb,
    goal,
    leq,
    act_count,
    w_pts,
    w_nmov,
    w_spr,
    w_act,
    w_rig,
    w_vox,
    w_obj,
    sa,
    sb,
    L0,
    ks,
    pinned,
    act_springs,
    rigid,
    vox_pts,
    vox_surf,
    vox_ab,
    vox_rc,
    vox_surface,
    obj_vox,
    obj_robot,
    obj_nsurf,
    tvox_pts,
    tvox_surf,
    tvox_ab,
    w_grid,
    w_gw,
    w_gh,
    cell_tvox,
    w_vert,
    vert_start,
    vert_items,
    bins,
):
    """:func:`step_batch` on the calling thread alone: the same numbers, world by world (worlds are
    independent). For calls too small to pay for a parallel region (see ``BatchSim.step``)."""
    for w in range(len(w_pts) - 1):
        _step_world(
            w,
            n_steps,
            actions,
            unstable,
            pos,
            vel,
            vtrue,
            snap_pos,
            snap_vel,
            scratch_x,
            scratch_v,
            scratch_a,
            scratch_kx,
            scratch_kv,
            cf,
            delta,
            start,
            bb,
            obj_bb,
            goal,
            leq,
            act_count,
            w_pts,
            w_nmov,
            w_spr,
            w_act,
            w_rig,
            w_vox,
            w_obj,
            sa,
            sb,
            L0,
            ks,
            pinned,
            act_springs,
            rigid,
            vox_pts,
            vox_surf,
            vox_ab,
            vox_rc,
            vox_surface,
            obj_vox,
            obj_robot,
            obj_nsurf,
            tvox_pts,
            tvox_surf,
            tvox_ab,
            w_grid,
            w_gw,
            w_gh,
            cell_tvox,
            w_vert,
            vert_start,
            vert_items,
            bins,
        )
