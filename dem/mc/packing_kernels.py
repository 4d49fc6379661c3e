"""Numba kernels of the two-step packing algorithm (Gravish et al. 2012, Methods).

State layout (N particles, ``ns`` segments each):

* ``pos[N, 3]``   centre of mass; x, y wrapped into the box when periodic;
* ``quat[N, 4]``  orientation (w, x, y, z);
* ``seg[N, ns, 2, 3]`` world centre-line end points (``pos + R body``).

Broad phase: each segment is cut into short *chunks* (sub-segments of length
<= ``chunk_len``) that are binned in a cell list, so a cell only has to be
``chunk_len + D (+ skin)`` wide although the particles span 15-25 D.  Step (i)
tests chunks directly.  Step (ii) keeps, per segment, a list of the segments
of other particles closer than ``D + skin`` at their *reference* positions; a
particle that drifts further than ``skin/2`` minus one move from its reference
is re-listed on its own (cost independent of N), so a trial move only looks
at its own handful of neighbour segments: O(1) per move.

Periodic images: lateral (x, y) only; the minimum image is taken between
chunk centres or segment midpoints, which is exact as long as the box side
exceeds twice the interaction reach (checked by the Python API).
"""
from __future__ import annotations

import numpy as np
from numba import njit

from .kernels import (
    _min_image,
    _point_seg_dist2,
    _quat_to_matrix,
    _random_quaternion,
    _seg_dist2,
    _uniform,
)


# ------------------------------------------------------------------ helpers
@njit(cache=True)
def _place(body, pos, quat, R, out):
    """World end points of one particle into ``out[ns, 2, 3]``."""
    _quat_to_matrix(quat[0], quat[1], quat[2], quat[3], R)
    for s in range(body.shape[0]):
        for e in range(2):
            bx, by, bz = body[s, e, 0], body[s, e, 1], body[s, e, 2]
            out[s, e, 0] = pos[0] + R[0, 0] * bx + R[0, 1] * by + R[0, 2] * bz
            out[s, e, 1] = pos[1] + R[1, 0] * bx + R[1, 1] * by + R[1, 2] * bz
            out[s, e, 2] = pos[2] + R[2, 0] * bx + R[2, 1] * by + R[2, 2] * bz


@njit(inline="always")
def _cell_coord(x, cs, nc, periodic):
    i = int(np.floor(x / cs))
    if periodic:
        i %= nc
    elif i < 0:
        i = 0
    elif i >= nc:
        i = nc - 1
    return i


@njit(inline="always")
def _neighbour_cells(ix, iy, iz, ncx, ncy, ncz, periodic, cells):
    """Write the flat indices of the cells around cell (ix, iy, iz) into ``cells`` (27 long), in the
    order x, then y, then z from -1 to +1; returns how many. x and y wrap when ``periodic``, else cells
    outside the grid are left out; z never wraps."""
    m = 0
    for dx in range(-1, 2):
        jx = ix + dx
        if periodic:
            jx %= ncx
        elif jx < 0 or jx >= ncx:
            continue
        for dy in range(-1, 2):
            jy = iy + dy
            if periodic:
                jy %= ncy
            elif jy < 0 or jy >= ncy:
                continue
            for dz in range(-1, 2):
                jz = iz + dz
                if jz < 0 or jz >= ncz:
                    continue
                cells[m] = (jx * ncy + jy) * ncz + jz
                m += 1
    return m


@njit(inline="always")
def _chunk_ends(seg, p, s, t0, t1):
    ax = seg[p, s, 0, 0] + t0 * (seg[p, s, 1, 0] - seg[p, s, 0, 0])
    ay = seg[p, s, 0, 1] + t0 * (seg[p, s, 1, 1] - seg[p, s, 0, 1])
    az = seg[p, s, 0, 2] + t0 * (seg[p, s, 1, 2] - seg[p, s, 0, 2])
    bx = seg[p, s, 0, 0] + t1 * (seg[p, s, 1, 0] - seg[p, s, 0, 0])
    by = seg[p, s, 0, 1] + t1 * (seg[p, s, 1, 1] - seg[p, s, 0, 1])
    bz = seg[p, s, 0, 2] + t1 * (seg[p, s, 1, 2] - seg[p, s, 0, 2])
    return ax, ay, az, bx, by, bz


@njit(cache=True)
def _bin_all(seg, n, ch_seg, ch_t0, ch_t1, grid, periodic, head, nxt, cen):
    """Bin the chunks of particles 0..n-1; fills linked lists and centres."""
    lx, ly = grid[0], grid[1]
    csx, csy, csz = grid[3], grid[4], grid[5]
    ncx, ncy, ncz = int(grid[6]), int(grid[7]), int(grid[8])
    nch = ch_seg.shape[0]
    head[:] = -1
    for p in range(n):
        for k in range(nch):
            _bin_one(seg, p, k, ch_seg, ch_t0, ch_t1, lx, ly, csx, csy, csz, ncx, ncy, ncz, periodic, head, nxt, cen)


@njit(inline="always")
def _bin_one(seg, p, k, ch_seg, ch_t0, ch_t1, lx, ly, csx, csy, csz, ncx, ncy, ncz, periodic, head, nxt, cen):
    nch = ch_seg.shape[0]
    c = p * nch + k
    ax, ay, az, bx, by, bz = _chunk_ends(seg, p, ch_seg[k], ch_t0[k], ch_t1[k])
    x, y, z = 0.5 * (ax + bx), 0.5 * (ay + by), 0.5 * (az + bz)
    cen[c, 0], cen[c, 1], cen[c, 2] = x, y, z
    ix = _cell_coord(x, csx, ncx, periodic)
    iy = _cell_coord(y, csy, ncy, periodic)
    iz = _cell_coord(z, csz, ncz, False)
    cell = (ix * ncy + iy) * ncz + iz
    nxt[c] = head[cell]
    head[cell] = c


# -------------------------------------------------- step (i): RSA insertion
@njit(cache=True)
def _chunk_overlaps(seg, p, k, ch_seg, ch_t0, ch_t1, ch_half, grid, periodic, head, nxt, cen, D, skip_p, cells):
    """Does chunk k of particle p overlap any binned chunk (other than skip_p's)? ``cells``: scratch of 27."""
    lx, ly = grid[0], grid[1]
    csx, csy, csz = grid[3], grid[4], grid[5]
    ncx, ncy, ncz = int(grid[6]), int(grid[7]), int(grid[8])
    nch = ch_seg.shape[0]
    Lx = lx if periodic else 0.0
    Ly = ly if periodic else 0.0
    ax, ay, az, bx, by, bz = _chunk_ends(seg, p, ch_seg[k], ch_t0[k], ch_t1[k])
    x, y, z = 0.5 * (ax + bx), 0.5 * (ay + by), 0.5 * (az + bz)
    ix = int(np.floor(x / csx))
    iy = int(np.floor(y / csy))
    iz = _cell_coord(z, csz, ncz, False)
    D2 = D * D
    for m in range(_neighbour_cells(ix, iy, iz, ncx, ncy, ncz, periodic, cells)):
        c = head[cells[m]]
        while c >= 0:
            q = c // nch
            if q != skip_p:
                kk = c - q * nch
                sx = _min_image(cen[c, 0] - x, Lx)
                sy = _min_image(cen[c, 1] - y, Ly)
                sz = cen[c, 2] - z
                reach = ch_half[k] + ch_half[kk] + D
                if sx * sx + sy * sy + sz * sz < reach * reach:
                    # shift the other chunk to the image nearest to us
                    ox = x + sx - cen[c, 0]
                    oy = y + sy - cen[c, 1]
                    ux, uy, uz, vx, vy, vz = _chunk_ends(seg, q, ch_seg[kk], ch_t0[kk], ch_t1[kk])
                    if _seg_dist2(ax, ay, az, bx, by, bz, ux + ox, uy + oy, uz, vx + ox, vy + oy, vz) < D2:
                        return True
            c = nxt[c]
    return False


@njit(cache=True)
def _insert(body, ch_seg, ch_t0, ch_t1, ch_half, D, grid, periodic, max_fail, n_cap, pos, quat, seg, head, nxt, cen, state):
    """Random sequential insertion until ``max_fail`` consecutive rejections.

    Each attempt draws a uniformly random orientation, then a uniformly random
    centre-of-mass position among those that keep the whole particle inside
    the insertion box (floor z >= 0, top z <= H; walls when not periodic).
    Returns (n inserted, attempts).
    """
    lx, ly, H = grid[0], grid[1], grid[2]
    csx, csy, csz = grid[3], grid[4], grid[5]
    ncx, ncy, ncz = int(grid[6]), int(grid[7]), int(grid[8])
    ns = body.shape[0]
    nch = ch_seg.shape[0]
    r = 0.5 * D
    R = np.empty((3, 3))
    cells = np.empty(27, np.int64)
    n = 0
    fails = 0
    attempts = 0
    head[:] = -1
    while fails < max_fail and n < n_cap:
        attempts += 1
        qw, qx, qy, qz = _random_quaternion(state)
        quat[n, 0], quat[n, 1], quat[n, 2], quat[n, 3] = qw, qx, qy, qz
        pos[n, 0] = 0.0
        pos[n, 1] = 0.0
        pos[n, 2] = 0.0
        _place(body, pos[n], quat[n], R, seg[n])
        lo = np.full(3, np.inf)
        hi = np.full(3, -np.inf)
        for s in range(ns):
            for e in range(2):
                for d in range(3):
                    v = seg[n, s, e, d]
                    lo[d] = min(lo[d], v)
                    hi[d] = max(hi[d], v)
        zlo, zhi = r - lo[2], H - r - hi[2]
        if zhi < zlo:
            fails += 1
            continue
        pos[n, 2] = zlo + (zhi - zlo) * _uniform(state)
        if periodic:
            pos[n, 0] = lx * _uniform(state)
            pos[n, 1] = ly * _uniform(state)
        else:
            xlo, xhi = r - lo[0], lx - r - hi[0]
            ylo, yhi = r - lo[1], ly - r - hi[1]
            if xhi < xlo or yhi < ylo:
                fails += 1
                continue
            pos[n, 0] = xlo + (xhi - xlo) * _uniform(state)
            pos[n, 1] = ylo + (yhi - ylo) * _uniform(state)
        for s in range(ns):
            for e in range(2):
                for d in range(3):
                    seg[n, s, e, d] += pos[n, d]
        hit = False
        for k in range(nch):
            if _chunk_overlaps(seg, n, k, ch_seg, ch_t0, ch_t1, ch_half, grid, periodic, head, nxt, cen, D, n, cells):
                hit = True
                break
        if hit:
            fails += 1
            continue
        for k in range(nch):
            _bin_one(seg, n, k, ch_seg, ch_t0, ch_t1, lx, ly, csx, csy, csz, ncx, ncy, ncz, periodic, head, nxt, cen)
        n += 1
        fails = 0
    return n, attempts


# ----------------------------------------- step (ii): local Verlet neighbour lists
@njit(inline="always")
def _cell_of_point(x, y, z, grid, periodic):
    ncy, ncz = int(grid[7]), int(grid[8])
    ix = _cell_coord(x, grid[3], int(grid[6]), periodic)
    iy = _cell_coord(y, grid[4], ncy, periodic)
    iz = _cell_coord(z, grid[5], ncz, False)
    return (ix * ncy + iy) * ncz + iz


@njit(cache=True)
def _link(c, cell, head, nxt, prv, cell_of):
    nxt[c] = head[cell]
    prv[c] = -1
    if head[cell] >= 0:
        prv[head[cell]] = c
    head[cell] = c
    cell_of[c] = cell


@njit(cache=True)
def _unlink(c, head, nxt, prv, cell_of):
    if prv[c] >= 0:
        nxt[prv[c]] = nxt[c]
    else:
        head[cell_of[c]] = nxt[c]
    if nxt[c] >= 0:
        prv[nxt[c]] = prv[c]


@njit(cache=True)
def _relist(i, ref, ch_seg, ch_t0, ch_t1, ch_half, grid, periodic, cutoff,
            head, nxt, prv, cell_of, cen, nb, nb_cnt, mark, stamp, cells):
    """Recompute every neighbour pair of particle i from the reference positions.

    Pair (a, b) is listed iff the reference segments are closer than
    ``cutoff``.  Returns the next stamp, or -1 if a neighbour list overflowed.
    ``cells``: scratch of 27.
    """
    ns = ref.shape[1]
    nch = ch_seg.shape[0]
    acap = nb.shape[1]
    Lx = grid[0] if periodic else 0.0
    Ly = grid[1] if periodic else 0.0
    ncx, ncy, ncz = int(grid[6]), int(grid[7]), int(grid[8])
    # drop the old pairs of i from both sides
    for s in range(ns):
        a = i * ns + s
        for jj in range(nb_cnt[a]):
            b = nb[a, jj]
            for kk in range(nb_cnt[b]):
                if nb[b, kk] == a:
                    nb_cnt[b] -= 1
                    nb[b, kk] = nb[b, nb_cnt[b]]
                    break
        nb_cnt[a] = 0
    # move i's chunks to their cells at the new reference position
    for k in range(nch):
        c = i * nch + k
        ax, ay, az, bx, by, bz = _chunk_ends(ref, i, ch_seg[k], ch_t0[k], ch_t1[k])
        cen[c, 0], cen[c, 1], cen[c, 2] = 0.5 * (ax + bx), 0.5 * (ay + by), 0.5 * (az + bz)
        _unlink(c, head, nxt, prv, cell_of)
        _link(c, _cell_of_point(cen[c, 0], cen[c, 1], cen[c, 2], grid, periodic), head, nxt, prv, cell_of)
    cut2 = cutoff * cutoff
    for k in range(nch):
        s = ch_seg[k]
        a = i * ns + s
        if k == 0 or ch_seg[k - 1] != s:
            stamp += 1
        c0 = i * nch + k
        x, y, z = cen[c0, 0], cen[c0, 1], cen[c0, 2]
        ix = _cell_coord(x, grid[3], ncx, periodic)
        iy = _cell_coord(y, grid[4], ncy, periodic)
        iz = _cell_coord(z, grid[5], ncz, False)
        for m in range(_neighbour_cells(ix, iy, iz, ncx, ncy, ncz, periodic, cells)):
            c = head[cells[m]]
            while c >= 0:
                q = c // nch
                kk = c - q * nch
                b = q * ns + ch_seg[kk]
                if q != i and mark[b] != stamp:
                    sx = _min_image(cen[c, 0] - x, Lx)
                    sy = _min_image(cen[c, 1] - y, Ly)
                    sz = cen[c, 2] - z
                    reach = ch_half[k] + ch_half[kk] + cutoff
                    if sx * sx + sy * sy + sz * sz < reach * reach:
                        mark[b] = stamp
                        if _pair_dist2(ref, i, s, q, ch_seg[kk], Lx, Ly) < cut2:
                            if nb_cnt[a] == acap or nb_cnt[b] == acap:
                                return -1
                            nb[a, nb_cnt[a]] = b
                            nb_cnt[a] += 1
                            nb[b, nb_cnt[b]] = a
                            nb_cnt[b] += 1
                c = nxt[c]
    return stamp


@njit(inline="always")
def _pair_dist2(seg, p, s, q, t, Lx, Ly):
    """Squared distance of segment (p, s) to the nearest image of segment (q, t)."""
    mx = 0.5 * (seg[q, t, 0, 0] + seg[q, t, 1, 0]) - 0.5 * (seg[p, s, 0, 0] + seg[p, s, 1, 0])
    my = 0.5 * (seg[q, t, 0, 1] + seg[q, t, 1, 1]) - 0.5 * (seg[p, s, 0, 1] + seg[p, s, 1, 1])
    ox = _min_image(mx, Lx) - mx
    oy = _min_image(my, Ly) - my
    return _seg_dist2(
        seg[p, s, 0, 0], seg[p, s, 0, 1], seg[p, s, 0, 2],
        seg[p, s, 1, 0], seg[p, s, 1, 1], seg[p, s, 1, 2],
        seg[q, t, 0, 0] + ox, seg[q, t, 0, 1] + oy, seg[q, t, 0, 2],
        seg[q, t, 1, 0] + ox, seg[q, t, 1, 1] + oy, seg[q, t, 1, 2],
    )


@njit(inline="always")
def _small_rotation(state, max_angle):
    """Quaternion of a rotation about a random axis by an angle in [-a, a]."""
    z = 2.0 * _uniform(state) - 1.0
    phi = 2.0 * np.pi * _uniform(state)
    rho = np.sqrt(1.0 - z * z)
    ang = max_angle * (2.0 * _uniform(state) - 1.0)
    sh = np.sin(0.5 * ang)
    return np.cos(0.5 * ang), sh * rho * np.cos(phi), sh * rho * np.sin(phi), sh * z


@njit(cache=True)
def _link_all(ref, n, ch_seg, ch_t0, ch_t1, grid, periodic, head, nxt, prv, cell_of, cen):
    """Bin the chunks of particles 0..n-1 at their reference positions (doubly linked cell lists)."""
    nch = ch_seg.shape[0]
    for p in range(n):
        for k in range(nch):
            c = p * nch + k
            ax, ay, az, bx, by, bz = _chunk_ends(ref, p, ch_seg[k], ch_t0[k], ch_t1[k])
            cen[c, 0], cen[c, 1], cen[c, 2] = 0.5 * (ax + bx), 0.5 * (ay + by), 0.5 * (az + bz)
            _link(c, _cell_of_point(cen[c, 0], cen[c, 1], cen[c, 2], grid, periodic), head, nxt, prv, cell_of)


@njit(cache=True)
def _largest_radius(body):
    """Largest distance of a body-frame end point from the centre of mass."""
    rmax = 0.0
    for s in range(body.shape[0]):
        for e in range(2):
            rmax = max(rmax, np.sqrt(body[s, e, 0] ** 2 + body[s, e, 1] ** 2 + body[s, e, 2] ** 2))
    return rmax


@njit(cache=True)
def _half_lengths(body):
    """Half the length of each body segment."""
    ns = body.shape[0]
    half = np.empty(ns)
    for s in range(ns):
        half[s] = 0.5 * np.sqrt((body[s, 1, 0] - body[s, 0, 0]) ** 2 + (body[s, 1, 1] - body[s, 0, 1]) ** 2
                                + (body[s, 1, 2] - body[s, 0, 2]) ** 2)
    return half


# The helpers of one trial move take and return scalars (or only the random state, in straight-line
# code): Numba increments and decrements the reference count of every array an inlined helper takes,
# and those atomic operations cost about 15 % of a trial when a helper with loops takes arrays.
@njit(inline="always")
def _downward_step(state, step):
    """Displacement of length ``step`` in a uniformly random direction of the lower hemisphere."""
    u = _uniform(state)
    phi = 2.0 * np.pi * _uniform(state)
    rho = np.sqrt(1.0 - u * u)
    return step * rho * np.cos(phi), step * rho * np.sin(phi), -step * u


@njit(inline="always")
def _turned(state, max_angle, bw, bx, by, bz):
    """The unit quaternion (w, x, y, z) turned by a random small rotation (composed on the left)."""
    aw, ax, ay, az = _small_rotation(state, max_angle)
    qw = aw * bw - ax * bx - ay * by - az * bz
    qx = aw * bx + ax * bw + ay * bz - az * by
    qy = aw * by - ax * bz + ay * bw + az * bx
    qz = aw * bz + ax * by - ay * bx + az * bw
    nq = np.sqrt(qw ** 2 + qx ** 2 + qy ** 2 + qz ** 2)
    return qw / nq, qx / nq, qy / nq, qz / nq


@njit(inline="always")
def _in_container(x, y, z, r, lx, ly, periodic):
    """Whether a centre-line point keeps radius r clear of the floor (and of the walls when not periodic)."""
    if z < r:
        return False
    if not periodic:
        if x < r or x > lx - r or y < r or y > ly - r:
            return False
    return True


@njit(inline="always")
def _touch(px, py, pz, qx, qy, qz, mx, my, mz, ux, uy, uz, vx, vy, vz, reach, D2, Lx, Ly):
    """Whether segment pq (midpoint m) comes within sqrt(D2) of the nearest image of segment uv.

    ``reach``: the sum of the half lengths and D; midpoints further apart cannot touch.
    """
    cx = 0.5 * (ux + vx) - mx
    cy = 0.5 * (uy + vy) - my
    cz = 0.5 * (uz + vz) - mz
    ox = _min_image(cx, Lx) - cx
    oy = _min_image(cy, Ly) - cy
    if (cx + ox) ** 2 + (cy + oy) ** 2 + cz * cz >= reach * reach:
        return False
    return _seg_dist2(px, py, pz, qx, qy, qz, ux + ox, uy + oy, uz, vx + ox, vy + oy, vz) < D2


@njit(inline="always")
def _wrap_shift(x, L):
    """The shift (-L, 0 or L) that brings x, at most L outside, into [0, L)."""
    if x >= L:
        return -L
    if x < 0.0:
        return L
    return 0.0


@njit(cache=True)
def _sweep(n, body, chunks, lists, pos, quat, seg, ref, half, state, D, grid, periodic, step, max_angle,
           cutoff, limit2, counts, zsum):
    """n trial moves of step (ii) (see :func:`_settle`); returns the updated sum of COM heights.

    ``chunks`` = (ch_seg, ch_t0, ch_t1, ch_half); ``lists`` = (head, nxt, prv, cell_of, cen, nb,
    nb_cnt, mark, cells), the cell and neighbour lists; ``counts`` = [trials, accepted, relists,
    stamp], updated in place (stamp -1: a neighbour list overflowed).
    """
    ch_seg, ch_t0, ch_t1, ch_half = chunks
    head, nxt, prv, cell_of, cen, nb, nb_cnt, mark, cells = lists
    lx, ly = grid[0], grid[1]
    Lx = lx if periodic else 0.0
    Ly = ly if periodic else 0.0
    ns = body.shape[0]
    r = 0.5 * D
    D2 = D * D
    trial = np.empty((ns, 2, 3))
    newq = np.empty(4)
    newp = np.empty(3)
    R = np.empty((3, 3))
    trials, accepted, relists, stamp = counts[0], counts[1], counts[2], counts[3]
    for _ in range(n):
        trials += 1
        i = int(_uniform(state) * n)
        dx, dy, dz = _downward_step(state, step)
        newp[0], newp[1], newp[2] = pos[i, 0] + dx, pos[i, 1] + dy, pos[i, 2] + dz
        if max_angle > 0.0:
            newq[0], newq[1], newq[2], newq[3] = _turned(state, max_angle, quat[i, 0], quat[i, 1], quat[i, 2],
                                                         quat[i, 3])
            _place(body, newp, newq, R, trial)
        else:
            for d in range(4):
                newq[d] = quat[i, d]
            for s in range(ns):
                for e in range(2):
                    trial[s, e, 0] = seg[i, s, e, 0] + dx
                    trial[s, e, 1] = seg[i, s, e, 1] + dy
                    trial[s, e, 2] = seg[i, s, e, 2] + dz
        ok = True
        for s in range(ns):
            for e in range(2):
                if not _in_container(trial[s, e, 0], trial[s, e, 1], trial[s, e, 2], r, lx, ly, periodic):
                    ok = False
        if ok:
            for s in range(ns):
                a = i * ns + s
                px, py, pz = trial[s, 0, 0], trial[s, 0, 1], trial[s, 0, 2]
                qx, qy, qz = trial[s, 1, 0], trial[s, 1, 1], trial[s, 1, 2]
                mx, my, mz = 0.5 * (px + qx), 0.5 * (py + qy), 0.5 * (pz + qz)
                hs = half[s] + D
                for jj in range(nb_cnt[a]):
                    b = nb[a, jj]
                    pq = b // ns
                    t = b - pq * ns
                    if _touch(px, py, pz, qx, qy, qz, mx, my, mz, seg[pq, t, 0, 0], seg[pq, t, 0, 1],
                              seg[pq, t, 0, 2], seg[pq, t, 1, 0], seg[pq, t, 1, 1], seg[pq, t, 1, 2],
                              hs + half[t], D2, Lx, Ly):
                        ok = False
                        # move the blocking neighbour to the front: it is the likeliest to block
                        # this segment's next trial
                        nb[a, jj] = nb[a, 0]
                        nb[a, 0] = b
                        break
                if not ok:
                    break
        if not ok:
            continue
        accepted += 1
        zsum += newp[2] - pos[i, 2]
        # wrap the centre of mass into the box, carrying segments and references
        wx = _wrap_shift(newp[0], lx) if periodic else 0.0
        wy = _wrap_shift(newp[1], ly) if periodic else 0.0
        pos[i, 0], pos[i, 1], pos[i, 2] = newp[0] + wx, newp[1] + wy, newp[2]
        for d in range(4):
            quat[i, d] = newq[d]
        moved2 = 0.0
        for s in range(ns):
            for e in range(2):
                seg[i, s, e, 0] = trial[s, e, 0] + wx
                seg[i, s, e, 1] = trial[s, e, 1] + wy
                seg[i, s, e, 2] = trial[s, e, 2]
                ref[i, s, e, 0] += wx
                ref[i, s, e, 1] += wy
                ex = seg[i, s, e, 0] - ref[i, s, e, 0]
                ey = seg[i, s, e, 1] - ref[i, s, e, 1]
                ez = seg[i, s, e, 2] - ref[i, s, e, 2]
                moved2 = max(moved2, ex * ex + ey * ey + ez * ez)
        if moved2 > limit2:
            ref[i] = seg[i]
            stamp = _relist(i, ref, ch_seg, ch_t0, ch_t1, ch_half, grid, periodic, cutoff,
                            head, nxt, prv, cell_of, cen, nb, nb_cnt, mark, stamp, cells)
            if stamp < 0:
                break
            relists += 1
    counts[0], counts[1], counts[2], counts[3] = trials, accepted, relists, stamp
    return zsum


@njit(inline="always")
def _steady(hist, sweeps, block, tol):
    """The steady-state rule after ``sweeps`` sweeps: the mean COM height over the latest
    ``block`` sweeps is lower than over the block before by less than ``tol``."""
    if sweeps % block != 0 or sweeps < 2 * block:
        return False
    new = 0.0
    old = 0.0
    for k in range(block):
        new += hist[sweeps - 1 - k]
        old += hist[sweeps - 1 - block - k]
    return (old - new) / block < tol


@njit(cache=True)
def _settle(
    body, ch_seg, ch_t0, ch_t1, ch_half, D, grid, periodic, n, pos, quat, seg, state,
    step, max_angle, skin, block, tol, max_sweeps, acap,
):
    """Downward trial moves until the centre-of-mass height is steady.

    A trial picks a particle uniformly at random and translates it by ``step``
    in a uniformly random direction of the lower hemisphere (and, when
    ``max_angle > 0``, rotates it about its centre of mass by a random angle
    in [-max_angle, max_angle] about a random axis).  A trial that overlaps
    another particle, the floor or a wall is undone.

    Neighbours: each particle has a reference position; segment pairs closer
    than ``D + skin`` at the reference positions are listed.  A particle whose
    end points drift further than ``skin/2 - reach`` from its reference (reach:
    the largest end-point displacement of one trial) is re-listed on its own,
    so every trial stays within ``skin/2`` of its reference and no contact
    can be missed.

    Steady state: the mean COM height is recorded after every sweep (n
    trials); the run stops when the mean over the latest ``block`` sweeps is
    lower than the mean over the block before by less than ``tol``.

    Returns (z_history[sweeps], trials, accepted, relists, converged, status);
    status -1 means a neighbour list overflowed ``acap`` (retry larger).
    """
    ns = body.shape[0]
    nch = ch_seg.shape[0]
    ncell = int(grid[6] * grid[7] * grid[8])
    head = np.full(ncell, -1, np.int64)
    nxt = np.full(n * nch, -1, np.int64)
    prv = np.full(n * nch, -1, np.int64)
    cell_of = np.zeros(n * nch, np.int64)
    cen = np.empty((n * nch, 3))
    nb = np.empty((n * ns, acap), np.int64)
    nb_cnt = np.zeros(n * ns, np.int64)
    mark = np.full(n * ns, -1, np.int64)
    cells = np.empty(27, np.int64)
    ref = seg[:n].copy()
    hist = np.empty(max_sweeps)
    # bin everything, then list all pairs particle by particle
    _link_all(ref, n, ch_seg, ch_t0, ch_t1, grid, periodic, head, nxt, prv, cell_of, cen)
    stamp = 0
    for p in range(n):
        stamp = _relist(p, ref, ch_seg, ch_t0, ch_t1, ch_half, grid, periodic, D + skin,
                        head, nxt, prv, cell_of, cen, nb, nb_cnt, mark, stamp, cells)
        if stamp < 0:
            return hist[:0].copy(), 0, 0, 0, False, -1
    reach = step + max_angle * _largest_radius(body)  # largest end-point displacement of one trial
    limit2 = (0.5 * skin - reach) ** 2
    half = _half_lengths(body)
    chunks = (ch_seg, ch_t0, ch_t1, ch_half)
    lists = (head, nxt, prv, cell_of, cen, nb, nb_cnt, mark, cells)
    counts = np.array([0, 0, 0, stamp], np.int64)  # trials, accepted, relists, stamp
    zsum = 0.0
    for i in range(n):
        zsum += pos[i, 2]
    sweeps = 0
    converged = False
    for sweep in range(max_sweeps):
        zsum = _sweep(n, body, chunks, lists, pos, quat, seg, ref, half, state, D, grid, periodic, step, max_angle,
                      D + skin, limit2, counts, zsum)
        if counts[3] < 0:
            return hist[:0].copy(), counts[0], counts[1], counts[2], False, -1
        hist[sweep] = zsum / n
        sweeps = sweep + 1
        if _steady(hist, sweeps, block, tol):
            converged = True
            break
    return hist[:sweeps].copy(), counts[0], counts[1], counts[2], converged, 0


# ------------------------------------------------------------- measurements
@njit(cache=True)
def _solid_fraction_grid(seg, n, ch_seg, ch_t0, ch_t1, grid, periodic, D, z_lo, z_hi, spacing):
    """Fraction of the points of a regular grid in z_lo <= z < z_hi inside particles.

    Grid points sit at cell centres of spacing ``spacing`` in x, y and z.
    Returns (inside, total).
    """
    lx, ly = grid[0], grid[1]
    csx, csy, csz = grid[3], grid[4], grid[5]
    ncx, ncy, ncz = int(grid[6]), int(grid[7]), int(grid[8])
    nch = ch_seg.shape[0]
    Lx = lx if periodic else 0.0
    Ly = ly if periodic else 0.0
    head = np.empty(ncx * ncy * ncz, np.int64)
    nxt = np.empty(n * nch, np.int64)
    cen = np.empty((n * nch, 3))
    _bin_all(seg, n, ch_seg, ch_t0, ch_t1, grid, periodic, head, nxt, cen)
    cells = np.empty(27, np.int64)
    r2 = 0.25 * D * D
    nx = int(lx / spacing)
    ny = int(ly / spacing)
    nz = int((z_hi - z_lo) / spacing)
    inside = 0
    for a in range(nx):
        x = (a + 0.5) * lx / nx
        ix = _cell_coord(x, csx, ncx, periodic)
        for b in range(ny):
            y = (b + 0.5) * ly / ny
            iy = _cell_coord(y, csy, ncy, periodic)
            for cz in range(nz):
                z = z_lo + (cz + 0.5) * spacing
                iz = _cell_coord(z, csz, ncz, False)
                found = False
                for m in range(_neighbour_cells(ix, iy, iz, ncx, ncy, ncz, periodic, cells)):
                    c = head[cells[m]]
                    while c >= 0:
                        q = c // nch
                        kk = c - q * nch
                        ox = _min_image(cen[c, 0] - x, Lx) - (cen[c, 0] - x)
                        oy = _min_image(cen[c, 1] - y, Ly) - (cen[c, 1] - y)
                        ax, ay, az, bx, by, bz = _chunk_ends(seg, q, ch_seg[kk], ch_t0[kk], ch_t1[kk])
                        if _point_seg_dist2(x, y, z, ax + ox, ay + oy, az, bx + ox, by + oy, bz) < r2:
                            found = True
                            break
                        c = nxt[c]
                    if found:
                        break
                if found:
                    inside += 1
    return inside, nx * ny * nz


@njit(cache=True)
def _surface_heights(seg, n, lx, ly, spacing, D, periodic):
    """Top height of material over a lateral grid of ``spacing`` (0 where empty).

    The material's top over a column is taken as the highest centre-line
    sample (every D/4 along each segment) whose column it is, plus D/2.
    """
    nx = max(1, int(lx / spacing))
    ny = max(1, int(ly / spacing))
    top = np.zeros((nx, ny))
    ns = seg.shape[1]
    for p in range(n):
        for s in range(ns):
            ax, ay, az = seg[p, s, 0, 0], seg[p, s, 0, 1], seg[p, s, 0, 2]
            bx, by, bz = seg[p, s, 1, 0], seg[p, s, 1, 1], seg[p, s, 1, 2]
            L = np.sqrt((bx - ax) ** 2 + (by - ay) ** 2 + (bz - az) ** 2)
            m = int(L / (0.25 * D)) + 1
            for k in range(m + 1):
                t = k / m
                x = ax + t * (bx - ax)
                y = ay + t * (by - ay)
                z = az + t * (bz - az) + 0.5 * D
                if periodic:
                    x -= lx * np.floor(x / lx)
                    y -= ly * np.floor(y / ly)
                i = min(nx - 1, max(0, int(x / lx * nx)))
                j = min(ny - 1, max(0, int(y / ly * ny)))
                if z > top[i, j]:
                    top[i, j] = z
    return top
