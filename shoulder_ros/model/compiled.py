"""Compiled kernels (numba): the model's work over the muscles, one implementation for one sample and a batch.

Each function here takes arrays with a leading sample axis (N samples; one sample is N = 1) and
loops over samples and muscles with scalar arithmetic, compiled by numba (``cache=True``: the
machine code is kept beside this file, or in numba's user cache when that is not writable, so
only a first run on a machine compiles; :meth:`.core.ShoulderModel.warm_up` loads it before a
stream's first sample). Where they replace float code, the expressions keep its order of
operations, and where NumPy summed they add as NumPy does, so one sample gives the same numbers
as before to the last bit; the exceptions are named where they are (the fibres' products, the
region's rows, the constrained and capacity problems' exact solutions in place of DAQP's
approximations).

Frames and units are those of the caller (:mod:`.core`); every length in metres.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .stability import MIN_FORCE as _MIN_FORCE

__all__ = ["wrap_paths", "kernel_paths", "kernel_paths_into", "kernel_results", "share_exact", "refine_active_set",
           "residual", "exact_qp", "fibre_factors", "capacity_fill", "capacity_used", "dual_qp", "region_rows",
           "region_demand", "region_in_order", "girdle_origins"]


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
    """:func:`kernel_paths_into` into new arrays: returns (length, wrapped, dg, mom, A, C, ap, si)."""
    N, M = R_sh.shape[0], origins.shape[1]
    length = np.empty((N, M))
    wrapped = np.empty((N, M), dtype=np.bool_)
    dg = np.empty((N, M, 3))
    mom = np.empty((N, M, 3))
    A = np.empty((N, 3, M))
    C = np.empty((N, 3, M))
    ap = np.empty((N, M))
    si = np.empty((N, M))
    kernel_paths_into(R_sh, R_gh, origins, insertions, centre, radius, fmax, length, wrapped, dg, mom, A, C, ap, si)
    return length, wrapped, dg, mom, A, C, ap, si


@njit(cache=True, nogil=True)
def kernel_paths_into(R_sh, R_gh, origins, insertions, centre, radius, fmax, length, wrapped, dg, mom, A, C, ap, si):
    """The kernel's muscle-path stage for N samples, written into the arrays given (a compiled
    function's new arrays cost more to hand to Python than arrays it is given to fill).

    ``R_sh`` (N, 3, 3): R_scapula_humerus; ``R_gh`` (N, 3, 3): R_glenoid_humerus; ``origins``
    (N, M, 3) or (1, M, 3): scapula frame; ``insertions`` (N, M, 3) or (1, M, 3): humerus frame;
    ``fmax`` (M,) [N]. Each origin is turned into the humerus frame, o_h = R_sh^T o, and its rope
    wrapped over the sphere.

    Writes length (N, M) [m], wrapped (N, M), dg (N, M, 3) the unit line of action in the
    glenoid frame (R_gh d), mom (N, M, 3) the moment r x d per unit force (humerus frame) [m],
    A (N, 3, M) = mom F_max [N m] (the moment balance A a = D), C (N, 3, M) = dg F_max [N], and
    the anterior and superior angles (N, M) [rad] of each line of action from the glenoid's centre
    line -Z (:func:`.stability.force_angles`).
    """
    N, M = R_sh.shape[0], origins.shape[1]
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


@njit(cache=True, nogil=True)
def _resultants(act, fmax, dg, mom, R_gh, f0, group_of, n_groups):
    """The resultants stage for N samples: muscle forces F = a F_max [N] (N, M); each group's
    resultant force sum F dg (glenoid frame) and moment about the joint centre R_gh sum F mom
    (glenoid frame) (N, G, 3) [N, N m]; the contact force, the sum of the groups' forces plus
    R_gh f0 (N, 3) [N], the force of the humerus on the glenoid.

    ``act`` (N, M); ``dg``, ``mom`` (N, M, 3) from :func:`kernel_paths`; ``R_gh`` (N, 3, 3);
    ``f0`` (N, 3): the joint force the muscles do not carry, humerus frame; ``group_of`` (M,):
    each muscle's group. Sums run in muscle order within a group, then over the groups in order.
    """
    N, M = act.shape
    forces = np.empty((N, M))
    gf = np.zeros((N, n_groups, 3))
    gm = np.zeros((N, n_groups, 3))
    contact = np.empty((N, 3))
    mh = np.empty(3)
    for n in range(N):
        for j in range(M):
            F = act[n, j] * fmax[j]
            forces[n, j] = F
            g = group_of[j]
            gf[n, g, 0] += F * dg[n, j, 0]
            gf[n, g, 1] += F * dg[n, j, 1]
            gf[n, g, 2] += F * dg[n, j, 2]
        G = R_gh[n]
        for g in range(n_groups):
            mh[0] = 0.0
            mh[1] = 0.0
            mh[2] = 0.0
            for j in range(M):
                if group_of[j] == g:
                    F = forces[n, j]
                    mh[0] += F * mom[n, j, 0]
                    mh[1] += F * mom[n, j, 1]
                    mh[2] += F * mom[n, j, 2]
            for k in range(3):
                gm[n, g, k] = G[k, 0] * mh[0] + G[k, 1] * mh[1] + G[k, 2] * mh[2]
        t0, t1, t2 = gf[n, 0, 0], gf[n, 0, 1], gf[n, 0, 2]
        for g in range(1, n_groups):
            t0, t1, t2 = t0 + gf[n, g, 0], t1 + gf[n, g, 1], t2 + gf[n, g, 2]
        f00, f01, f02 = f0[n, 0], f0[n, 1], f0[n, 2]
        contact[n, 0] = t0 + (G[0, 0] * f00 + G[0, 1] * f01 + G[0, 2] * f02)
        contact[n, 1] = t1 + (G[1, 0] * f00 + G[1, 1] * f01 + G[1, 2] * f02)
        contact[n, 2] = t2 + (G[2, 0] * f00 + G[2, 1] * f01 + G[2, 2] * f02)
    return forces, gf, gm, contact


@njit(cache=True, nogil=True)
def _locus(fx, fy, fz, radius):
    """(valid, anterior, superior, magnitude) of the line through the joint centre along f
    (:func:`.stability.locus`)."""
    mag = math.sqrt(fx * fx + fy * fy + fz * fz)
    valid = (mag > _MIN_FORCE) and (fz < 0.0)
    k = radius / max(mag, _MIN_FORCE) if valid else 0.0
    return valid, fx * k, fy * k, mag


@njit(cache=True, nogil=True)
def _measures(act, forces, gf, gm, contact, sc, vec, R_sh, dg, length, ap_m, si_m, kf, ki, rows_, flags, gvalid, state):
    """The stability measures of N samples and every number of each gathered in one row.

    Inputs: ``act`` (N, M) the activations F / F_max; ``forces`` (N, M), ``gf``, ``gm`` (N, G, 3), ``contact`` (N, 3) from
    :func:`_resultants`; ``sc`` (N, 7): solve status, moment residual [N m], region
    feasible (0/1), the three demands [Pa^2], capacity used; ``vec`` (N, 3, 3): omega, alpha
    (humerus frame) and the required moment D; ``R_sh`` (N, 3, 3); ``dg``, ``length``, ``ap_m``,
    ``si_m`` from :func:`kernel_paths`. ``kf``: glenoid radius [m], tan of the anterior,
    posterior, superior and inferior balance stability angles, the anterior angle [rad], the
    least compression of a valid estimate [N], the margin threshold [rad], the capacity
    threshold, the rim tolerance, the singular sine of the YXY angles. ``ki``: the rotator
    cuff's and the deltoid's group, the largest status of a balanced solve, 1 when the
    capacity judges the state, 1 when the mode is constrained.

    Writes into the arrays given: rows (N, width), flags (N, 7): contact locus valid, cuff
    locus valid, deltoid locus valid, inside the region, valid estimate, every number finite,
    some muscle at its upper bound (a >= 1 - 1e-9); the groups' locus valid (N, G); the
    instantaneous state (N,): 0 unknown, 1 stable, 2 unstable. The row's order is that of
    ``core._sample_layout``: the glenohumeral YXY angles, omega, alpha,
    D, the contact force, the cuff's and the deltoid's force and moment, the three loci, the
    nine scalars (magnitude, anterior and superior angle, margin, residual, three demands,
    capacity), forces, lengths, the lines' two angles, the lines (3 M), the groups' forces and
    moments (3 G each) and loci (2 G). The rules are those of ``core.ShoulderModel._stage_results``.
    """
    N, M = forces.shape
    G = gf.shape[1]
    rg = kf[0]
    cuff, delt = ki[0], ki[1]
    for n in range(N):
        o = rows_[n]
        R = R_sh[n]
        # glenohumeral YXY angles (rotations.yxy_rows)
        theta = math.acos(min(max(R[1, 1], -1.0), 1.0))
        st = math.sqrt(R[0, 1] * R[0, 1] + R[2, 1] * R[2, 1])
        if st > kf[10]:
            o[0], o[1], o[2] = math.atan2(-R[0, 1], -R[2, 1]), theta, math.atan2(-R[1, 0], R[1, 2])
        else:
            o[0], o[1], o[2] = math.atan2(R[0, 2] if R[1, 1] >= 0.0 else -R[0, 2], R[0, 0]), theta, 0.0
        for k in range(3):
            o[3 + k] = vec[n, 0, k]
            o[6 + k] = vec[n, 1, k]
            o[9 + k] = vec[n, 2, k]
            o[12 + k] = contact[n, k]
            o[15 + k] = gf[n, cuff, k]
            o[18 + k] = gm[n, cuff, k]
            o[21 + k] = gf[n, delt, k]
            o[24 + k] = gm[n, delt, k]
        fx, fy, fz = contact[n, 0], contact[n, 1], contact[n, 2]
        cv, cx, cy, mag = _locus(fx, fy, fz, rg)
        o[27], o[28] = cx, cy
        # the groups' loci (their valid flags and coordinates), the cuff's and the deltoid's among them
        base = 42 + 7 * M + 6 * G
        for g in range(G):
            v, x, y, _ = _locus(gf[n, g, 0], gf[n, g, 1], gf[n, g, 2], rg)
            gvalid[n, g] = v
            o[base + 2 * g], o[base + 2 * g + 1] = x, y
        o[29], o[30] = o[base + 2 * cuff], o[base + 2 * cuff + 1]
        o[31], o[32] = o[base + 2 * delt], o[base + 2 * delt + 1]
        ap = math.atan2(fx, -fz)
        si = math.atan2(fy, -fz)
        margin = kf[5] - ap
        # inside the stability region (stability.inside_region), its rim included
        depth = max(-fz, _MIN_FORCE)
        t_ap = fx / (depth * (kf[1] if fx >= 0.0 else kf[2]))
        t_si = fy / (depth * (kf[3] if fy >= 0.0 else kf[4]))
        inside = (t_ap * t_ap + t_si * t_si <= 1.0 + kf[9]) and (fz < 0.0) and cv
        status = sc[n, 0]
        valid = (status <= ki[2]) and cv and (-fz >= kf[6])
        if ki[3] == 1:  # capacity used beyond the threshold, judged even unbalanced
            unstable = sc[n, 6] > kf[8]
            judged = valid or unstable
        else:
            unstable = (sc[n, 2] == 0.0) if ki[4] == 1 else (margin < kf[7])
            judged = valid
        state[n] = (2 if unstable else 1) if judged else 0
        o[33], o[34], o[35], o[36] = mag, ap, si, margin
        o[37] = sc[n, 1]
        o[38], o[39], o[40], o[41] = sc[n, 3], sc[n, 4], sc[n, 5], sc[n, 6]
        for j in range(M):
            o[42 + j] = forces[n, j]
            o[42 + M + j] = length[n, j]
            o[42 + 2 * M + j] = ap_m[n, j]
            o[42 + 3 * M + j] = si_m[n, j]
            o[42 + 4 * M + 3 * j] = dg[n, j, 0]
            o[43 + 4 * M + 3 * j] = dg[n, j, 1]
            o[44 + 4 * M + 3 * j] = dg[n, j, 2]
        b = 42 + 7 * M
        for g in range(G):
            for k in range(3):
                o[b + 3 * g + k] = gf[n, g, k]
                o[b + 3 * G + 3 * g + k] = gm[n, g, k]
        finite = True
        for i in range(rows_.shape[1]):
            if not math.isfinite(o[i]):
                finite = False
                break
        flags[n, 0], flags[n, 1], flags[n, 2] = cv, gvalid[n, cuff], gvalid[n, delt]
        saturated = False
        for j in range(M):
            if act[n, j] >= 1.0 - 1e-9:
                saturated = True
                break
        flags[n, 3], flags[n, 4], flags[n, 5], flags[n, 6] = inside, valid, finite, saturated


@njit(cache=True, nogil=True)
def kernel_results(act, vec, sc, dg, mom, R_sh, R_gh, length, ap_m, si_m, fmax, group_of, n_groups, kf, ki, rows_,
                   flags, gvalid, state):
    """The resultants and measures stages of N samples in one call: :func:`_resultants` (the
    forces, the groups' resultants and the contact force, from the activations ``act`` and the
    joint force f0 = ``vec[:, 3]``, humerus frame), then :func:`_measures` (with omega, alpha
    and D = ``vec[:, :3]``), written into ``rows_``, ``flags``, ``gvalid``, ``state`` as
    :func:`_measures` writes them."""
    forces, gf, gm, contact = _resultants(act, fmax, dg, mom, R_gh, vec[:, 3], group_of, n_groups)
    _measures(act, forces, gf, gm, contact, sc, vec, R_sh, dg, length, ap_m, si_m, kf, ki, rows_, flags, gvalid, state)


# -- the paper's load sharing: exact solutions on an active set --------------------------------
#
# The float code of loadsharing.LoadSharingSolver (the closed form, the exact solution on an
# active set with its KKT test, the active-set search), in the same operations and order, so
# the numbers and the decisions are the same bit for bit. An active set is two boolean masks
# over the muscles (lower bound, upper bound); index sets are taken in ascending order.

@njit(cache=True, nogil=True)
def _spd3(m00, m01, m02, m11, m12, m22, x0, x1, x2, singular_det):
    """Solve the symmetric 3x3 system M x = b by cofactors: (regular, x0, x1, x2)."""
    a, b_, c, d, e, f = m00, m01, m02, m11, m12, m22
    c00 = d * f - e * e
    c01 = c * e - b_ * f
    c02 = b_ * e - c * d
    det = a * c00 + b_ * c01 + c * c02
    scale = (a + d + f) / 3.0
    if not (det > singular_det * scale * scale * scale) or not math.isfinite(det):
        return False, 0.0, 0.0, 0.0
    c11 = a * f - c * c
    c12 = b_ * c - a * e
    c22 = a * d - b_ * b_
    inv = 1.0 / det
    return (True, (c00 * x0 + c01 * x1 + c02 * x2) * inv, (c01 * x0 + c11 * x1 + c12 * x2) * inv,
            (c02 * x0 + c12 * x1 + c22 * x2) * inv)


@njit(cache=True, nogil=True)
def _multipliers(A, free, b0, b1, b2, singular_det):
    """(regular, lambda) of A_free A_free^T lambda = b, the Gram matrix summed in muscle order."""
    m00 = m01 = m02 = m11 = m12 = m22 = 0.0
    for j in range(A.shape[1]):
        if free[j]:
            x, y, z = A[0, j], A[1, j], A[2, j]
            m00 += x * x
            m01 += x * y
            m02 += x * z
            m11 += y * y
            m12 += y * z
            m22 += z * z
    return _spd3(m00, m01, m02, m11, m12, m22, b0, b1, b2, singular_det)


@njit(cache=True, nogil=True)
def residual(A, a, D):
    """|A a - D| (each row summed in muscle order)."""
    s = 0.0
    for k in range(3):
        e = 0.0
        for j in range(A.shape[1]):
            e += A[k, j] * a[j]
        e = e - D[k]
        s += e * e
    return math.sqrt(s)


@njit(cache=True, nogil=True)
def _kkt(A, D, lower, upper, slack, singular_det, out):
    """The exact optimum on the active set (lower, upper) into ``out``, if it passes the KKT test."""
    n = A.shape[1]
    free = np.empty(n, dtype=np.bool_)
    nfree = 0
    for j in range(n):
        free[j] = not (lower[j] or upper[j])
        if free[j]:
            nfree += 1
    if nfree < 3:
        return False
    b0, b1, b2 = D[0], D[1], D[2]
    for j in range(n):
        if upper[j]:
            b0 -= A[0, j]
            b1 -= A[1, j]
            b2 -= A[2, j]
    ok, l0, l1, l2 = _multipliers(A, free, b0, b1, b2, singular_det)
    if not ok:
        return False
    for j in range(n):
        g = l0 * A[0, j] + l1 * A[1, j] + l2 * A[2, j]
        if free[j]:
            if g < -slack or g > 1.0 + slack:
                return False
            out[j] = min(max(g, 0.0), 1.0)
        elif lower[j]:
            if g > slack:
                return False
            out[j] = 0.0
        else:
            if g < 1.0 - slack:
                return False
            out[j] = 1.0
    return True


@njit(cache=True, nogil=True)
def _column_sum(A, k, idx, count):
    """sum of A[k, idx[:count]] in order, as NumPy adds the rows of ``A[:, idx].sum(axis=1)``
    (checked bit for bit in the tests)."""
    r = A[k, idx[0]]
    for i in range(1, count):
        r = r + A[k, idx[i]]
    return r


@njit(cache=True, nogil=True)
def refine_active_set(A, D, a, tol, max_iter, slack, singular_det):
    """The exact optimum near ``a`` by a short active-set search (``LoadSharingSolver._refine``):
    (found, optimum (n,), lower mask, upper mask)."""
    n = A.shape[1]
    lower = np.empty(n, dtype=np.bool_)
    upper = np.empty(n, dtype=np.bool_)
    for j in range(n):
        lower[j] = a[j] <= tol
        upper[j] = a[j] >= 1.0 - tol
    out = np.zeros(n)
    free = np.empty(n, dtype=np.bool_)
    up = np.empty(n, dtype=np.int64)
    g = np.empty(n)
    for _ in range(max_iter):
        # at least three free variables are needed to meet three moment equations: release the
        # bound variable farthest from its bound (the largest index among equals)
        while True:
            nb = 0
            for j in range(n):
                if lower[j] or upper[j]:
                    nb += 1
            if n - nb >= 3:
                break
            best, bj = -np.inf, -1
            for j in range(n):
                v = a[j] if lower[j] else (1.0 - a[j] if upper[j] else -np.inf)
                if (lower[j] or upper[j]) and (v > best or (v == best and j > bj)):
                    best, bj = v, j
            lower[bj] = False
            upper[bj] = False
        nu = 0
        for j in range(n):
            free[j] = not (lower[j] or upper[j])
            if upper[j]:
                up[nu] = j
                nu += 1
        if nu:
            b0 = D[0] - _column_sum(A, 0, up, nu)
            b1 = D[1] - _column_sum(A, 1, up, nu)
            b2 = D[2] - _column_sum(A, 2, up, nu)
        else:
            b0, b1, b2 = D[0], D[1], D[2]
        ok, l0, l1, l2 = _multipliers(A, free, b0, b1, b2, singular_det)
        if not ok:
            return False, out, lower, upper
        for j in range(n):
            g[j] = l0 * A[0, j] + l1 * A[1, j] + l2 * A[2, j]
        worst, move, kind = slack, -1, 0
        for j in range(n):  # primal feasibility of the free variables
            if free[j]:
                if -g[j] > worst:
                    worst, move, kind = -g[j], j, 1  # onto its lower bound
                if g[j] - 1.0 > worst:
                    worst, move, kind = g[j] - 1.0, j, 2  # onto its upper bound
        for j in range(n):  # sign of the bound multipliers
            if lower[j] and g[j] > worst:
                worst, move, kind = g[j], j, 3
        for j in range(n):
            if upper[j] and 1.0 - g[j] > worst:
                worst, move, kind = 1.0 - g[j], j, 4
        if move < 0:
            for j in range(n):
                out[j] = 1.0 if upper[j] else (min(max(g[j], 0.0), 1.0) if free[j] else 0.0)
            return True, out, lower, upper
        if kind == 1:
            lower[move] = True
        elif kind == 2:
            upper[move] = True
        elif kind == 3:
            lower[move] = False
        else:
            upper[move] = False
    return False, out, lower, upper


@njit(cache=True, nogil=True)
def share_exact(A, D, lower, upper, warm, tol_residual, slack, singular_det):
    """The paper's load sharing of one sample without a QP solver (``LoadSharingSolver.solve``
    up to its solver stages): the exact optimum on the warm start's active set (``warm``: the
    masks ``lower``, ``upper`` hold it), the closed form, the exact optimum on the active set
    the closed form suggests, the active-set search from there; each accepted only if it passes
    the KKT test and balances D within ``tol_residual``.

    Returns (code, a (n,), status (0 closed form, 1 bounded), residual, lower, upper). ``code``:
    1 found, the warm start kept; 2 found, the new warm start in (lower, upper); 0 not found,
    the warm start kept; 3 not found, the search's active set is the new warm start. Not found,
    the caller goes on with the QP solvers.
    """
    n = A.shape[1]
    out = np.zeros(n)
    if warm and _kkt(A, D, lower, upper, slack, singular_det, out):
        r = residual(A, out, D)
        if not r > tol_residual:
            bounded = False
            for j in range(n):
                bounded = bounded or lower[j] or upper[j]
            return 1, out, 1 if bounded else 0, r, lower, upper
    everything = np.ones(n, dtype=np.bool_)
    ok, l0, l1, l2 = _multipliers(A, everything, D[0], D[1], D[2], singular_det)
    if not ok:
        return 0, out, 1, 0.0, lower, upper
    a = np.empty(n)
    inside = True
    for j in range(n):
        a[j] = l0 * A[0, j] + l1 * A[1, j] + l2 * A[2, j]
        inside = inside and a[j] >= 0.0 and a[j] <= 1.0
    if inside:
        return 2, a, 0, residual(A, a, D), np.zeros(n, dtype=np.bool_), np.zeros(n, dtype=np.bool_)
    lo = a < 0.0
    hi = a > 1.0
    if _kkt(A, D, lo, hi, slack, singular_det, out):
        r = residual(A, out, D)
        if not r > tol_residual:
            return 2, out, 1, r, lo, hi
    found, x, lo2, hi2 = refine_active_set(A, D, a, 1e-7, 12, slack, singular_det)
    if found:
        r = residual(A, x, D)
        if r <= tol_residual:
            return 2, x, 1, r, lo2, hi2
        return 3, x, 1, r, lo2, hi2
    return 0, out, 1, 0.0, lower, upper


# -- the capacity problem: the fibres' force-length factors and the rows written per sample -----

@njit(cache=True, nogil=True)
def _interp(x, xp, fp, left, right):
    """np.interp at one point (the same formula: the segment's slope times the offset, plus its start)."""
    n = xp.shape[0]
    if x < xp[0]:
        return left
    if x > xp[n - 1]:
        return right
    if x == xp[n - 1]:
        return fp[n - 1]
    lo, hi = 0, n - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if xp[mid] <= x:
            lo = mid
        else:
            hi = mid
    slope = (fp[lo + 1] - fp[lo]) / (xp[lo + 1] - xp[lo])
    y = slope * (x - xp[lo]) + fp[lo]
    if math.isnan(y):  # as NumPy: an infinite slope times a zero offset
        y = slope * (x - xp[lo + 1]) + fp[lo + 1]
        if math.isnan(y) and fp[lo] == fp[lo + 1]:
            y = fp[lo]
    return y


@njit(cache=True, nogil=True)
def fibre_factors(lengths, R, Gi, Gv, slack, h2, straight, weight, inv_opt, member, millard, x, a, xp, p, thelen, fa,
                  fp):
    """(active factor, passive force / maximal force) of every muscle, (N, M) each, added into
    ``fa`` and ``fp`` (zeros given) (:meth:`.fibres.MuscleFibres.factors`).

    ``lengths`` (N, M) path lengths [m]; ``R`` (N, 3, 3) R_scapula_humerus; ``Gi``, ``Gv``
    (L, K): each reference line's muscle-tendon length from the features [lengths, 1, r, r r^T]
    (r the row-major rotation), as the indices of its nonzero coefficients, in increasing order,
    and the coefficients (padded with index 0 and coefficient 0); per line: tendon slack [m],
    squared fibre height [m^2], 1 for a line without
    pennation, force weight, 1 / optimal fibre length; ``member`` (L, M) the lines of each
    muscle. Millard 2012 curves (``millard``): the tables (x, a) active and (xp, p) passive;
    Thelen 2003 otherwise, ``thelen`` = (shape factor gamma, k_PE / e0, expm1(k_PE)). The
    products are summed in order, not as NumPy's matrix products did: equal to them to rounding.
    """
    N, M = lengths.shape
    L, K = Gv.shape
    feat = np.empty(M + 91)
    for n in range(N):
        for j in range(M):
            feat[j] = lengths[n, j]
        feat[M] = 1.0
        for i in range(3):
            for k in range(3):
                feat[M + 1 + 3 * i + k] = R[n, i, k]
        for u in range(9):
            for v in range(9):
                feat[M + 10 + 9 * u + v] = feat[M + 1 + u] * feat[M + 1 + v]
        for r in range(L):
            s = 0.0
            for c in range(K):
                s += feat[Gi[r, c]] * Gv[r, c]
            c = max(s - slack[r], 0.0)
            lm = math.sqrt(c * c + h2[r])
            st = straight[r]
            w_cos = weight[r] * (c + st) / (lm + st)
            l = lm * inv_opt[r]
            if millard:
                act = _interp(l, x, a, 0.0, 0.0)
                pas = _interp(l, xp, p, 0.0, p[p.shape[0] - 1])
            else:
                d = l - 1.0
                act = math.exp(-(d * d) / thelen[0])
                pas = math.expm1(max(d, 0.0) * thelen[1]) / thelen[2]
            for j in range(M):
                if member[r, j] != 0.0:
                    fa[n, j] += w_cos * act * member[r, j]
                    fp[n, j] += w_cos * pas * member[r, j]


@njit(cache=True, nogil=True)
def capacity_fill(A, D, C, f0g, fa, fp, rows_, bounds, bounds0, Ac, bu, bl):
    """Write the sample-dependent rows and bounds of the capacity problem of N samples into
    ``Ac`` (N, 3 + n + 2, n + 1), ``bu``, ``bl`` (N, ...) (``core.ShoulderModel._capacity_fill``).

    ``A``, ``C`` (N, 3, n), ``D``, ``f0g`` (N, 3); ``fa``, ``fp`` (N, n): the fibres' active
    factors and passive forces (None: without fibres); ``rows_`` (2, 3), ``bounds`` (3, 2),
    ``bounds0`` (2,): the anterior-limit and compression rows per body weight. With fibres each
    column of A and C is scaled by its active factor and the passive forces move to the known
    side: A a = D - A p, f = C a + (f0 + C p).
    """
    N, _, n = A.shape
    for s in range(N):
        d0, d1, d2 = D[s, 0], D[s, 1], D[s, 2]
        g0, g1, g2 = f0g[s, 0], f0g[s, 1], f0g[s, 2]
        if fa is not None:
            e0 = e1 = e2 = 0.0
            h0 = h1 = h2 = 0.0
            for j in range(n):
                e0 += A[s, 0, j] * fp[s, j]
                e1 += A[s, 1, j] * fp[s, j]
                e2 += A[s, 2, j] * fp[s, j]
                h0 += C[s, 0, j] * fp[s, j]
                h1 += C[s, 1, j] * fp[s, j]
                h2 += C[s, 2, j] * fp[s, j]
            d0, d1, d2 = d0 - e0, d1 - e1, d2 - e2
            g0, g1, g2 = g0 + h0, g1 + h1, g2 + h2
        for j in range(n):
            k = 1.0 if fa is None else fa[s, j]
            c0, c1, c2 = C[s, 0, j] * k, C[s, 1, j] * k, C[s, 2, j] * k
            Ac[s, 0, j], Ac[s, 1, j], Ac[s, 2, j] = A[s, 0, j] * k, A[s, 1, j] * k, A[s, 2, j] * k
            Ac[s, 3 + n, j] = rows_[0, 0] * c0 + rows_[0, 1] * c1 + rows_[0, 2] * c2
            Ac[s, 4 + n, j] = rows_[1, 0] * c0 + rows_[1, 1] * c1 + rows_[1, 2] * c2
        bu[s, n + 1], bu[s, n + 2], bu[s, n + 3] = d0, d1, d2
        bl[s, n + 1], bl[s, n + 2], bl[s, n + 3] = d0, d1, d2
        bl[s, 2 * n + 4] = g0 * bounds[0, 0] + g1 * bounds[1, 0] + g2 * bounds[2, 0] + bounds0[0]
        bl[s, 2 * n + 5] = g0 * bounds[0, 1] + g1 * bounds[1, 1] + g2 * bounds[2, 1] + bounds0[1]


# -- the stability region: which samples need its solve, its rows, the demand -----------------

@njit(cache=True, nogil=True)
def region_rows(act, status, C, f0g, G, tol, bw, bounded, todo, H, h):
    """The samples whose paper solution leaves the region polygon, and their polygon rows
    (``forms.outside_region``): a sample is solved when balanced (status at most ``bounded``)
    and its contact force f = C a + f0g [N] outside the polygon G f >= -tol (G (P, 3) face
    normals, glenoid frame); then H = G C / bw (P, M) and h = -G f0g / bw (P,) (normalised
    forces, H a >= h). ``act`` (N, M), ``status`` (N,), ``C`` (N, 3, M), ``f0g`` (N, 3).

    Writes ``todo`` (N,) bool, and the rows of those samples into ``H`` (N, P, M) and ``h``
    (N, P), given as zeros (the rows of the other samples stay zero). The products are summed
    in order, not as NumPy's matrix products did: equal to rounding.
    """
    N, M = act.shape
    P = G.shape[0]
    for n in range(N):
        todo[n] = False
        if status[n] > bounded:
            continue
        f0, f1, f2 = f0g[n, 0], f0g[n, 1], f0g[n, 2]
        for j in range(M):
            a = act[n, j]
            f0 += C[n, 0, j] * a
            f1 += C[n, 1, j] * a
            f2 += C[n, 2, j] * a
        worst = np.inf
        for k in range(P):
            worst = min(worst, G[k, 0] * f0 + G[k, 1] * f1 + G[k, 2] * f2)
        if worst >= -tol:
            continue
        todo[n] = True
        for k in range(P):
            for j in range(M):
                H[n, k, j] = (G[k, 0] * C[n, 0, j] + G[k, 1] * C[n, 1, j] + G[k, 2] * C[n, 2, j]) / bw
            h[n, k] = -(G[k, 0] * f0g[n, 0] + G[k, 1] * f0g[n, 1] + G[k, 2] * f0g[n, 2]) / bw


@njit(cache=True, nogil=True)
def _pairwise(v, n):
    """sum of v[:n] as NumPy adds a 1-D array: in order below eight terms, else eight running
    sums combined pairwise, then the rest (checked bit for bit in the tests)."""
    if n < 8:
        r = -0.0
        for i in range(n):
            r += v[i]
        return r
    acc = np.empty(8)
    for j in range(8):
        acc[j] = v[j]
    i = 8
    while i < n - (n % 8):
        for j in range(8):
            acc[j] += v[i + j]
        i += 8
    res = ((acc[0] + acc[1]) + (acc[2] + acc[3])) + ((acc[4] + acc[5]) + (acc[6] + acc[7]))
    while i < n:
        res += v[i]
        i += 1
    return res


@njit(cache=True, nogil=True)
def _square_sum(a, idx):
    """sum of a[idx]^2 as NumPy's ``(a * a)[idx].sum()``."""
    v = np.empty(idx.shape[0])
    for i in range(idx.shape[0]):
        v[i] = a[idx[i]] * a[idx[i]]
    return _pairwise(v, idx.shape[0])


@njit(cache=True, nogil=True)
def region_demand(a_region, a_paper, k2, every, cuff, deltoid):
    """The stability demand of a sample: k^2 (sum a_c^2 - sum a_p^2) over the muscles
    ``every``, the rotator cuff's and the deltoid's (index arrays) [Pa^2], a_c the region
    solution and a_p the paper solution; the sums as NumPy adds them."""
    return (k2 * (_square_sum(a_region, every) - _square_sum(a_paper, every)),
            k2 * (_square_sum(a_region, cuff) - _square_sum(a_paper, cuff)),
            k2 * (_square_sum(a_region, deltoid) - _square_sum(a_paper, deltoid)))


# -- the constrained load sharing: exact solutions on an active set ----------------------------

@njit(cache=True, nogil=True)
def _cholesky_solve(M, b, k):
    """Solve the symmetric positive definite M[:k, :k] x = b[:k] (Cholesky); (ok, x)."""
    L = np.zeros((k, k))
    scale = 0.0
    for i in range(k):
        scale = max(scale, M[i, i])
    for i in range(k):
        for j in range(i + 1):
            s = M[i, j]
            for t in range(j):
                s -= L[i, t] * L[j, t]
            if i == j:
                if not s > 1e-13 * scale:
                    return False, b[:k].copy()
                L[i, i] = math.sqrt(s)
            else:
                L[i, j] = s / L[j, j]
    y = np.empty(k)
    for i in range(k):
        s = b[i]
        for t in range(i):
            s -= L[i, t] * y[t]
        y[i] = s / L[i, i]
    x = np.empty(k)
    for i in range(k - 1, -1, -1):
        s = y[i]
        for t in range(i + 1, k):
            s -= L[t, i] * x[t]
        x[i] = s / L[i, i]
    return True, x


@njit(cache=True, nogil=True)
def exact_qp(E, e0, G, g0, lb, ub, winv, lower, upper, faces, tol, slack, max_iter):
    """A small strictly convex QP without a QP solver: min sum x_i^2 / (2 winv_i) subject to
    E x = e0, G x >= g0 and lb <= x <= ub, by an active-set search from the working set
    (``lower``, ``upper``: the variables at a bound; ``faces``: the rows of G held with
    equality), usually the previous sample's.

    Each step solves the equality-constrained problem on the free variables exactly
    (x_free = W^-1 E_k^T nu, E_k the rows of E and the held rows of G, the bound variables
    fixed) and moves the worst violation into or out of the working set: a free variable
    beyond a bound, a bound variable whose multiplier has the wrong sign, a row of G violated
    by more than ``tol``, a held row with a negative multiplier. It stops when the KKT
    conditions hold, so the answer is the unique optimum, or after ``max_iter`` steps (not
    found: the caller uses a QP solver). Returns (found, x, lower, upper, faces).
    """
    n = E.shape[1]
    q = E.shape[0]
    P = G.shape[0]
    lo, up, fa = lower.copy(), upper.copy(), faces.copy()
    x = np.zeros(n)
    K = np.empty((q + P, n))
    e = np.empty(q + P)
    rows_ = np.empty(q + P, dtype=np.int64)
    M = np.empty((q + P, q + P))
    for _ in range(max_iter):
        k = 0
        for r in range(q):
            for j in range(n):
                K[k, j] = E[r, j]
            e[k] = e0[r]
            rows_[k] = -1
            k += 1
        for r in range(P):
            if fa[r]:
                for j in range(n):
                    K[k, j] = G[r, j]
                e[k] = g0[r]
                rows_[k] = r
                k += 1
        nfree = 0
        for j in range(n):
            if not (lo[j] or up[j]):
                nfree += 1
        if nfree < k:
            return False, x, lo, up, fa
        for i in range(k):  # the fixed variables to the right side
            for j in range(n):
                if lo[j] and lb[j] != 0.0:
                    e[i] -= K[i, j] * lb[j]
                elif up[j]:
                    e[i] -= K[i, j] * ub[j]
        for i in range(k):
            for m in range(i + 1):
                t = 0.0
                for j in range(n):
                    if not (lo[j] or up[j]):
                        t += K[i, j] * K[m, j] * winv[j]
                M[i, m] = t
                M[m, i] = t
        ok, nu = _cholesky_solve(M, e, k)
        if not ok:
            return False, x, lo, up, fa
        worst, kind, which = slack, 0, -1
        for j in range(n):
            g = 0.0
            for i in range(k):
                g += K[i, j] * nu[i]
            g *= winv[j]  # the value the variable would take if free
            if lo[j]:
                x[j] = lb[j]
                if g - lb[j] > worst:
                    worst, kind, which = g - lb[j], 1, j  # free it
            elif up[j]:
                x[j] = ub[j]
                if ub[j] - g > worst:
                    worst, kind, which = ub[j] - g, 2, j
            else:
                x[j] = g
                if lb[j] - g > worst:
                    worst, kind, which = lb[j] - g, 3, j  # onto its lower bound
                if g - ub[j] > worst:
                    worst, kind, which = g - ub[j], 4, j
        for i in range(q, k):  # a held row pulls (its multiplier is negative): release it
            if -nu[i] > worst:
                worst, kind, which = -nu[i], 5, rows_[i]
        for r in range(P):  # a row not held and violated
            if not fa[r]:
                t = -g0[r]
                for j in range(n):
                    t += G[r, j] * min(max(x[j], lb[j]), ub[j])
                if -t > tol and -t > worst:
                    worst, kind, which = -t, 6, r
        if kind == 0:
            for j in range(n):
                x[j] = min(max(x[j], lb[j]), ub[j])
            return True, x, lo, up, fa
        if kind == 1:
            lo[which] = False
        elif kind == 2:
            up[which] = False
        elif kind == 3:
            lo[which] = True
        elif kind == 4:
            up[which] = True
        elif kind == 5:
            fa[which] = False
        else:
            fa[which] = True
    return False, x, lo, up, fa


@njit(cache=True, nogil=True)
def region_in_order(A, D, H, h, todo, act, k2, every, cuff, deltoid, ws, tol, slack, max_iter, start, a_out, demand,
                    resid):
    """The constrained problem of a batch's samples outside the region, in order, from
    position ``start`` of ``todo`` (the samples' indices; ``H`` (K, P, M), ``h`` (K, P) their
    rows, :func:`region_rows`): the exact search (:func:`exact_qp`, bounds [0, 1], unit
    weights) from the working set ``ws`` (3, max(M, P)) bool, updated in place (rows: lower,
    upper, faces), as the one-sample :meth:`.loadsharing.RegionLoadSharing.constrained` does;
    writes each sample's solution, its demand (:func:`region_demand` against the paper
    solution ``act``) and moment residual at its position in ``a_out`` (K, M), ``demand``
    (K, 3), ``resid`` (K,). Stops at the first sample the search does not solve and returns
    its position (K when all are solved), the working set left as it was before it: the caller
    solves that one otherwise and calls again from the next.
    """
    K = todo.shape[0]
    M = A.shape[2]
    P = H.shape[1]
    zeros, ones = np.zeros(M), np.ones(M)
    lo, up, fa = ws[0, :M].copy(), ws[1, :M].copy(), ws[2, :P].copy()
    for i in range(start, K):
        k = todo[i]
        found, a, lo2, up2, fa2 = exact_qp(A[k], D[k], H[i], h[i], zeros, ones, ones, lo, up, fa, tol, slack, max_iter)
        if not found:
            ws[0, :M], ws[1, :M], ws[2, :P] = lo, up, fa
            return i
        lo, up, fa = lo2, up2, fa2
        for j in range(M):
            a_out[i, j] = a[j]
        demand[i, 0], demand[i, 1], demand[i, 2] = region_demand(a, act[k], k2, every, cuff, deltoid)
        resid[i] = residual(A[k], a, D[k])
    ws[0, :M], ws[1, :M], ws[2, :P] = lo, up, fa
    return K


# -- a dual active-set QP (Goldfarb and Idnani 1983): the capacity problem ---------------------

@njit(cache=True, nogil=True)
def _givens(a, b):
    """(c, s, rho): the rotation taking (a, b) to (rho, 0)."""
    rho = math.hypot(a, b)
    if rho == 0.0:
        return 1.0, 0.0, 0.0
    return a / rho, b / rho, rho


@njit(cache=True, nogil=True)
def _rotate_columns(J, k, c, s):
    """Columns k, k + 1 of J turned by (c, s): J[:, k] c + J[:, k + 1] s, -J[:, k] s + J[:, k + 1] c."""
    for i in range(J.shape[0]):
        x, y = J[i, k], J[i, k + 1]
        J[i, k] = c * x + s * y
        J[i, k + 1] = -s * x + c * y


@njit(cache=True, nogil=True)
def _directions(J, R, N, nz, cnt, p, q, d, z, r):
    """For row p of N (its nonzeros ``nz[p, :cnt[p]]``) and q held rows: d = J^T N_p, the
    primal direction z = J[:, q:] d[q:], the dual direction r = R[:q, :q]^-1 d[:q]; returns
    (|d[q:]|^2 = N_p . z, |d|^2)."""
    n = J.shape[0]
    dn = 0.0
    for k in range(n):
        t = 0.0
        for c in range(cnt[p]):
            i = nz[p, c]
            t += J[i, k] * N[p, i]
        d[k] = t
        dn += t * t
    zz = 0.0
    for k in range(q, n):
        zz += d[k] * d[k]
    for i in range(n):
        t = 0.0
        for k in range(q, n):
            t += J[i, k] * d[k]
        z[i] = t
    for k in range(q - 1, -1, -1):
        t = d[k]
        for l in range(k + 1, q):
            t -= R[k, l] * r[l]
        r[k] = t / R[k, k]
    return zz, dn


@njit(cache=True, nogil=True)
def _add_row(J, R, d, q):
    """Hold one more row (d = J^T N_p from :func:`_directions`): d[q + 1:] rotated into d[q]
    (J's columns with it), then d[:q + 1] is R's column q."""
    for k in range(J.shape[0] - 1, q, -1):
        c, s, rho = _givens(d[k - 1], d[k])
        d[k - 1], d[k] = rho, 0.0
        _rotate_columns(J, k - 1, c, s)
    for k in range(q + 1):
        R[k, q] = d[k]


@njit(cache=True, nogil=True)
def _drop_row(J, R, act, u, q, kd):
    """Release the held row at position kd of q: R's later columns shifted left, its triangle
    restored by rotations of rows (J's columns with them)."""
    for k in range(kd, q - 1):
        act[k] = act[k + 1]
        u[k] = u[k + 1]
        for l in range(k + 2):
            R[l, k] = R[l, k + 1]
    q -= 1
    for k in range(kd, q):
        c, s, rho = _givens(R[k, k], R[k + 1, k])
        R[k, k], R[k + 1, k] = rho, 0.0
        for l in range(k + 1, q):
            y0, y1 = R[k, l], R[k + 1, l]
            R[k, l] = c * y0 + s * y1
            R[k + 1, l] = -s * y0 + c * y1
        _rotate_columns(J, k, c, s)


@njit(cache=True, nogil=True)
def dual_qp(h, N, b, meq, tol, max_iter):
    """min sum h_i x_i^2 / 2 subject to N[:meq] x = b[:meq] and N[meq:] x >= b[meq:] (h > 0),
    by the dual active-set method of Goldfarb and Idnani (1983, Math. Programming 27:1), from
    the unconstrained minimum x = 0 with no warm start: the steps, and so the answer's rounding,
    depend on the problem alone.

    The equalities are held first. Then each step takes the most violated inequality (by more
    than ``tol`` times its row's norm) and moves towards it; a held inequality whose multiplier
    would turn negative on the way is released first. The held rows' normals are kept
    factored, J^T N_held = [R; 0] with J = H^-1/2 Q, and updated by plane rotations; rows are
    read by their nonzeros. Returns (status, x, steps): status 0 solved (x the unique
    optimum), 1 infeasible, 2 not solved (an equality dependent on the others, or more than
    ``max_iter`` steps): the caller then uses a QP solver; the rows held at the end (m,) bool.
    """
    m, n = N.shape
    x = np.zeros(n)
    J = np.zeros((n, n))
    R = np.zeros((n, n))
    d, z, r, u = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    act = np.empty(n, dtype=np.int64)
    held = np.zeros(m, dtype=np.bool_)
    nz = np.empty((m, n), dtype=np.int64)
    cnt = np.zeros(m, dtype=np.int64)
    norm = np.zeros(m)
    for i in range(m):
        for j in range(n):
            if N[i, j] != 0.0:
                nz[i, cnt[i]] = j
                cnt[i] += 1
                norm[i] += N[i, j] * N[i, j]
        norm[i] = math.sqrt(norm[i])
    for i in range(n):
        J[i, i] = 1.0 / math.sqrt(h[i])
    q = 0
    steps = 0
    for p in range(meq):
        zz, dn = _directions(J, R, N, nz, cnt, p, q, d, z, r)
        if not zz > 1e-20 * dn:
            return 2, x, steps, held
        t = b[p]
        for j in range(n):
            t -= N[p, j] * x[j]
        t /= zz
        for j in range(n):
            x[j] += t * z[j]
        for k in range(q):
            u[k] -= t * r[k]
        _add_row(J, R, d, q)
        act[q], u[q] = p, t
        held[p] = True
        q += 1
    while True:
        p, worst = -1, tol
        for i in range(meq, m):
            if held[i] or norm[i] == 0.0:
                continue
            t = b[i]
            for c in range(cnt[i]):
                t -= N[i, nz[i, c]] * x[nz[i, c]]
            if t > worst * norm[i]:
                p, worst = i, t / norm[i]
        if p < 0:
            return 0, x, steps, held
        up = 0.0  # row p's multiplier
        while True:
            steps += 1
            if steps > max_iter:
                return 2, x, steps, held
            zz, dn = _directions(J, R, N, nz, cnt, p, q, d, z, r)
            t2, kd = np.inf, -1  # the first held inequality whose multiplier reaches zero
            for k in range(meq, q):
                if r[k] > 0.0 and u[k] / r[k] < t2:
                    t2, kd = u[k] / r[k], k
            full = zz > 1e-20 * dn
            if full:
                t1 = b[p]
                for c in range(cnt[p]):
                    t1 -= N[p, nz[p, c]] * x[nz[p, c]]
                t1 /= zz
                full = t1 <= t2
                t = min(t1, t2)
                for j in range(n):
                    x[j] += t * z[j]
            elif kd < 0:
                return 1, x, steps, held
            else:
                t = t2
            for k in range(q):
                u[k] -= t * r[k]
            up += t
            if full:
                _add_row(J, R, d, q)
                act[q], u[q] = p, up
                held[p] = True
                q += 1
                break
            held[act[kd]] = False
            _drop_row(J, R, act, u, q, kd)
            q -= 1


@njit(cache=True, nogil=True)
def capacity_used(A, D, C, f0g, fa, fp, rows_, bounds, bounds0, params, ws, out, status):
    """The anterior capacity used of N samples, in order (``core.ShoulderModel._capacity_stage``):
    the least s such that activations 0 <= a_j <= s balance the arm (A a = D) and keep the
    contact force compressive and inside the anterior limit: min s^2 + eps |a|^2, s <= ``s_max``,
    on the rows :func:`capacity_fill` writes.

    ``params``: (s_max, eps, the rows' tolerance, the KKT slack, the search's steps, the dual
    method's steps).

    Each sample: the exact active-set search (:func:`exact_qp`) from the working set ``ws``
    (3, n + 2) bool, updated in place: the variables at their lower and upper bounds (rows 0
    and 1, n + 1 used), the rows s - a_j >= 0 and the two limits held (row 2): the last
    sample's. Where the search does not end, the dual method from a cold start
    (:func:`dual_qp`), then the search again from the rows it holds, so that the answer is
    computed on the optimum's working set whichever way it was found. Writes ``out`` (N,), s,
    and ``status`` (N,): 0 found by the search, 1 no forces within s_max can do it (s =
    s_max), 2 not solved (s = nan: the caller uses a QP solver), 3 found by the search after
    the dual method, 4 the dual method's own solution.
    """
    s_max, eps, tol, slack, max_iter, dual_steps = (params[0], params[1], params[2], params[3], int(params[4]),
                                                    int(params[5]))
    N, _, n = A.shape
    nv = n + 1
    m = 3 + nv + 1 + n + 2
    # the dual method's rows: A a = D; a_j >= 0; s >= 0; -s >= -s_max; s - a_j >= 0; the limits
    Nr = np.zeros((m, nv))
    b = np.zeros(m)
    h = np.full(nv, eps)
    h[n] = 1.0
    # the search's: E x = D; G x >= g (s - a_j >= 0, the limits); 0 <= x <= (inf, s_max)
    G = np.zeros((n + 2, nv))
    g = np.zeros(n + 2)
    lb = np.zeros(nv)
    ub = np.full(nv, 1e30)
    ub[n] = s_max
    winv = np.full(nv, 1.0 / eps)
    winv[n] = 1.0
    for j in range(n):
        Nr[3 + j, j] = 1.0
        Nr[5 + n + j, j] = -1.0
        Nr[5 + n + j, n] = 1.0
        G[j, j] = -1.0
        G[j, n] = 1.0
    Nr[3 + n, n] = 1.0
    Nr[4 + n, n] = -1.0
    b[4 + n] = -s_max
    Ac = np.zeros((1, 3 + n + 2, nv))
    bu = np.zeros((1, 2 * n + 6))
    bl = np.zeros((1, 2 * n + 6))
    lo, up, fc = ws[0, :nv].copy(), ws[1, :nv].copy(), ws[2].copy()
    for k in range(N):
        status[k] = 0
        capacity_fill(A[k:k + 1], D[k:k + 1], C[k:k + 1], f0g[k:k + 1], None if fa is None else fa[k:k + 1],
                      None if fp is None else fp[k:k + 1], rows_, bounds, bounds0, Ac, bu, bl)
        E = Ac[0, :3]
        e = bu[0, n + 1:n + 4]
        for i in range(2):
            for j in range(nv):
                G[n + i, j] = Ac[0, 3 + n + i, j]
            g[n + i] = bl[0, 2 * n + 4 + i]
        found, x, lo2, up2, fc2 = exact_qp(E, e, G, g, lb, ub, winv, lo, up, fc, tol, slack, max_iter)
        if not found:
            for i in range(3):
                for j in range(nv):
                    Nr[i, j] = E[i, j]
                b[i] = e[i]
            for i in range(2):
                for j in range(nv):
                    Nr[m - 2 + i, j] = G[n + i, j]
                b[m - 2 + i] = g[n + i]
            st, xd, _, held = dual_qp(h, Nr, b, 3, tol, dual_steps)
            status[k] = st
            if st == 1:
                out[k] = s_max
                continue
            if st == 2:
                out[k] = np.nan
                continue
            for j in range(nv):
                lo[j] = held[3 + j]
                up[j] = False
            for j in range(n):
                fc[j] = held[5 + n + j]
            up[n] = held[4 + n]
            fc[n] = held[m - 2]
            fc[n + 1] = held[m - 1]
            found, x, lo2, up2, fc2 = exact_qp(E, e, G, g, lb, ub, winv, lo, up, fc, tol, slack, max_iter)
            if found:
                status[k] = 3
            else:
                status[k] = 4
                x = xd
        if found:
            lo, up, fc = lo2, up2, fc2
        out[k] = min(max(x[n], 0.0), s_max)
    ws[0, :nv] = lo
    ws[1, :nv] = up
    ws[2] = fc


# -- the girdle: where the origins on the thorax and the clavicle are, per sample -------------

@njit(cache=True, nogil=True)
def girdle_origins(R_ts, R_tc, moving, body, origins, sc, ac_c, ac_s, k):
    """Muscle origins in the scapula frame (N, M, 3) [m] at N girdle poses
    (``core.ShoulderModel._origins_scapula``).

    ``R_ts``, ``R_tc`` (N, 3, 3): R_thorax_scapula and R_thorax_clavicle; ``moving``: the
    clavicle moves (else ``R_tc`` holds its rest orientation and the joint centre stays);
    ``body`` (M,): 0 scapula, 1 thorax, 2 clavicle; ``origins`` (M, 3) in the body's frame
    (thorax origins relative to the rest joint centre, clavicle origins from the SC joint
    ``sc``). The joint centre moves by c = R_tc ac_c - R_ts ac_s + k (``ac_c``: the AC joint in
    the clavicle frame, ``ac_s`` in the scapula frame, ``k`` the rest offset). A thorax origin o
    is R_ts^T (o - c); a clavicle origin R_ts^T (sc + R_tc o - c); a scapula origin o.
    """
    N, M = R_ts.shape[0], origins.shape[0]
    out = np.empty((N, M, 3))
    for n in range(N):
        S, Cl = R_ts[n], R_tc[n]
        c0 = c1 = c2 = 0.0
        if moving:
            c0 = (Cl[0, 0] * ac_c[0] + Cl[0, 1] * ac_c[1] + Cl[0, 2] * ac_c[2]
                  - (S[0, 0] * ac_s[0] + S[0, 1] * ac_s[1] + S[0, 2] * ac_s[2]) + k[0])
            c1 = (Cl[1, 0] * ac_c[0] + Cl[1, 1] * ac_c[1] + Cl[1, 2] * ac_c[2]
                  - (S[1, 0] * ac_s[0] + S[1, 1] * ac_s[1] + S[1, 2] * ac_s[2]) + k[1])
            c2 = (Cl[2, 0] * ac_c[0] + Cl[2, 1] * ac_c[1] + Cl[2, 2] * ac_c[2]
                  - (S[2, 0] * ac_s[0] + S[2, 1] * ac_s[1] + S[2, 2] * ac_s[2]) + k[2])
        for j in range(M):
            o0, o1, o2 = origins[j, 0], origins[j, 1], origins[j, 2]
            if body[j] == 0:
                out[n, j, 0], out[n, j, 1], out[n, j, 2] = o0, o1, o2
                continue
            if body[j] == 2:
                o0, o1, o2 = (sc[0] + (Cl[0, 0] * o0 + Cl[0, 1] * o1 + Cl[0, 2] * o2),
                              sc[1] + (Cl[1, 0] * o0 + Cl[1, 1] * o1 + Cl[1, 2] * o2),
                              sc[2] + (Cl[2, 0] * o0 + Cl[2, 1] * o1 + Cl[2, 2] * o2))
            if moving:
                o0, o1, o2 = o0 - c0, o1 - c1, o2 - c2
            out[n, j, 0] = S[0, 0] * o0 + S[1, 0] * o1 + S[2, 0] * o2
            out[n, j, 1] = S[0, 1] * o0 + S[1, 1] * o1 + S[2, 1] * o2
            out[n, j, 2] = S[0, 2] * o0 + S[1, 2] * o1 + S[2, 2] * o2
    return out
