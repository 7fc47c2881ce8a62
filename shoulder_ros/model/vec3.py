"""Three-vector algebra in component form, for one sample or many with the same code.

A vector is a tuple ``(x, y, z)`` and a matrix a tuple of three rows, whose components are
either Python floats (one sample: plain float arithmetic, the fastest form for 3-vectors in
Python) or NumPy arrays of one shape (many samples, or the six muscles: the same expressions
then run vectorised). The physics in :mod:`.core` is written once in this form and evaluated
both ways; the elementary functions come from a backend, :data:`FLOAT` or :data:`ARRAY`.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np

__all__ = ["dot", "cross", "add", "sub", "scale", "norm", "mv", "mtv", "mm", "mtm", "mmt", "rows", "exp_rows",
           "log_rows", "yxy_matrix_rows", "FLOAT", "ARRAY"]


def dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def add(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


def sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def scale(a, s):
    return (a[0] * s, a[1] * s, a[2] * s)


def norm(a, sqrt):
    return sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])


def mv(R, v):
    """R v."""
    return (R[0][0] * v[0] + R[0][1] * v[1] + R[0][2] * v[2],
            R[1][0] * v[0] + R[1][1] * v[1] + R[1][2] * v[2],
            R[2][0] * v[0] + R[2][1] * v[1] + R[2][2] * v[2])


def mtv(R, v):
    """R^T v."""
    return (R[0][0] * v[0] + R[1][0] * v[1] + R[2][0] * v[2],
            R[0][1] * v[0] + R[1][1] * v[1] + R[2][1] * v[2],
            R[0][2] * v[0] + R[1][2] * v[1] + R[2][2] * v[2])


def mm(A, B):
    """A B."""
    (a00, a01, a02), (a10, a11, a12), (a20, a21, a22) = A
    (b00, b01, b02), (b10, b11, b12), (b20, b21, b22) = B
    return ((a00 * b00 + a01 * b10 + a02 * b20, a00 * b01 + a01 * b11 + a02 * b21, a00 * b02 + a01 * b12 + a02 * b22),
            (a10 * b00 + a11 * b10 + a12 * b20, a10 * b01 + a11 * b11 + a12 * b21, a10 * b02 + a11 * b12 + a12 * b22),
            (a20 * b00 + a21 * b10 + a22 * b20, a20 * b01 + a21 * b11 + a22 * b21, a20 * b02 + a21 * b12 + a22 * b22))


def mtm(A, B):
    """A^T B."""
    (a00, a01, a02), (a10, a11, a12), (a20, a21, a22) = A
    (b00, b01, b02), (b10, b11, b12), (b20, b21, b22) = B
    return ((a00 * b00 + a10 * b10 + a20 * b20, a00 * b01 + a10 * b11 + a20 * b21, a00 * b02 + a10 * b12 + a20 * b22),
            (a01 * b00 + a11 * b10 + a21 * b20, a01 * b01 + a11 * b11 + a21 * b21, a01 * b02 + a11 * b12 + a21 * b22),
            (a02 * b00 + a12 * b10 + a22 * b20, a02 * b01 + a12 * b11 + a22 * b21, a02 * b02 + a12 * b12 + a22 * b22))


def rows(R, batch: bool):
    """Component form of a (3, 3) or (N, 3, 3) array: floats, or (N, 1) columns for broadcasting."""
    if not batch:
        return tuple(tuple(r) for r in np.asarray(R, dtype=float).tolist())
    R = np.asarray(R, dtype=float)
    return tuple(tuple(R[:, i, j][:, None] for j in range(3)) for i in range(3))


def exp_rows(w):
    """Rotation matrix (rows of floats) of the rotation vector ``w`` (3 floats) [rad]."""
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


def log_rows(R):
    """Rotation vector (3 floats, angle in [0, pi]) of a rotation matrix given as rows of floats.

    Through the unit quaternion (Shepperd's method): accurate near 0 and near pi.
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


def mmt(A, B):
    """A B^T."""
    (a00, a01, a02), (a10, a11, a12), (a20, a21, a22) = A
    (b00, b01, b02), (b10, b11, b12), (b20, b21, b22) = B
    return ((a00 * b00 + a01 * b01 + a02 * b02, a00 * b10 + a01 * b11 + a02 * b12, a00 * b20 + a01 * b21 + a02 * b22),
            (a10 * b00 + a11 * b01 + a12 * b02, a10 * b10 + a11 * b11 + a12 * b12, a10 * b20 + a11 * b21 + a12 * b22),
            (a20 * b00 + a21 * b01 + a22 * b02, a20 * b10 + a21 * b11 + a22 * b12, a20 * b20 + a21 * b21 + a22 * b22))


def yxy_matrix_rows(phi, theta, psi):
    """Rows (floats) of Ry(phi) Rx(-theta) Ry(psi); see :func:`.rotations.matrix_from_yxy`."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    return ((cf * cp - sf * ct * sp, -sf * st, cf * sp + sf * ct * cp),
            (-st * sp, ct, st * cp),
            (-sf * cp - cf * ct * sp, -cf * st, -sf * sp + cf * ct * cp))


def _fwhere(c, a, b):
    return a if c else b


#: elementary functions on Python floats
FLOAT = SimpleNamespace(sqrt=math.sqrt, atan2=math.atan2, acos=math.acos, cos=math.cos, sin=math.sin,
                        maximum=max, minimum=min, where=_fwhere, clip=lambda x, lo, hi: min(max(x, lo), hi),
                        batch=False)
#: elementary functions on NumPy arrays
ARRAY = SimpleNamespace(sqrt=np.sqrt, atan2=np.arctan2, acos=np.arccos, cos=np.cos, sin=np.sin,
                        maximum=np.maximum, minimum=np.minimum, where=np.where, clip=np.clip, batch=True)
