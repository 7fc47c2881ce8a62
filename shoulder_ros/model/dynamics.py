"""Inverse dynamics of the arm about the fixed joint centre, and the joint contact force.

The arm is one rigid body (mass m, centre of mass r_c, inertia I_O about the joint centre O,
all in the humerus frame; a mass held in the hand is a point mass at the hand's centre of
mass). With omega and alpha its angular velocity and acceleration (humerus frame), gravity g
and an external force F_e applied at point p_e plus an external moment M_e (a rehabilitation
robot's cuff), Euler's equation about the fixed point O gives the moment the muscles supply:

    D = I_O alpha + omega x (I_O omega) - r_c x (m g) - (p_e x F_e + M_e)

and Newton's equation gives the force of the humerus on the glenoid (the reaction's opposite):

    F_contact = sum_j F_j n_j + f0,   f0 = m (g - a_c) + F_e,   a_c = alpha x r_c + omega x (omega x r_c).

The moment balance in three components is equivalent to the paper's Lagrange form (Eq. 5)
wherever its partial-velocity matrix is invertible, and has no singularity at 0 or 180 degrees
of elevation. Vectors are in the component form of :mod:`.vec3` (tuples of floats for one
sample, of arrays for many), so the same functions serve both paths.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .vec3 import add, cross, mv, rows, scale, sub

__all__ = ["MassProperties", "mass_properties", "required_moment", "force_offset"]


@dataclass(frozen=True)
class MassProperties:
    """Mass [kg], centre of mass [m] and inertia about the joint centre [kg m^2], humerus frame.

    ``com`` is a 3-tuple and ``inertia`` three rows, in component form.
    """

    mass: object
    com: tuple
    inertia: tuple


def mass_properties(arm, hand_load_kg=0.0) -> MassProperties:
    """The arm plus a point mass ``hand_load_kg`` (a float, or an (N, 1) array) at the hand's centre of mass."""
    m_a = float(arm.mass)
    p = np.asarray(arm.hand_point, dtype=float)
    hand = tuple(p.tolist())
    hl = hand_load_kg
    mass = m_a + hl
    com = scale(add(scale(tuple(np.asarray(arm.com, float).tolist()), m_a), scale(hand, hl)), 1.0 / mass)
    I_a = rows(arm.inertia, False)
    P = rows(np.dot(p, p) * np.eye(3) - np.outer(p, p), False)  # point-mass inertia per kg
    inertia = tuple(tuple(I_a[i][j] + hl * P[i][j] for j in range(3)) for i in range(3))
    return MassProperties(mass, com, inertia)


def required_moment(mp: MassProperties, w, al, g, F_e=None, M_e=None, p_e=None):
    """Moment D the muscles must supply about the joint centre [N m] (component form)."""
    I = mp.inertia
    D = sub(add(mv(I, al), cross(w, mv(I, w))), cross(mp.com, scale(g, mp.mass)))
    if F_e is not None:
        D = sub(D, cross(p_e, F_e))
    if M_e is not None:
        D = sub(D, M_e)
    return D


def force_offset(mp: MassProperties, w, al, g, F_e=None):
    """f0 = m (g - a_c) + F_e: the contact force not carried by the muscles [N] (component form).

    The force of the humerus on the glenoid is ``sum_j F_j n_j + f0``.
    """
    com = mp.com
    f0 = scale(sub(g, add(cross(al, com), cross(w, cross(w, com)))), mp.mass)
    return f0 if F_e is None else add(f0, F_e)
