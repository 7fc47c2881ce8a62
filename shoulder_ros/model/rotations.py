"""Rotation matrices, the ISB YXY angle sequence and the maps between rotations and vectors.

Conventions (right arm, ISB): X anterior, Y superior, Z lateral. A joint orientation is

    R = Ry(phi) @ Rx(-theta) @ Ry(psi)

with phi the plane of elevation, theta >= 0 the elevation (a rotation about -X, so positive
theta raises the arm) and psi the axial rotation (positive = internal rotation). ``R`` maps
vectors of the distal frame into the proximal frame (``R_thorax_humerus @ v_humerus``).

Every function accepts arrays with leading batch dimensions: angles of shape (..., 3),
rotation matrices of shape (..., 3, 3). Angles are in radians.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "rot_x",
    "rot_y",
    "matrix_from_yxy",
    "yxy_from_matrix",
    "yxy_rows",
    "partial_velocities",
    "partial_velocities_rate",
    "angular_velocity_from_yxy",
    "angular_acceleration_from_yxy",
    "skew",
    "exp_map",
    "log_map",
    "is_rotation",
]

#: Below this value of sin(theta) the YXY sequence is treated as singular (phi and psi
#: rotate about the same axis) and the angle split is made by convention.
SINGULAR_SIN = 1e-9


def _cs(a):
    a = np.asarray(a, dtype=float)
    return np.cos(a), np.sin(a)


def rot_x(a):
    """Rotation about +X by ``a`` [rad]; shape (..., 3, 3)."""
    c, s = _cs(a)
    o, z = np.ones_like(c), np.zeros_like(c)
    return np.stack(
        [np.stack([o, z, z], -1), np.stack([z, c, -s], -1), np.stack([z, s, c], -1)], -2
    )


def rot_y(a):
    """Rotation about +Y by ``a`` [rad]; shape (..., 3, 3)."""
    c, s = _cs(a)
    o, z = np.ones_like(c), np.zeros_like(c)
    return np.stack(
        [np.stack([c, z, s], -1), np.stack([z, o, z], -1), np.stack([-s, z, c], -1)], -2
    )


def matrix_from_yxy(q):
    """R = Ry(phi) Rx(-theta) Ry(psi) for angles ``q = (phi, theta, psi)``, shape (..., 3)."""
    q = np.asarray(q, dtype=float)
    if q.shape[-1:] != (3,):
        raise ValueError(f"angles must have shape (..., 3), got {q.shape}")
    cf, sf = _cs(q[..., 0])
    ct, st = _cs(q[..., 1])
    cp, sp = _cs(q[..., 2])
    r0 = np.stack([cf * cp - sf * ct * sp, -sf * st, cf * sp + sf * ct * cp], -1)
    r1 = np.stack([-st * sp, ct, st * cp], -1)
    r2 = np.stack([-sf * cp - cf * ct * sp, -cf * st, -sf * sp + cf * ct * cp], -1)
    return np.stack([r0, r1, r2], -2)


def yxy_from_matrix(R):
    """Angles (phi, theta, psi) of ``R = Ry(phi) Rx(-theta) Ry(psi)``, theta in [0, pi].

    phi and psi are in (-pi, pi]. Where sin(theta) < SINGULAR_SIN (arm along the Y axis) only
    phi + psi (theta = 0) or phi - psi (theta = pi) is defined: the whole rotation is then
    reported in phi and psi = 0.
    """
    R = np.asarray(R, dtype=float)
    theta = np.arccos(np.clip(R[..., 1, 1], -1.0, 1.0))
    st = np.hypot(R[..., 0, 1], R[..., 2, 1])
    regular = st > SINGULAR_SIN
    phi = np.where(regular, np.arctan2(-R[..., 0, 1], -R[..., 2, 1]), np.arctan2(R[..., 0, 2] * np.sign(R[..., 1, 1]), R[..., 0, 0]))
    psi = np.where(regular, np.arctan2(-R[..., 1, 0], R[..., 1, 2]), 0.0)
    return np.stack([phi, theta, psi], -1)


def yxy_rows(R, m):
    """:func:`yxy_from_matrix` in the component form of :mod:`.vec3` (backend ``m``)."""
    theta = m.acos(m.clip(R[1][1], -1.0, 1.0))
    st = m.sqrt(R[0][1] * R[0][1] + R[2][1] * R[2][1])
    if not m.batch:
        if st > SINGULAR_SIN:
            return (math.atan2(-R[0][1], -R[2][1]), theta, math.atan2(-R[1][0], R[1][2]))
        return (math.atan2(math.copysign(R[0][2], R[1][1]), R[0][0]), theta, 0.0)
    regular = st > SINGULAR_SIN
    phi = np.where(regular, np.arctan2(-R[0][1], -R[2][1]), np.arctan2(R[0][2] * np.sign(R[1][1]), R[0][0]))
    psi = np.where(regular, np.arctan2(-R[1][0], R[1][2]), 0.0)
    return (phi, theta, psi)


def partial_velocities(q):
    """Partial velocities e_i = d(omega)/d(qdot_i) in the distal frame, as the columns of E.

    Returns E of shape (..., 3, 3) with ``omega_distal = E @ qdot``. Columns (corrected Eq. 6
    of the paper for the elevation about -X):
    e_phi = (-sin psi sin theta, cos theta, cos psi sin theta), e_theta = (-cos psi, 0, -sin psi),
    e_psi = (0, 1, 0). det(E) = -sin(theta): singular at theta = 0 and pi.
    """
    q = np.asarray(q, dtype=float)
    ct, st = _cs(q[..., 1])
    cp, sp = _cs(q[..., 2])
    z, o = np.zeros_like(ct), np.ones_like(ct)
    col_phi = np.stack([-sp * st, ct, cp * st], -1)
    col_theta = np.stack([-cp, z, -sp], -1)
    col_psi = np.stack([z, o, z], -1)
    return np.stack([col_phi, col_theta, col_psi], -1)


def partial_velocities_rate(q, qdot):
    """Time derivative dE/dt of :func:`partial_velocities` along the motion, shape (..., 3, 3)."""
    q = np.asarray(q, dtype=float)
    qdot = np.asarray(qdot, dtype=float)
    ct, st = _cs(q[..., 1])
    cp, sp = _cs(q[..., 2])
    td, pd = qdot[..., 1], qdot[..., 2]
    z = np.zeros_like(ct)
    d_phi = np.stack(
        [-cp * pd * st - sp * ct * td, -st * td, -sp * pd * st + cp * ct * td], -1
    )
    d_theta = np.stack([sp * pd, z, -cp * pd], -1)
    d_psi = np.stack([z, z, z], -1)
    return np.stack([d_phi, d_theta, d_psi], -1)


def angular_velocity_from_yxy(q, qdot):
    """Angular velocity of the distal frame relative to the proximal one, in the distal frame."""
    return np.einsum("...ij,...j->...i", partial_velocities(q), np.asarray(qdot, dtype=float))


def angular_acceleration_from_yxy(q, qdot, qddot):
    """Angular acceleration (distal frame) = E qddot + dE/dt qdot."""
    E = partial_velocities(q)
    Ed = partial_velocities_rate(q, qdot)
    return np.einsum("...ij,...j->...i", E, np.asarray(qddot, dtype=float)) + np.einsum(
        "...ij,...j->...i", Ed, np.asarray(qdot, dtype=float)
    )


def skew(v):
    """Cross-product matrix [v]x, shape (..., 3, 3)."""
    v = np.asarray(v, dtype=float)
    z = np.zeros_like(v[..., 0])
    return np.stack(
        [
            np.stack([z, -v[..., 2], v[..., 1]], -1),
            np.stack([v[..., 2], z, -v[..., 0]], -1),
            np.stack([-v[..., 1], v[..., 0], z], -1),
        ],
        -2,
    )


def exp_map(w):
    """Rotation matrix of the rotation vector ``w`` (axis * angle [rad]), shape (..., 3, 3)."""
    w = np.asarray(w, dtype=float)
    th2 = np.einsum("...i,...i->...", w, w)
    th = np.sqrt(th2)
    small = th < 1e-4
    # Taylor series below 1e-4 rad keep full double precision.
    safe = np.where(small, 1.0, th)
    a = np.where(small, 1.0 - th2 / 6.0 + th2 * th2 / 120.0, np.sin(safe) / safe)
    b = np.where(small, 0.5 - th2 / 24.0 + th2 * th2 / 720.0, (1.0 - np.cos(safe)) / (safe * safe))
    K = skew(w)
    eye = np.broadcast_to(np.eye(3), K.shape)
    return eye + a[..., None, None] * K + b[..., None, None] * (K @ K)


def log_map(R):
    """Rotation vector (axis * angle, angle in [0, pi]) of the rotation matrix ``R``.

    Computed through the unit quaternion (Shepperd's method), accurate near 0 and near pi.
    """
    R = np.asarray(R, dtype=float)
    tr = R[..., 0, 0] + R[..., 1, 1] + R[..., 2, 2]
    d = np.stack([tr, R[..., 0, 0], R[..., 1, 1], R[..., 2, 2]], -1)
    k = np.argmax(d, axis=-1)
    q = np.empty(R.shape[:-2] + (4,))
    # Case 0: the trace is the largest.
    s0 = np.sqrt(np.maximum(1.0 + tr, 1e-300)) * 2.0
    c0 = np.stack(
        [0.25 * s0, (R[..., 2, 1] - R[..., 1, 2]) / s0, (R[..., 0, 2] - R[..., 2, 0]) / s0,
         (R[..., 1, 0] - R[..., 0, 1]) / s0], -1)
    s1 = np.sqrt(np.maximum(1.0 + R[..., 0, 0] - R[..., 1, 1] - R[..., 2, 2], 1e-300)) * 2.0
    c1 = np.stack(
        [(R[..., 2, 1] - R[..., 1, 2]) / s1, 0.25 * s1, (R[..., 0, 1] + R[..., 1, 0]) / s1,
         (R[..., 0, 2] + R[..., 2, 0]) / s1], -1)
    s2 = np.sqrt(np.maximum(1.0 - R[..., 0, 0] + R[..., 1, 1] - R[..., 2, 2], 1e-300)) * 2.0
    c2 = np.stack(
        [(R[..., 0, 2] - R[..., 2, 0]) / s2, (R[..., 0, 1] + R[..., 1, 0]) / s2, 0.25 * s2,
         (R[..., 1, 2] + R[..., 2, 1]) / s2], -1)
    s3 = np.sqrt(np.maximum(1.0 - R[..., 0, 0] - R[..., 1, 1] + R[..., 2, 2], 1e-300)) * 2.0
    c3 = np.stack(
        [(R[..., 1, 0] - R[..., 0, 1]) / s3, (R[..., 0, 2] + R[..., 2, 0]) / s3,
         (R[..., 1, 2] + R[..., 2, 1]) / s3, 0.25 * s3], -1)
    q = np.choose(k[..., None], [c0, c1, c2, c3])
    q = np.where(q[..., :1] < 0.0, -q, q)
    v = q[..., 1:]
    vn = np.sqrt(np.einsum("...i,...i->...", v, v))
    angle = 2.0 * np.arctan2(vn, q[..., 0])
    small = vn < 1e-12
    scale = np.where(small, 2.0 / np.maximum(q[..., 0], 1e-300), angle / np.where(small, 1.0, vn))
    return v * scale[..., None]


def is_rotation(R, tol=1e-6):
    """True where ``R`` is orthonormal with determinant +1 to within ``tol``."""
    R = np.asarray(R, dtype=float)
    if R.shape[-2:] != (3, 3):
        return False
    err = np.abs(np.swapaxes(R, -1, -2) @ R - np.eye(3)).max(axis=(-2, -1))
    return np.logical_and(err < tol, np.abs(np.linalg.det(R) - 1.0) < tol)
