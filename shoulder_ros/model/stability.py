"""Stability measures in the glenoid frame: loci, balance angles, margin, instability state.

Glenoid frame: origin at the joint centre, X anterior, Y superior, Z along the glenoid's outward
normal (towards the humeral head). A compressive force on the glenoid points into the fossa,
i.e. has a negative Z component.

* Locus: the glenoid fossa is a sphere of the glenoid radius centred at the joint centre; the
  locus of a force is where the line through the joint centre along the force meets that
  sphere, reported as its anterior (X) and superior (Y) coordinates [m]. A force that is zero or
  points away from the fossa has no locus: ``valid`` is False and the coordinates are 0.
* Angles: the anterior-posterior angle of a force is its angle from the glenoid centre line
  (-Z) projected on the X-Z plane, positive anterior: atan2(F_x, -F_z); the superior-inferior
  angle likewise atan2(F_y, -F_z). The paper's Fig. 9 plots 90 deg minus the former.
* Stability region: the cone of directions bounded per direction by the balance stability
  angles (anterior, posterior, superior, inferior) and interpolated as an ellipse between
  them in the tangent plane of the centre line: a force is inside when it is compressive and
  (tan(ap) / tan(limit_ap))^2 + (tan(si) / tan(limit_si))^2 <= 1, each limit chosen by the
  sign (tan(ap) = F_x / -F_z). This is an elliptic cone in each quadrant, as in the direction
  constraints of the Delft shoulder model; its polygonal inscribed approximation
  (:func:`region_polygon`) is what the constrained load-sharing modes enforce.
* Anterior stability margin: anterior balance stability angle minus the anterior angle.
* Anterior-instability state with hysteresis (:class:`StabilityMonitor`). Which samples it
  judges and with which margin is a pure function of the model settings and a result
  (:func:`monitored`); a stream builds its own monitor from the settings
  (:meth:`StabilityMonitor.from_settings`) and owns it.
"""

from __future__ import annotations

import enum
import math

import numpy as np

from .vec3 import ARRAY

__all__ = ["StabilityState", "locus", "force_angles", "inside_region", "StabilityMonitor",
           "rim_directions", "region_polygon", "RIM_TOLERANCE", "monitored", "monitored_margin", "monitor_limits"]

#: A force whose magnitude is below this [N] has no direction (no locus, no angles).
MIN_FORCE = 1e-9
#: A force on the rim of the stability region to within this much of the region's ellipse
#: (``t^2 - 1``, dimensionless) counts as inside. The constrained load sharing puts the contact
#: force exactly on the rim when it has to (a vertex of the inscribed polygon lies on the
#: ellipse); there the strict test would be decided by the last bits of the force, and two
#: evaluations equal to rounding (live, and in chunks offline) could disagree. 1e-9 is about
#: 1e6 times the rounding of ``t^2`` (1e-16 relative per operation) and corresponds to a
#: direction 5e-10 of the stability angle outside the rim: nothing a measurement can resolve.
RIM_TOLERANCE = 1e-9


class StabilityState(enum.IntEnum):
    """Anterior-instability state (values shared with the StabilityEstimate message)."""

    UNKNOWN = 0
    STABLE = 1
    UNSTABLE = 2


def locus(f, radius, m=ARRAY):
    """(valid, anterior, superior, magnitude) of the line through the joint centre along force ``f``.

    ``f`` in the component form of :mod:`.vec3` (floats with ``m = FLOAT``, arrays with
    ``ARRAY``). The coordinates are 0 where the force has no locus (``valid`` False).
    """
    mag = m.sqrt(f[0] * f[0] + f[1] * f[1] + f[2] * f[2])
    valid = (mag > MIN_FORCE) & (f[2] < 0.0)
    k = m.where(valid, radius / m.maximum(mag, MIN_FORCE), 0.0)
    return valid, f[0] * k, f[1] * k, mag


def force_angles(f, m=ARRAY):
    """(anterior, superior) angles [rad] of force ``f`` (component form) from the centre line -Z."""
    return m.atan2(f[0], -f[2]), m.atan2(f[1], -f[2])


def inside_region(f, bsa: dict, m=ARRAY):
    """True where force ``f`` (component form) points into the fossa inside the stability region
    (its rim included, to :data:`RIM_TOLERANCE`)."""
    depth = m.maximum(-f[2], MIN_FORCE)
    t_ap = f[0] / (depth * m.where(f[0] >= 0.0, math.tan(bsa["anterior"]), math.tan(bsa["posterior"])))
    t_si = f[1] / (depth * m.where(f[1] >= 0.0, math.tan(bsa["superior"]), math.tan(bsa["inferior"])))
    return (t_ap * t_ap + t_si * t_si <= 1.0 + RIM_TOLERANCE) & (f[2] < 0.0)


def rim_directions(bsa: dict, n: int) -> np.ndarray:
    """Unit directions (n, 3) on the rim of the stability region, glenoid frame.

    Direction k lies at azimuth 2 pi k / n around the centre line -Z (0 = anterior, pi/2 =
    superior) on the ellipse x = tan(b_ap) cos, y = tan(b_si) sin of the plane z = -1, with the
    balance stability angles b of that quadrant.
    """
    chi = 2.0 * np.pi * np.arange(n) / n
    c, s = np.cos(chi), np.sin(chi)
    ta = np.tan(np.where(c >= 0.0, bsa["anterior"], bsa["posterior"]))
    ts = np.tan(np.where(s >= 0.0, bsa["superior"], bsa["inferior"]))
    u = np.column_stack([ta * c, ts * s, -np.ones(n)])
    return u / np.linalg.norm(u, axis=1)[:, None]


def region_polygon(bsa: dict, sides: int) -> np.ndarray:
    """Face normals G (sides, 3) of the polygonal cone inscribed in the stability region.

    A force f (glenoid frame) points inside the polygon exactly when G f >= 0 row by row; the
    vertices of the polygon are :func:`rim_directions`, so the polygon lies inside the region.
    """
    u = rim_directions(bsa, sides)
    G = np.cross(u, np.roll(u, -1, axis=0))
    G /= np.linalg.norm(G, axis=1)[:, None]
    G *= np.sign(G @ np.array([0.0, 0.0, -1.0]))[:, None]  # the centre line is inside
    return G


def monitored_margin(settings, res):
    """The quantity the instability monitor judges, per sample of ``res``.

    ``settings``: the model's :class:`~.config.Settings`; ``res``: a :class:`~.core.Result` (one
    sample or a batch). With the ``capacity`` measure: minus the anterior stability capacity
    used (the monitor of :meth:`StabilityMonitor.from_settings` then raises UNSTABLE above
    ``capacity_threshold``). With the ``margin`` measure: the anterior stability margin [rad],
    except in the constrained mode: there the force is kept inside the region whenever bounded
    muscle forces allow it, so it sits on the rim (margin 0 up to rounding) and the alarm is
    that they cannot: +inf when the region is reachable, -inf when not.
    """
    if settings.stability_measure == "capacity":
        return -np.asarray(res.anterior_capacity, dtype=float)
    if settings.load_sharing_mode == "constrained":
        return np.where(np.asarray(res.stability_feasible, dtype=bool), np.inf, -np.inf)
    return res.anterior_margin


def monitored(settings, res):
    """(judged, margin) per sample of ``res``: which samples the instability monitor judges, and
    with which margin (:func:`monitored_margin`). A pure function of the settings and the result.

    A sample is judged when its estimate is valid. With the ``capacity`` measure a sample whose
    capacity used exceeds the threshold counts as judged even when its estimate is not valid
    (the balance itself out of reach): the muscles then cannot hold the joint, which is the risk
    the state reports.
    """
    valid = np.asarray(res.valid, dtype=bool)
    if settings.stability_measure == "capacity":
        valid = valid | (np.asarray(res.anterior_capacity, dtype=float) > settings.capacity_threshold)
    return valid, monitored_margin(settings, res)


def monitor_limits(settings, threshold=None, hysteresis=None):
    """(threshold, hysteresis) of the monitor in the units of :func:`monitored_margin`.

    ``threshold`` and ``hysteresis`` are in the measure's units (capacity fraction, or rad for
    the margin); None: the settings'.
    """
    if settings.stability_measure == "capacity":
        t = settings.capacity_threshold if threshold is None else threshold
        h = settings.capacity_hysteresis if hysteresis is None else hysteresis
        return -float(t), float(h)
    t = settings.threshold if threshold is None else threshold
    h = settings.hysteresis if hysteresis is None else hysteresis
    return float(t), float(h)


class StabilityMonitor:
    """Anterior-instability state of a stream, with hysteresis.

    The state becomes UNSTABLE when the anterior margin drops below ``threshold`` [rad] and
    returns to STABLE only once the margin exceeds ``threshold + hysteresis``. A sample without
    a valid estimate gives UNKNOWN; the next valid sample is judged against the threshold alone.
    """

    def __init__(self, threshold: float, hysteresis: float):
        if not math.isfinite(threshold):
            raise ValueError(f"threshold must be finite, got {threshold!r}")
        if not (math.isfinite(hysteresis) and hysteresis >= 0.0):
            raise ValueError(f"hysteresis must be finite and >= 0, got {hysteresis!r}")
        self.threshold = float(threshold)
        self.hysteresis = float(hysteresis)
        self.state = StabilityState.UNKNOWN

    @classmethod
    def from_settings(cls, settings) -> "StabilityMonitor":
        """A new monitor (state UNKNOWN) with the limits of the model settings (:func:`monitor_limits`)."""
        return cls(*monitor_limits(settings))

    def reset(self):
        self.state = StabilityState.UNKNOWN

    def update(self, valid: bool, margin: float) -> StabilityState:
        if not valid:
            self.state = StabilityState.UNKNOWN
        elif self.state == StabilityState.UNSTABLE:
            if margin > self.threshold + self.hysteresis:  # margin may be +/-inf (see monitored_margin)
                self.state = StabilityState.STABLE
        elif margin < self.threshold:
            self.state = StabilityState.UNSTABLE
        else:
            self.state = StabilityState.STABLE
        return self.state
