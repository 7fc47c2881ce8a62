"""Compiled kernels (numba): the model's per-muscle loops, one implementation for one sample and a batch.

Each function here takes arrays with a leading sample axis (N samples; one sample is N = 1) and
loops over samples and muscles with scalar arithmetic, compiled by numba (``cache=True``: the
machine code is kept beside this file, or in numba's user cache when that is not writable, so
only a first run on a machine compiles). The expressions keep the operation order of the
float code they replace, so one sample gives the same numbers as before to the last bit.

Frames and units are those of the caller (:mod:`.core`); every length in metres.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["wrap_paths", "kernel_paths"]


@njit(cache=True, nogil=True)
def _path(Ox, Oy, Oz, Ix, Iy, Iz, cx, cy, cz, r):
    """One rope from O to I over the sphere (centre c, radius r), humerus frame [m].

    Returns (length, wrapped, nx, ny, nz, px, py, pz, arc): the unit line of action n of the force
    on the humerus (towards the origin), its point of application p (the origin-side tangent
    point, or the insertion for a straight rope) and the wrapped arc [rad] (0 when straight).
    See :mod:`.wrapping` for the geometry.
    """
    ox, oy, oz = Ox - cx, Oy - cy, Oz - cz
    ix, iy, iz = Ix - cx, Iy - cy, Iz - cz
    no = math.sqrt(ox * ox + oy * oy + oz * oz)
    ni = math.sqrt(ix * ix + iy * iy + iz * iz)
    dx, dy, dz = Ox - Ix, Oy - Iy, Oz - Iz
    L_s = math.sqrt(dx * dx + dy * dy + dz * dz)
    kx, ky, kz = oy * iz - oz * iy, oz * ix - ox * iz, ox * iy - oy * ix
    ncr = math.sqrt(kx * kx + ky * ky + kz * kz)
    gamma = math.atan2(ncr, ox * ix + oy * iy + oz * iz)
    ro = min(r / no, 1.0)
    ri = min(r / ni, 1.0)
    so = math.sqrt(1.0 - ro * ro)  # sin(beta_o)
    arc = gamma - math.acos(ro) - math.acos(ri)
    if not arc > 0.0:  # straight
        nx, ny, nz = dx / L_s, dy / L_s, dz / L_s
        return L_s, False, nx, ny, nz, Ix, Iy, Iz, 0.0
    ux, uy, uz = ox / no, oy / no, oz / no
    if ncr <= 1e-12 * no * ni:
        # o, c and i collinear: the plane containing the axis least aligned with o
        au, av, aw = abs(ux), abs(uy), abs(uz)
        e0, e1, e2 = 0.0, 0.0, 0.0
        if au <= av and au <= aw:
            e0 = 1.0
        elif av <= aw:
            e1 = 1.0
        else:
            e2 = 1.0
        kx, ky, kz = uy * e2 - uz * e1, uz * e0 - ux * e2, ux * e1 - uy * e0
        nk = math.sqrt(kx * kx + ky * ky + kz * kz)
        kx, ky, kz = kx / nk, ky / nk, kz / nk
    else:
        kx, ky, kz = kx / ncr, ky / ncr, kz / ncr
    # in-plane unit vector perpendicular to u, towards i: w = k x u
    wx, wy, wz = ky * uz - kz * uy, kz * ux - kx * uz, kx * uy - ky * ux
    tx = cx + r * (ro * ux + so * wx)
    ty = cy + r * (ro * uy + so * wy)
    tz = cz + r * (ro * uz + so * wz)
    l_o = no * so  # sqrt(|o|^2 - r^2)
    l_i = ni * math.sqrt(1.0 - ri * ri)
    nx, ny, nz = (Ox - tx) / l_o, (Oy - ty) / l_o, (Oz - tz) / l_o
    return l_o + l_i + r * arc, True, nx, ny, nz, tx, ty, tz, arc


@njit(cache=True, nogil=True)
def wrap_paths(O, I, centre, radius):
    """Muscle paths from origins ``O`` to insertions ``I``, both humerus frame (N, M, 3) [m]
    (``I`` may be (1, M, 3), the same for every sample), over the sphere (``centre`` (3,),
    ``radius``).

    Returns length (N, M), wrapped (N, M), direction (N, M, 3), point (N, M, 3), moment
    (N, M, 3) (point x direction, about the frame origin, per newton) and arc (N, M) [rad].
    """
    N, M = O.shape[0], O.shape[1]
    length = np.empty((N, M))
    wrapped = np.empty((N, M), dtype=np.bool_)
    d = np.empty((N, M, 3))
    p = np.empty((N, M, 3))
    mom = np.empty((N, M, 3))
    arc = np.empty((N, M))
    cx, cy, cz = centre[0], centre[1], centre[2]
    one = I.shape[0] == 1
    for n in range(N):
        k = 0 if one else n
        for j in range(M):
            L, w, nx, ny, nz, px, py, pz, a = _path(O[n, j, 0], O[n, j, 1], O[n, j, 2], I[k, j, 0], I[k, j, 1],
                                                    I[k, j, 2], cx, cy, cz, radius)
            length[n, j], wrapped[n, j], arc[n, j] = L, w, a
            d[n, j, 0], d[n, j, 1], d[n, j, 2] = nx, ny, nz
            p[n, j, 0], p[n, j, 1], p[n, j, 2] = px, py, pz
            mom[n, j, 0] = py * nz - pz * ny
            mom[n, j, 1] = pz * nx - px * nz
            mom[n, j, 2] = px * ny - py * nx
    return length, wrapped, d, p, mom, arc


@njit(cache=True, nogil=True)
def kernel_paths(R_sh, R_gh, origins, insertions, centre, radius, fmax):
    """The kernel's muscle-path stage for N samples.

    ``R_sh`` (N, 3, 3): R_scapula_humerus; ``R_gh`` (N, 3, 3): R_glenoid_humerus; ``origins``
    (N, M, 3) or (1, M, 3): scapula frame; ``insertions`` (N, M, 3) or (1, M, 3): humerus frame;
    ``fmax`` (M,) [N]. Each origin is turned into the humerus frame, o_h = R_sh^T o, and its rope
    wrapped over the sphere.

    Returns length (N, M) [m], wrapped (N, M), dg (N, M, 3) the unit line of action in the
    glenoid frame (R_gh d), mom (N, M, 3) the moment r x d per unit force (humerus frame) [m],
    A (N, 3, M) = mom F_max [N m] (the moment balance A a = D), C (N, 3, M) = dg F_max [N], and
    the anterior and superior angles (N, M) [rad] of each line of action from the glenoid's centre
    line -Z (:func:`.stability.force_angles`).
    """
    N, M = R_sh.shape[0], origins.shape[1]
    length = np.empty((N, M))
    wrapped = np.empty((N, M), dtype=np.bool_)
    dg = np.empty((N, M, 3))
    mom = np.empty((N, M, 3))
    A = np.empty((N, 3, M))
    C = np.empty((N, 3, M))
    ap = np.empty((N, M))
    si = np.empty((N, M))
    cx, cy, cz = centre[0], centre[1], centre[2]
    o_one = origins.shape[0] == 1
    i_one = insertions.shape[0] == 1
    for n in range(N):
        ko = 0 if o_one else n
        ki = 0 if i_one else n
        R = R_sh[n]
        G = R_gh[n]
        for j in range(M):
            o0, o1, o2 = origins[ko, j, 0], origins[ko, j, 1], origins[ko, j, 2]
            Ox = R[0, 0] * o0 + R[1, 0] * o1 + R[2, 0] * o2
            Oy = R[0, 1] * o0 + R[1, 1] * o1 + R[2, 1] * o2
            Oz = R[0, 2] * o0 + R[1, 2] * o1 + R[2, 2] * o2
            L, w, nx, ny, nz, px, py, pz, _ = _path(Ox, Oy, Oz, insertions[ki, j, 0], insertions[ki, j, 1],
                                                    insertions[ki, j, 2], cx, cy, cz, radius)
            length[n, j], wrapped[n, j] = L, w
            m0 = py * nz - pz * ny
            m1 = pz * nx - px * nz
            m2 = px * ny - py * nx
            mom[n, j, 0], mom[n, j, 1], mom[n, j, 2] = m0, m1, m2
            g0 = G[0, 0] * nx + G[0, 1] * ny + G[0, 2] * nz
            g1 = G[1, 0] * nx + G[1, 1] * ny + G[1, 2] * nz
            g2 = G[2, 0] * nx + G[2, 1] * ny + G[2, 2] * nz
            dg[n, j, 0], dg[n, j, 1], dg[n, j, 2] = g0, g1, g2
            f = fmax[j]
            A[n, 0, j], A[n, 1, j], A[n, 2, j] = m0 * f, m1 * f, m2 * f
            C[n, 0, j], C[n, 1, j], C[n, 2, j] = g0 * f, g1 * f, g2 * f
            ap[n, j] = math.atan2(g0, -g2)
            si[n, j] = math.atan2(g1, -g2)
    return length, wrapped, dg, mom, A, C, ap, si
