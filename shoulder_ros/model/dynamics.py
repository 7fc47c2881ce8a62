"""Inverse dynamics of the arm about the fixed joint centre, and the joint contact force.

The arm is one rigid body (mass m, centre of mass r_c, inertia I_O about the joint centre O,
all in the humerus frame; a mass held in the hand is a point mass at the hand's centre of
mass). With omega and alpha its angular velocity and acceleration (humerus frame), gravity g
and an external force F_e applied at point p_e plus an external moment M_e (a rehabilitation
robot's cuff), Euler's equation about the fixed point O gives the moment the muscles supply:

    D = I_O alpha + omega x (I_O omega) - r_c x (m g) - (p_e x F_e + M_e)

and Newton's equation gives the force of the humerus on the glenoid (the reaction's opposite):

    F_contact = sum_j F_j n_j + m g + F_e - m a_c,   a_c = alpha x r_c + omega x (omega x r_c).

The moment balance in three components is equivalent to the paper's Lagrange form (Eq. 5)
wherever its partial-velocity matrix is invertible, and has no singularity at 0 or 180 degrees
of elevation. Functions are vectorised over leading dimensions.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["MassProperties", "mass_properties", "required_moment", "contact_force"]


@dataclass(frozen=True)
class MassProperties:
    """Mass properties, possibly per sample: mass (...), com (..., 3), inertia (..., 3, 3)."""

    mass: np.ndarray  # kg
    com: np.ndarray  # m, humerus frame
    inertia: np.ndarray  # kg m^2 about the joint centre, humerus frame


def mass_properties(arm, hand_load_kg=0.0) -> MassProperties:
    """Arm plus a point mass ``hand_load_kg`` (scalar or per sample) at the hand's centre of mass."""
    m_l = np.asarray(hand_load_kg, dtype=float)
    p = np.asarray(arm.hand_point, dtype=float)
    m = arm.mass + m_l
    com = (arm.mass * arm.com + m_l[..., None] * p) / m[..., None]
    inertia = arm.inertia + m_l[..., None, None] * (np.dot(p, p) * np.eye(3) - np.outer(p, p))
    return MassProperties(m, com, inertia)


def required_moment(mp: MassProperties, omega, alpha, gravity_h, ext_force_h=None, ext_moment_h=None,
                    ext_point_h=None):
    """Moment the muscles must supply about the joint centre [N m], humerus frame, shape (..., 3)."""
    omega = np.asarray(omega, dtype=float)
    alpha = np.asarray(alpha, dtype=float)
    Iw = np.einsum("...ij,...j->...i", mp.inertia, omega)
    Ia = np.einsum("...ij,...j->...i", mp.inertia, alpha)
    D = Ia + np.cross(omega, Iw) - np.cross(mp.com, np.asarray(mp.mass)[..., None] * np.asarray(gravity_h))
    if ext_force_h is not None:
        D = D - np.cross(np.asarray(ext_point_h, dtype=float), np.asarray(ext_force_h, dtype=float))
    if ext_moment_h is not None:
        D = D - np.asarray(ext_moment_h, dtype=float)
    return D


def contact_force(mp: MassProperties, muscle_force_h, omega, alpha, gravity_h, ext_force_h=None):
    """Force of the humerus on the glenoid [N], humerus frame, shape (..., 3).

    ``muscle_force_h`` is the resultant sum_j F_j n_j of the muscle forces on the humerus.
    """
    omega = np.asarray(omega, dtype=float)
    a_c = np.cross(alpha, mp.com) + np.cross(omega, np.cross(omega, mp.com))
    f = np.asarray(muscle_force_h, dtype=float) + np.asarray(mp.mass)[..., None] * (np.asarray(gravity_h) - a_c)
    if ext_force_h is not None:
        f = f + np.asarray(ext_force_h, dtype=float)
    return f
