"""Rotation matrices, the ISB YXY angle sequence and the maps between rotations and vectors.

Conventions (right arm, ISB): X anterior, Y superior, Z lateral. A joint orientation is

    R = Ry(phi) @ Rx(-theta) @ Ry(psi)

with phi the plane of elevation, theta >= 0 the elevation (a rotation about -X, so positive
theta raises the arm) and psi the axial rotation (positive = internal rotation). ``R`` maps
vectors of the distal frame into the proximal frame (``R_thorax_humerus @ v_humerus``).

Every rotation of the project is built and taken apart here, in two forms:

* arrays (NumPy): angles of shape (..., 3), rotation matrices of shape (..., 3, 3), any leading
  batch dimensions; for configuration, offline work, tests and the batch path;
* component form (the ``*_rows`` functions): a matrix as a tuple of three rows whose entries
  are Python floats (one sample, plain float arithmetic, the fastest form for 3x3 in Python)
  or NumPy arrays of one shape (many samples), with the elementary functions from a backend of
  :mod:`.vec3` (``FLOAT`` or ``ARRAY``) where both forms are needed. The per-sample kernel
  uses these; ``scipy.spatial.transform`` is many times slower per sample and is used only in
  the tests, as the independent reference.

Angles are in radians. The other sequences used: the ISB scapulothoracic and clavicle sequence
``R = Ry(a) Rx(b) Rz(c)`` (:func:`yxz_rows`, :func:`yxz_angles`), the rotation about a unit axis
(:func:`axis_rotation`, Rodrigues' formula), the rotation vector (:func:`exp_map`,
:func:`log_map`) and the unit quaternion x y z w (:func:`matrix_from_quaternion`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = [
    "rot_x",
    "rot_y",
    "rot_z",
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
    "yxy_matrix_rows",
    "yxz_rows",
    "yxz_angles",
    "matrix_from_yxz",
    "rows_times_rot_x",
    "exp_rows",
    "log_rows",
    "axis_rotation",
    "axis_rotation_from_skew",
    "matrix_from_quaternion",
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


def rot_z(a):
    """Rotation about +Z by ``a`` [rad]; shape (..., 3, 3)."""
    c, s = _cs(a)
    o, z = np.ones_like(c), np.zeros_like(c)
    return np.stack(
        [np.stack([c, -s, z], -1), np.stack([s, c, z], -1), np.stack([z, z, o], -1)], -2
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
        return (math.atan2(R[0][2] if R[1][1] >= 0.0 else -R[0][2], R[0][0]), theta, 0.0)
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


# ---------------------------------------------------------------------------------------------
# Component form: rows of floats (one sample) or of arrays (backend ``m`` of :mod:`.vec3`)
# ---------------------------------------------------------------------------------------------
def yxy_matrix_rows(phi, theta, psi):
    """Rows (floats) of Ry(phi) Rx(-theta) Ry(psi); see :func:`matrix_from_yxy`."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    return ((cf * cp - sf * ct * sp, -sf * st, cf * sp + sf * ct * cp),
            (-st * sp, ct, st * cp),
            (-sf * cp - cf * ct * sp, -cf * st, -sf * sp + cf * ct * cp))


def yxy_rates_rows(q, qdot, qddot):
    """(omega, alpha) as float triples (distal frame) from YXY angles, rates and accelerations.

    The one-sample form of :func:`angular_velocity_from_yxy` and
    :func:`angular_acceleration_from_yxy`: omega = E qdot, alpha = E qddot + dE/dt qdot, with
    the columns of :func:`partial_velocities` and :func:`partial_velocities_rate`.
    """
    _, theta, psi = q
    d0, d1, d2 = qdot
    dd0, dd1, dd2 = qddot
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    e_phi = (-sp * st, ct, cp * st)  # e_theta = (-cp, 0, -sp), e_psi = (0, 1, 0)
    w = (e_phi[0] * d0 - cp * d1, e_phi[1] * d0 + d2, e_phi[2] * d0 - sp * d1)
    td, pd = d1, d2
    r_phi = (-cp * pd * st - sp * ct * td, -st * td, -sp * pd * st + cp * ct * td)  # d(e_phi)/dt
    r_theta = (sp * pd, -cp * pd)  # d(e_theta)/dt, x and z (y is 0)
    a = (e_phi[0] * dd0 - cp * dd1 + r_phi[0] * d0 + r_theta[0] * d1,
         e_phi[1] * dd0 + dd2 + r_phi[1] * d0,
         e_phi[2] * dd0 - sp * dd1 + r_phi[2] * d0 + r_theta[1] * d1)
    return w, a


def yxz_rows(a, b, c, m):
    """Rows of ``Ry(a) Rx(b) Rz(c)`` (floats or arrays, backend ``m``)."""
    ca, sa = m.cos(a), m.sin(a)
    cb, sb = m.cos(b), m.sin(b)
    cc, sc = m.cos(c), m.sin(c)
    sasb, casb = sa * sb, ca * sb
    return ((ca * cc + sasb * sc, sasb * cc - ca * sc, sa * cb),
            (cb * sc, cb * cc, -sb),
            (casb * sc - sa * cc, sa * sc + casb * cc, ca * cb))


def rows_times_rot_x(R, a, m):
    """Rows of ``R Rx(a)`` for rows ``R`` and an angle ``a`` [rad] (floats or arrays, backend ``m``).

    ``R``'s first column is kept; the other two turn about it: six products instead of the
    27 of a full matrix product.
    """
    c, s = m.cos(a), m.sin(a)
    return tuple((R[i][0], R[i][1] * c + R[i][2] * s, R[i][2] * c - R[i][1] * s) for i in range(3))


@njit(cache=True, nogil=True)
def exp_rows(w):
    """Rotation matrix (rows of floats) of the rotation vector ``w`` (3 floats) [rad].

    Compiled (numba), so that compiled code (the rate estimator's step) calls it too."""
    x, y, z = w
    th2 = x * x + y * y + z * z
    if th2 < 1e-8:  # Taylor series below 1e-4 rad keep full double precision
        a = 1.0 - th2 / 6.0 + th2 * th2 / 120.0
        b = 0.5 - th2 / 24.0 + th2 * th2 / 720.0
    else:
        th = math.sqrt(th2)
        a = math.sin(th) / th
        b = (1.0 - math.cos(th)) / th2
    # R = I + a [w]x + b ([w]x)^2, with ([w]x)^2 = w w^T - |w|^2 I
    return ((1.0 + b * (x * x - th2), -a * z + b * x * y, a * y + b * x * z),
            (a * z + b * x * y, 1.0 + b * (y * y - th2), -a * x + b * y * z),
            (-a * y + b * x * z, a * x + b * y * z, 1.0 + b * (z * z - th2)))


@njit(cache=True, nogil=True)
def log_rows(R):
    """Rotation vector (3 floats, angle in [0, pi]) of a rotation matrix given as rows of floats.

    Through the unit quaternion (Shepperd's method): accurate near 0 and near pi. Compiled
    (numba), as :func:`exp_rows`.
    """
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R
    tr = r00 + r11 + r22
    big = max(tr, r00, r11, r22)
    if big == tr:
        s = 2.0 * math.sqrt(max(1.0 + tr, 1e-300))
        qw, qx, qy, qz = 0.25 * s, (r21 - r12) / s, (r02 - r20) / s, (r10 - r01) / s
    elif big == r00:
        s = 2.0 * math.sqrt(max(1.0 + r00 - r11 - r22, 1e-300))
        qw, qx, qy, qz = (r21 - r12) / s, 0.25 * s, (r01 + r10) / s, (r02 + r20) / s
    elif big == r11:
        s = 2.0 * math.sqrt(max(1.0 - r00 + r11 - r22, 1e-300))
        qw, qx, qy, qz = (r02 - r20) / s, (r01 + r10) / s, 0.25 * s, (r12 + r21) / s
    else:
        s = 2.0 * math.sqrt(max(1.0 - r00 - r11 + r22, 1e-300))
        qw, qx, qy, qz = (r10 - r01) / s, (r02 + r20) / s, (r12 + r21) / s, 0.25 * s
    if qw < 0.0:
        qw, qx, qy, qz = -qw, -qx, -qy, -qz
    vn = math.sqrt(qx * qx + qy * qy + qz * qz)
    if vn < 1e-12:
        k = 2.0 / max(qw, 1e-300)
    else:
        k = 2.0 * math.atan2(vn, qw) / vn
    return (qx * k, qy * k, qz * k)


# ---------------------------------------------------------------------------------------------
# The ISB YXZ sequence (scapula, clavicle) as arrays
# ---------------------------------------------------------------------------------------------
def yxz_angles(R):
    """Angles (a, b, c) [rad] with ``R = Ry(a) Rx(b) Rz(c)``, b in [-pi/2, pi/2]; R (..., 3, 3)."""
    R = np.asarray(R, dtype=float)
    a = np.arctan2(R[..., 0, 2], R[..., 2, 2])
    b = np.arcsin(np.clip(-R[..., 1, 2], -1.0, 1.0))
    c = np.arctan2(R[..., 1, 0], R[..., 1, 1])
    return np.stack([a, b, c], -1)


def matrix_from_yxz(q):
    """R = Ry(a) Rx(b) Rz(c) for angles ``q = (a, b, c)`` [rad], shape (..., 3) -> (..., 3, 3)."""
    q = np.asarray(q, dtype=float)
    if q.shape[-1:] != (3,):
        raise ValueError(f"angles must have shape (..., 3), got {q.shape}")
    r = yxz_rows(q[..., 0], q[..., 1], q[..., 2], np)
    return np.stack([np.stack(row, -1) for row in r], -2)


# ---------------------------------------------------------------------------------------------
# Rotation about an axis; the unit quaternion
# ---------------------------------------------------------------------------------------------
def axis_rotation(axis, angle):
    """Rotation matrices about the unit ``axis`` (3,) by ``angle`` [rad]: (3, 3), or (N, 3, 3) for (N,) angles."""
    k = np.asarray(axis, dtype=float)
    t = np.asarray(angle, dtype=float)
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    s, c = np.sin(t)[..., None, None], np.cos(t)[..., None, None]
    return np.eye(3) + s * K + (1.0 - c) * (K @ K)


def axis_rotation_from_skew(K, K2, angle: float) -> np.ndarray:
    """:func:`axis_rotation` by one angle [rad] for a fixed axis given as ``K = [k]x`` and ``K2 = K @ K``."""
    return np.eye(3) + math.sin(angle) * K + (1.0 - math.cos(angle)) * K2


def matrix_from_quaternion(x, y, z, w) -> np.ndarray:
    """Rotation matrix (3, 3) of the unit quaternion ``(x, y, z, w)`` (floats, already normalised)."""
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
