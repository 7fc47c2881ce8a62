"""Muscle paths over the humeral-head sphere (the paper's Algorithms 1 and 2).

Each muscle is a massless frictionless rope from its origin O (on the scapula) to its insertion
I (on the humerus). Where the straight segment would enter the head sphere (centre c, radius r,
fixed to the humerus) the rope follows a great-circle arc in the plane through O, I and c.

All computation is in the humerus frame, with points relative to the sphere centre:
o = O - c, i = I - c. With gamma the angle between o and i and
beta_o = arccos(r / |o|), beta_i = arccos(r / |i|) the angles from each point to its tangent
point, the wrapped arc spans ``gamma - beta_o - beta_i``. The segment penetrates the sphere
exactly when that arc is positive (equivalent to the paper's test: the line meets the sphere,
Delta >= 0, and its point closest to c lies inside the segment, 0 < t < 1), and then

    L = sqrt(|o|^2 - r^2) + sqrt(|i|^2 - r^2) + r (gamma - beta_o - beta_i).

At the switch the arc is zero and both forms give the same length and the same direction:
length and line of action are continuous. The force of a wrapped rope on the humerus acts at
the origin-side tangent point T, along T -> O; its moment about the joint centre (the humerus
frame origin) per newton is T x n. For a straight rope any point of the line gives the same
moment; the insertion is used.

Edge cases: an insertion inside the sphere is moved onto the surface when the anatomy is loaded
(|i| = r, beta_i = 0: the rope leaves the head tangentially at the insertion); when o, c and i
are collinear with c between them (gamma = pi) the wrapping plane is undefined: every great
circle gives the same length; the plane containing the humerus axis least aligned with o is
used, so the result is deterministic. Functions are vectorised over leading dimensions.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .vec3 import ARRAY

__all__ = ["MusclePaths", "muscle_paths", "wraps_paper_test"]

_AXES = np.eye(3)


@dataclass
class MusclePaths:
    """Paths of all muscles at one pose (or a batch of poses), humerus frame.

    Shapes: (..., M) for scalars, (..., M, 3) for vectors, M the number of muscles.
    """

    length: np.ndarray  # m
    wrapped: np.ndarray  # bool
    direction: np.ndarray  # unit line of action of the force on the humerus (towards the origin)
    point: np.ndarray  # m, point of application on the humerus (tangent point or insertion)
    moment: np.ndarray  # m, moment about the joint centre per newton of tension: point x direction
    arc: np.ndarray  # rad, wrapped arc angle (0 when straight)


def _norm(v):
    return np.sqrt(np.einsum("...i,...i->...", v, v))


def path_components(O, I, centre, radius, m=ARRAY):
    """Muscle paths in component form (see :mod:`.vec3`), backend ``m``.

    ``O`` and ``I`` are tuples (x, y, z) of arrays of one shape (the muscles, possibly with a
    leading sample axis) with ``m = ARRAY``, or of floats (one muscle) with ``m = FLOAT``;
    ``centre`` is a tuple of floats. Returns (length, wrapped, direction, point, moment, arc)
    with the vectors as component tuples.
    """
    cx, cy, cz = centre
    r = float(radius)
    sqrt = m.sqrt
    ox, oy, oz = O[0] - cx, O[1] - cy, O[2] - cz
    ix, iy, iz = I[0] - cx, I[1] - cy, I[2] - cz
    no = sqrt(ox * ox + oy * oy + oz * oz)
    ni = sqrt(ix * ix + iy * iy + iz * iz)
    # straight path
    dx, dy, dz = O[0] - I[0], O[1] - I[1], O[2] - I[2]
    L_s = sqrt(dx * dx + dy * dy + dz * dz)
    # wrapping geometry
    kx, ky, kz = oy * iz - oz * iy, oz * ix - ox * iz, ox * iy - oy * ix
    ncr = sqrt(kx * kx + ky * ky + kz * kz)
    gamma = m.atan2(ncr, ox * ix + oy * iy + oz * iz)
    ro = m.minimum(r / no, 1.0)
    ri = m.minimum(r / ni, 1.0)
    so = sqrt(1.0 - ro * ro)  # sin(beta_o)
    arc = gamma - m.acos(ro) - m.acos(ri)
    wrapped = arc > 0.0
    if not m.batch and not wrapped:  # one straight muscle: nothing more to compute
        nx, ny, nz = dx / L_s, dy / L_s, dz / L_s
        px, py, pz = I
        return L_s, False, (nx, ny, nz), (px, py, pz), (py * nz - pz * ny, pz * nx - px * nz, px * ny - py * nx), 0.0
    ux, uy, uz = ox / no, oy / no, oz / no
    degenerate = ncr <= 1e-12 * no * ni
    if m.batch and degenerate.any():
        # o, c and i collinear: the plane containing the axis least aligned with o
        u = np.stack([ux, uy, uz], -1)
        alt = np.cross(u, _AXES[np.argmin(np.abs(u), axis=-1)])
        alt /= _norm(alt)[..., None]
        safe = np.where(degenerate, 1.0, ncr)
        kx = np.where(degenerate, alt[..., 0], kx / safe)
        ky = np.where(degenerate, alt[..., 1], ky / safe)
        kz = np.where(degenerate, alt[..., 2], kz / safe)
    elif not m.batch and degenerate:
        au = (abs(ux), abs(uy), abs(uz))
        e = [0.0, 0.0, 0.0]
        e[au.index(min(au))] = 1.0
        kx, ky, kz = uy * e[2] - uz * e[1], uz * e[0] - ux * e[2], ux * e[1] - uy * e[0]
        nk = sqrt(kx * kx + ky * ky + kz * kz)
        kx, ky, kz = kx / nk, ky / nk, kz / nk
    else:
        kx, ky, kz = kx / ncr, ky / ncr, kz / ncr
    # in-plane unit vector perpendicular to u, towards i: w = k x u
    wx, wy, wz = ky * uz - kz * uy, kz * ux - kx * uz, kx * uy - ky * ux
    tx = cx + r * (ro * ux + so * wx)
    ty = cy + r * (ro * uy + so * wy)
    tz = cz + r * (ro * uz + so * wz)
    l_o = no * so  # sqrt(|o|^2 - r^2)
    l_i = ni * sqrt(1.0 - ri * ri)
    if not m.batch:  # one wrapped muscle
        nx, ny, nz = (O[0] - tx) / l_o, (O[1] - ty) / l_o, (O[2] - tz) / l_o
        return (l_o + l_i + r * arc, True, (nx, ny, nz), (tx, ty, tz),
                (ty * nz - tz * ny, tz * nx - tx * nz, tx * ny - ty * nx), arc)
    inv_lo = 1.0 / m.where(l_o > 0.0, l_o, 1.0)
    inv_ls = 1.0 / L_s
    where = m.where
    length = where(wrapped, l_o + l_i + r * m.maximum(arc, 0.0), L_s)
    nx = where(wrapped, (O[0] - tx) * inv_lo, dx * inv_ls)
    ny = where(wrapped, (O[1] - ty) * inv_lo, dy * inv_ls)
    nz = where(wrapped, (O[2] - tz) * inv_lo, dz * inv_ls)
    px = where(wrapped, tx, I[0])
    py = where(wrapped, ty, I[1])
    pz = where(wrapped, tz, I[2])
    moment = (py * nz - pz * ny, pz * nx - px * nz, px * ny - py * nx)
    return length, wrapped, (nx, ny, nz), (px, py, pz), moment, where(wrapped, arc, 0.0)


def muscle_paths(origin_h, insertion_h, centre, radius) -> MusclePaths:
    """Paths from origins ``origin_h`` (..., M, 3) to insertions ``insertion_h`` (M, 3) or (..., M, 3).

    All points in the humerus frame [m]; ``centre`` (3,) and ``radius`` [m] describe the sphere.
    Insertions must lie on or outside the sphere and origins outside it.
    """
    O = np.asarray(origin_h, dtype=float)
    I = np.broadcast_to(np.asarray(insertion_h, dtype=float), O.shape)
    c = tuple(float(x) for x in np.asarray(centre, dtype=float))
    length, wrapped, d, p, m, arc = path_components((O[..., 0], O[..., 1], O[..., 2]),
                                                     (I[..., 0], I[..., 1], I[..., 2]), c, radius)
    return MusclePaths(length=length, wrapped=wrapped, direction=np.stack(d, -1), point=np.stack(p, -1),
                       moment=np.stack(m, -1), arc=arc)


def wraps_paper_test(origin_h, insertion_h, centre, radius):
    """The paper's Algorithm 2, as printed (with points taken relative to the sphere centre).

    d is the unit vector from insertion to origin; Delta the discriminant of the line/sphere
    intersection; t locates the segment point closest to the centre (t = 0 at the origin,
    1 at the insertion). Wrap when Delta >= 0 and 0 < t < 1. Kept as an independent
    reference for tests of :func:`muscle_paths`.
    """
    a_o = np.asarray(origin_h, float) - centre
    a_i = np.asarray(insertion_h, float) - centre
    diff = a_o - a_i
    d = diff / _norm(diff)[..., None]
    delta = np.einsum("...i,...i->...", d, a_o) ** 2 - (np.einsum("...i,...i->...", a_o, a_o) - radius**2)
    t = np.einsum("...i,...i->...", diff, a_o) / np.einsum("...i,...i->...", diff, diff)
    return (delta >= 0.0) & (t > 0.0) & (t < 1.0)
