"""Angular velocity and acceleration of the arm from its orientation, on rotations.

Rates are estimated from the rotation matrices, never by differentiating Euler angles: the
angles jump near 0 and 180 degrees of elevation (where plane of elevation and axial rotation
turn about the same axis) and across +/-180 degrees, while the rotation stays smooth.

Causal (live and default offline) estimator: :class:`RotationDifferentiator`, a critically
damped constant-acceleration tracker on SO(3) (an alpha-beta-gamma filter whose three
closed-loop poles all sit at z = exp(-2 pi f_c dt)). It predicts the orientation with the
current rate estimates, measures the innovation as the rotation vector between the measured
and the predicted orientation (thorax frame) and corrects orientation, angular velocity and
angular acceleration with gains recomputed for each time step, so irregular stamps are handled.

Delay: the tracker follows motion whose angular velocity varies linearly in time (constant
angular acceleration) without any lag; for other motion the estimate lags or leads by an
amount set by ``cutoff_hz`` (measured and tabulated in ``docs/model.md``). The
pose used by the model is the measured one (no delay); only the rates are filtered. After a
(re)start the estimates settle within about 3 / (2 pi f_c) seconds (48 ms at 10 Hz).

When the input carries the joint-angle velocities (JointState.velocity), the angular velocity
is computed exactly from them (:func:`.rotations.angular_velocity_from_yxy`) and only the
angular acceleration is estimated, by a critically damped alpha-beta tracker on the angular
velocity (two poles at exp(-2 pi f_c dt)).

Offline, :func:`zero_phase_rates` gives zero-delay rates for research: central differences on
rotations and a zero-phase (forward-backward) Butterworth low-pass at ``cutoff_hz``.
"""

from __future__ import annotations

import math

import numpy as np

from numba import njit

from .rotations import exp_rows, log_map, log_rows
from .vec3 import mm, mmt, rows

__all__ = ["RotationDifferentiator", "zero_phase_rates", "tracker_gains"]


@njit(cache=True, nogil=True)
def tracker_gains(cutoff_hz: float, dt: float):
    """Gains (g_pos, g_vel, g_acc) of the critically damped alpha-beta-gamma tracker."""
    th = math.exp(-2.0 * math.pi * cutoff_hz * dt)
    return 1.0 - th**3, 1.5 * (1.0 - th) ** 2 * (1.0 + th), 0.5 * (1.0 - th) ** 3


#: the matrix products of :mod:`.vec3`, compiled for the tracker's step (the same functions)
_mm = njit(cache=True, nogil=True)(mm)
_mmt = njit(cache=True, nogil=True)(mmt)


@njit(cache=True, nogil=True)
def _track(R, R_prev, w, a, dt, cutoff_hz):
    """One step of the tracker (compiled): predict the orientation with the rates, measure the
    innovation e = log(R R_pred^T) (thorax frame), correct. Returns (orientation, omega, alpha)."""
    g1, g2, g3 = tracker_gains(cutoff_hz, dt)
    hdt2 = 0.5 * dt * dt
    R_pred = _mm(exp_rows((w[0] * dt + a[0] * hdt2, w[1] * dt + a[1] * hdt2, w[2] * dt + a[2] * hdt2)), R_prev)
    e = log_rows(_mmt(R, R_pred))  # innovation, thorax frame
    R_new = _mm(exp_rows((e[0] * g1, e[1] * g1, e[2] * g1)), R_pred)
    kv, ka = g2 / dt, 2.0 * g3 / (dt * dt)
    w_new = (w[0] + a[0] * dt + kv * e[0], w[1] + a[1] * dt + kv * e[1], w[2] + a[2] * dt + kv * e[2])
    return R_new, w_new, (a[0] + ka * e[0], a[1] + ka * e[1], a[2] + ka * e[2])


class RotationDifferentiator:
    """Causal estimate of angular velocity and acceleration (thorax frame) from orientations.

    Parameters
    ----------
    cutoff_hz : tracker bandwidth f_c [Hz], > 0.
    max_gap : a time step larger than this [s] restarts the estimator (rates reset to zero,
        or to the measured angular velocity when one is given).
    """

    def __init__(self, cutoff_hz: float = 10.0, max_gap: float = 0.25):
        if not (math.isfinite(cutoff_hz) and cutoff_hz > 0.0):
            raise ValueError(f"cutoff_hz must be a positive number, got {cutoff_hz!r}")
        if not (math.isfinite(max_gap) and max_gap > 0.0):
            raise ValueError(f"max_gap must be a positive number of seconds, got {max_gap!r}")
        self.cutoff_hz = float(cutoff_hz)
        self.max_gap = float(max_gap)
        self.reset()

    @classmethod
    def from_settings(cls, settings) -> "RotationDifferentiator":
        """A new estimator with the model settings' ``cutoff_hz`` and ``max_gap_s``."""
        return cls(settings.cutoff_hz, settings.max_gap_s)

    def reset(self):
        self._t = None
        self._R = None
        self._w = (0.0, 0.0, 0.0)
        self._a = (0.0, 0.0, 0.0)
        self._elapsed = 0.0
        self.samples = 0  # since the last (re)start
        self.restarts = 0

    def restart(self):
        """Forget the estimates (the next sample starts afresh); counters are kept."""
        self._t = None

    @property
    def settled(self) -> bool:
        """True once the estimates have had about three time constants since the last start."""
        return self._t is not None and self._elapsed >= 3.0 / (2.0 * math.pi * self.cutoff_hz)

    def update(self, t: float, R, omega_measured=None):
        """Feed one sample; returns (omega, alpha), thorax frame [rad/s, rad/s^2], as arrays.

        ``R`` is R_thorax_humerus, a (3, 3) array or its rows. ``t`` must increase strictly; a
        non-increasing ``t`` raises ValueError (callers reject such samples before calling).
        ``omega_measured`` (thorax frame) is used as is when given.
        """
        w, a = self.update_rows(t, rows(R, False) if isinstance(R, np.ndarray) else R, omega_measured)
        return np.array(w), np.array(a)

    def update_rows(self, t: float, R, omega_measured=None):
        """:meth:`update` with ``R`` as rows of floats; returns two 3-tuples of floats."""
        if type(R) is not tuple:  # rows as lists (the compiled step takes tuples)
            R = tuple(tuple(float(x) for x in r) for r in R)
        if self._t is not None:
            dt = t - self._t
            if not dt > 0.0:
                raise ValueError(f"time must increase: got t = {t!r} after {self._t!r}")
            if dt > self.max_gap:
                self.restarts += 1
                self._t = None
        if self._t is None:
            self._t, self._R, self._elapsed = t, R, 0.0
            self._w = (0.0, 0.0, 0.0) if omega_measured is None else tuple(float(x) for x in omega_measured)
            self._a = (0.0, 0.0, 0.0)
            self.samples = 1
            return self._w, self._a
        dt = t - self._t
        w, a = self._w, self._a
        if omega_measured is None:
            self._R, self._w, self._a = _track(R, self._R, w, a, dt, self.cutoff_hz)
            out_w = self._w
        else:
            th = math.exp(-2.0 * math.pi * self.cutoff_hz * dt)
            wm = tuple(float(x) for x in omega_measured)
            kw, ka = 1.0 - th * th, (1.0 - th) ** 2 / dt
            e = tuple(wm[i] - (w[i] + a[i] * dt) for i in range(3))
            self._w = tuple(w[i] + a[i] * dt + kw * e[i] for i in range(3))
            self._a = tuple(a[i] + ka * e[i] for i in range(3))
            self._R = R
            out_w = wm
        self._t = t
        self._elapsed += dt
        self.samples += 1
        return out_w, self._a


def zero_phase_rates(t, R, cutoff_hz: float = 10.0, omega=None):
    """Zero-delay angular velocity and acceleration (thorax frame) for a whole recording.

    Central differences on rotations (one-sided at the ends), then a second-order Butterworth
    low-pass applied forwards and backwards (scipy.signal.filtfilt) at ``cutoff_hz``. Needs a
    near-uniform sampling (time steps within 10 % of their median) and at least 16 samples.
    ``omega`` (thorax frame), when given, replaces the differentiated angular velocity.
    """
    from scipy.signal import butter, filtfilt

    t = np.asarray(t, dtype=float)
    R = np.asarray(R, dtype=float)
    n = len(t)
    if n < 16:
        raise ValueError(f"zero-phase differentiation needs at least 16 samples, got {n}")
    dts = np.diff(t)
    h = float(np.median(dts))
    if not (h > 0 and np.all(np.abs(dts - h) <= 0.1 * h)):
        raise ValueError("zero-phase differentiation needs a uniform sampling (steps within 10 % of the median)")
    fs = 1.0 / h
    if not (0.0 < cutoff_hz < 0.5 * fs):
        raise ValueError(f"cutoff_hz must lie between 0 and half the sampling rate ({0.5 * fs:g} Hz), got {cutoff_hz!r}")
    b, a = butter(2, cutoff_hz / (0.5 * fs))
    if omega is None:
        w = np.empty((n, 3))
        w[1:-1] = log_map(R[2:] @ np.swapaxes(R[:-2], -1, -2)) / (t[2:] - t[:-2])[:, None]
        w[0] = log_map(R[1] @ R[0].T) / (t[1] - t[0])
        w[-1] = log_map(R[-1] @ R[-2].T) / (t[-1] - t[-2])
    else:
        w = np.asarray(omega, dtype=float)
    w = filtfilt(b, a, w, axis=0)
    alpha = np.gradient(w, t, axis=0)
    alpha = filtfilt(b, a, alpha, axis=0)
    return w, alpha
