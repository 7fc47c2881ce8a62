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


def muscle_paths(origin_h, insertion_h, centre, radius) -> MusclePaths:
    """Paths from origins ``origin_h`` (..., M, 3) to insertions ``insertion_h`` (M, 3) or (..., M, 3).

    All points in the humerus frame [m]; ``centre`` (3,) and ``radius`` [m] describe the sphere.
    Insertions must lie on or outside the sphere and origins outside it.
    """
    O = np.asarray(origin_h, dtype=float)
    I = np.broadcast_to(np.asarray(insertion_h, dtype=float), O.shape)
    c = np.asarray(centre, dtype=float)
    r = float(radius)
    o = O - c
    i = I - c
    no = _norm(o)
    ni = _norm(i)
    # Straight path.
    d = O - I
    L_straight = _norm(d)
    n_straight = d / L_straight[..., None]
    # Wrapping geometry.
    cross = np.cross(o, i)
    ncross = _norm(cross)
    dot = np.einsum("...i,...i->...", o, i)
    gamma = np.arctan2(ncross, dot)
    ratio_o = np.minimum(r / no, 1.0)
    ratio_i = np.minimum(r / ni, 1.0)
    beta_o = np.arccos(ratio_o)
    beta_i = np.arccos(ratio_i)
    arc = gamma - beta_o - beta_i
    wrapped = arc > 0.0
    u_o = o / no[..., None]
    # Plane normal; for collinear points choose a deterministic plane.
    degenerate = ncross <= 1e-12 * no * ni
    if np.any(degenerate):
        least = np.argmin(np.abs(u_o), axis=-1)
        ref = _AXES[least]
        alt = np.cross(u_o, ref)
        alt /= _norm(alt)[..., None]
        k = np.where(degenerate[..., None], alt, cross / np.where(degenerate, 1.0, ncross)[..., None])
    else:
        k = cross / ncross[..., None]
    w = np.cross(k, u_o)  # in-plane, perpendicular to u_o, towards i
    T = c + r * (ratio_o[..., None] * u_o + np.sin(beta_o)[..., None] * w)
    l_o = no * np.sin(beta_o)  # = sqrt(|o|^2 - r^2)
    l_i = ni * np.sin(beta_i)
    n_wrap = (O - T) / np.where(l_o > 0.0, l_o, 1.0)[..., None]
    L_wrap = l_o + l_i + r * np.maximum(arc, 0.0)
    length = np.where(wrapped, L_wrap, L_straight)
    direction = np.where(wrapped[..., None], n_wrap, n_straight)
    point = np.where(wrapped[..., None], T, I)
    moment = np.cross(point, direction)
    return MusclePaths(length=length, wrapped=wrapped, direction=direction, point=point, moment=moment,
                       arc=np.where(wrapped, arc, 0.0))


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
