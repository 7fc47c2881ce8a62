"""Rate estimation on rotations: accuracy, gimbal safety, irregular stamps, restarts, zero phase."""

import math

import numpy as np
import pytest

from shoulder_ros.model import RotationDifferentiator, ShoulderModel, zero_phase_rates
from shoulder_ros.model.differentiation import tracker_gains
from shoulder_ros.model.rotations import exp_map, matrix_from_yxy, yxy_from_matrix

AXIS = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])


def constant_acceleration_motion(t, w0=0.4, a0=0.9):
    """Rotation about a fixed axis (thorax frame) with constant angular acceleration."""
    angle = w0 * t + 0.5 * a0 * t * t
    R0 = matrix_from_yxy([0.2, 0.9, -0.3])
    R = exp_map(angle[:, None] * AXIS) @ R0
    return R, (w0 + a0 * t)[:, None] * AXIS, np.broadcast_to(a0 * AXIS, (len(t), 3))


def run(dif, t, R, omega=None):
    out = [dif.update(t[k], R[k], None if omega is None else omega[k]) for k in range(len(t))]
    return np.array([o[0] for o in out]), np.array([o[1] for o in out])


def test_closed_loop_poles_are_where_the_cutoff_puts_them():
    for fc, dt in ((10.0, 0.01), (5.0, 0.001), (30.0, 0.004)):
        g1, g2, g3 = tracker_gains(fc, dt)
        F = np.array([[1, dt, dt * dt / 2], [0, 1, dt], [0, 0, 1]])
        K = np.array([g1, g2 / dt, 2 * g3 / dt**2])
        eig = np.linalg.eigvals((np.eye(3) - np.outer(K, [1, 0, 0])) @ F)
        np.testing.assert_allclose(np.abs(eig), math.exp(-2 * math.pi * fc * dt), rtol=1e-3)


def test_tracks_constant_angular_acceleration_without_lag():
    t = np.arange(0.0, 2.0, 0.004)
    R, w, a = constant_acceleration_motion(t)
    dif = RotationDifferentiator(cutoff_hz=10.0)
    w_est, a_est = run(dif, t, R)
    late = t > 0.5
    assert dif.settled
    np.testing.assert_allclose(w_est[late], w[late], atol=2e-3)
    np.testing.assert_allclose(a_est[late], a[late], atol=2e-2)


def test_irregular_stamps():
    rng = np.random.default_rng(3)
    t = np.cumsum(rng.uniform(0.002, 0.008, 600))
    R, w, a = constant_acceleration_motion(t)
    w_est, a_est = run(RotationDifferentiator(cutoff_hz=10.0), t, R)
    late = t > t[0] + 0.6
    np.testing.assert_allclose(w_est[late], w[late], atol=3e-3)
    np.testing.assert_allclose(a_est[late], a[late], atol=5e-2)


def test_rates_smooth_through_the_euler_singularity():
    # The arm swings through the hanging pose (elevation 0): phi and psi jump by up to 180 deg,
    # the rotation and the estimated rates stay smooth and right.
    t = np.arange(0.0, 3.0, 0.005)
    angle = 0.6 * np.sin(1.5 * t)  # about the thorax X axis through the hanging pose
    R = exp_map(angle[:, None] * np.array([1.0, 0.0, 0.0]))
    q = yxy_from_matrix(R)
    assert np.abs(np.diff(q[:, 0])).max() > 2.0  # the angles jump
    R_back = matrix_from_yxy(q)
    np.testing.assert_allclose(R_back, R, atol=1e-12)
    w_true = (0.6 * 1.5 * np.cos(1.5 * t))[:, None] * np.array([1.0, 0.0, 0.0])
    w_est, a_est = run(RotationDifferentiator(cutoff_hz=15.0), t, R_back)
    late = t > 0.5
    assert np.abs(w_est[late] - w_true[late]).max() < 0.02
    assert np.all(np.isfinite(a_est)) and np.abs(np.diff(a_est[late], axis=0)).max() < 0.1


def test_restart_after_a_gap_and_refusal_of_non_increasing_time():
    dif = RotationDifferentiator(cutoff_hz=10.0, max_gap=0.1)
    R = np.eye(3)
    dif.update(0.0, R)
    dif.update(0.01, exp_map([0.01, 0, 0]))
    assert dif.samples == 2
    w, a = dif.update(1.0, exp_map([0.5, 0, 0]))
    assert dif.restarts == 1 and dif.samples == 1
    np.testing.assert_array_equal(w, 0.0)
    with pytest.raises(ValueError, match="time must increase"):
        dif.update(1.0, R)
    with pytest.raises(ValueError, match="cutoff_hz"):
        RotationDifferentiator(cutoff_hz=-1.0)


def test_measured_velocity_is_used_as_is_and_acceleration_converges():
    t = np.arange(0.0, 1.5, 0.002)
    R, w, a = constant_acceleration_motion(t)
    w_est, a_est = run(RotationDifferentiator(cutoff_hz=10.0), t, R, omega=w)
    np.testing.assert_array_equal(w_est, w)
    late = t > 0.4
    np.testing.assert_allclose(a_est[late], a[late], atol=1e-3)


def test_zero_phase_rates_have_no_delay_on_a_sinusoid():
    t = np.arange(0.0, 6.0, 0.01)
    angle = 0.8 * np.sin(2 * math.pi * 1.0 * t)
    R = exp_map(angle[:, None] * AXIS)
    w_true = (0.8 * 2 * math.pi * np.cos(2 * math.pi * t))[:, None] * AXIS
    a_true = (-0.8 * (2 * math.pi) ** 2 * np.sin(2 * math.pi * t))[:, None] * AXIS
    w, a = zero_phase_rates(t, R, cutoff_hz=8.0)
    mid = (t > 1) & (t < 5)
    assert np.abs(w[mid] - w_true[mid]).max() < 0.02 * np.abs(w_true).max()
    assert np.abs(a[mid] - a_true[mid]).max() < 0.05 * np.abs(a_true).max()
    with pytest.raises(ValueError, match="uniform sampling"):
        zero_phase_rates(np.r_[t[:100], t[100:] + 0.5], np.concatenate([R[:100], R[100:]]))


def test_batch_zero_phase_option_and_causal_default_agree_on_slow_motion():
    model = ShoulderModel.from_config()
    t = np.arange(0.0, 10.0, 0.01)
    th = math.radians(150) / 2 * (1 - np.cos(math.pi * t / 10))
    q = np.column_stack([np.zeros_like(t), th, np.zeros_like(t)])
    causal = model.solve_batch(t, q)
    zp = model.solve_batch(t, q, zero_phase=True)
    # slow motion: inertial terms are small, both estimators give nearly the same forces
    mid = (t > 1) & (t < 9)
    np.testing.assert_allclose(causal.contact_force[mid], zp.contact_force[mid], atol=0.5)
    w_true = np.column_stack([-(math.radians(150) / 2 * math.pi / 10 * np.sin(math.pi * t / 10)), 0 * t, 0 * t])
    np.testing.assert_allclose(zp.omega[mid], w_true[mid], atol=1e-3)
