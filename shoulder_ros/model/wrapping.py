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

from .compiled import wrap_paths

__all__ = ["MusclePaths", "muscle_paths", "wraps_paper_test"]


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
    if O.shape[-1:] != (3,) or O.ndim < 2:
        raise ValueError(f"origins must be (..., M, 3), got shape {O.shape}")
    I = np.broadcast_to(np.asarray(insertion_h, dtype=float), O.shape)
    lead = O.shape[:-1]
    c = np.ascontiguousarray(np.asarray(centre, dtype=float).reshape(3))
    length, wrapped, d, p, m, arc = wrap_paths(np.ascontiguousarray(O.reshape(-1, lead[-1], 3)),
                                               np.ascontiguousarray(I.reshape(-1, lead[-1], 3)), c, float(radius))
    return MusclePaths(length=length.reshape(lead), wrapped=wrapped.reshape(lead), direction=d.reshape(O.shape),
                       point=p.reshape(O.shape), moment=m.reshape(O.shape), arc=arc.reshape(lead))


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
