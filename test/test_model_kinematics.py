"""Kinematics against finite differences: rotations, angular velocity and acceleration, rhythm."""

import math

import numpy as np
import pytest

from shoulder_ros.model import ShoulderModel
from shoulder_ros.model.kinematics import ArmState, Rhythm
from shoulder_ros.model.rotations import (
    angular_acceleration_from_yxy,
    angular_velocity_from_yxy,
    exp_map,
    is_rotation,
    log_map,
    matrix_from_yxy,
    partial_velocities,
    rot_x,
    rot_y,
    skew,
    yxy_from_matrix,
)

RNG = np.random.default_rng(20261212)


def random_angles(n):
    return np.column_stack([RNG.uniform(-math.pi, math.pi, n), RNG.uniform(0.05, math.pi - 0.05, n),
                            RNG.uniform(-math.pi, math.pi, n)])


def body_rate_fd(q, qdot, h=1e-6):
    """Body-frame angular velocity from central differences of R(q(t)), t = 0 +/- h."""
    Rm = matrix_from_yxy(q - h * qdot)
    Rp = matrix_from_yxy(q + h * qdot)
    R0 = matrix_from_yxy(q)
    # R(t+h) = R(t) exp([w] h): w = log(R(t-h)^T R(t+h)) / 2h, expressed in the body frame at t
    return log_map(np.swapaxes(Rm, -1, -2) @ Rp) / (2 * h), R0


def test_matrix_is_the_documented_product():
    q = random_angles(50)
    for qi in q:
        expected = rot_y(qi[0]) @ rot_x(-qi[1]) @ rot_y(qi[2])
        np.testing.assert_allclose(matrix_from_yxy(qi), expected, atol=1e-15)
    assert np.all(is_rotation(matrix_from_yxy(q), tol=1e-12))


def test_positive_elevation_raises_the_arm():
    # The humerus long axis points to +Y (towards the head); the elbow lies along -Y.
    elbow = matrix_from_yxy([0.0, math.radians(90), 0.0]) @ np.array([0.0, -1.0, 0.0])
    np.testing.assert_allclose(elbow, [0.0, 0.0, 1.0], atol=1e-15)  # coronal plane: lateral
    elbow = matrix_from_yxy([math.radians(90), math.radians(90), 0.0]) @ np.array([0.0, -1.0, 0.0])
    np.testing.assert_allclose(elbow, [1.0, 0.0, 0.0], atol=1e-15)  # phi = 90 deg: forward flexion


def test_yxy_round_trip():
    q = random_angles(200)
    back = yxy_from_matrix(matrix_from_yxy(q))
    np.testing.assert_allclose(matrix_from_yxy(back), matrix_from_yxy(q), atol=1e-12)
    np.testing.assert_allclose(back, q, atol=1e-9)


def test_yxy_at_the_singularity_reports_the_whole_rotation_in_phi():
    for theta in (0.0, math.pi):
        R = matrix_from_yxy([0.4, theta, 0.3])
        q = yxy_from_matrix(R)
        assert q[2] == 0.0
        np.testing.assert_allclose(matrix_from_yxy(q), R, atol=1e-12)


def test_angular_velocity_matches_finite_differences_of_rotations():
    q = random_angles(300)
    qdot = RNG.normal(0.0, 2.0, q.shape)
    w = angular_velocity_from_yxy(q, qdot)
    w_fd, _ = body_rate_fd(q, qdot)
    np.testing.assert_allclose(w, w_fd, atol=1e-7)


def test_angular_velocity_finite_through_zero_and_180_deg_elevation():
    for theta in (0.0, 1e-12, math.pi):
        q = np.array([0.7, theta, -0.2])
        qdot = np.array([0.3, 1.1, -0.4])
        w = angular_velocity_from_yxy(q, qdot)
        w_fd, _ = body_rate_fd(q, qdot, h=1e-7)
        assert np.all(np.isfinite(w))
        np.testing.assert_allclose(w, w_fd, atol=1e-6)


def test_partial_velocities_are_the_rotation_derivatives():
    # R^T dR/dq_i = [e_i]x, by finite differences, for every coordinate.
    q = random_angles(100)
    E = partial_velocities(q)
    h = 1e-6
    for i in range(3):
        dq = np.zeros(3)
        dq[i] = h
        dR = (matrix_from_yxy(q + dq) - matrix_from_yxy(q - dq)) / (2 * h)
        K = np.swapaxes(matrix_from_yxy(q), -1, -2) @ dR
        np.testing.assert_allclose(K, skew(E[..., i]), atol=1e-8)


def test_partial_velocities_correct_the_printed_eq6():
    # The paper's printed sequence Ry(phi) Rx(+theta) Ry(psi): its e_phi is
    # (sin psi sin theta, cos theta, -cos psi sin theta); the printed (1,3) entry is wrong.
    q = random_angles(30)
    for phi, theta, psi in q:
        R = lambda f, t, p: rot_y(f) @ rot_x(t) @ rot_y(p)  # noqa: E731
        h = 1e-6
        K = R(phi, theta, psi).T @ (R(phi + h, theta, psi) - R(phi - h, theta, psi)) / (2 * h)
        e_phi = np.array([K[2, 1], K[0, 2], K[1, 0]])
        np.testing.assert_allclose(e_phi, [math.sin(psi) * math.sin(theta), math.cos(theta),
                                           -math.cos(psi) * math.sin(theta)], atol=1e-8)
        printed_13 = math.sin(psi) * math.sin(theta)
        if abs(math.cos(psi) * math.sin(theta) + printed_13) > 1e-3:
            assert abs(e_phi[2] - printed_13) > 1e-4


def test_partial_velocity_determinant_is_minus_sin_theta():
    q = random_angles(50)
    np.testing.assert_allclose(np.linalg.det(partial_velocities(q)), -np.sin(q[:, 1]), atol=1e-12)


def test_angular_acceleration_matches_finite_differences():
    q0 = random_angles(100)
    qd = RNG.normal(0.0, 1.5, q0.shape)
    qdd = RNG.normal(0.0, 3.0, q0.shape)
    h = 1e-5

    def w_at(t):
        q = q0 + qd * t + 0.5 * qdd * t * t
        return angular_velocity_from_yxy(q, qd + qdd * t)

    alpha = angular_acceleration_from_yxy(q0, qd, qdd)
    np.testing.assert_allclose(alpha, (w_at(h) - w_at(-h)) / (2 * h), atol=1e-6)


def test_exp_and_log_are_inverse_including_near_zero_and_pi():
    w = RNG.normal(size=(200, 3))
    w = w / np.linalg.norm(w, axis=1)[:, None] * RNG.uniform(0, math.pi - 1e-6, (200, 1))
    w = np.vstack([w, [[1e-14, 0, 0], [0, 0, 0], [0, math.pi - 1e-9, 0]]])
    R = exp_map(w)
    assert np.all(is_rotation(R, tol=1e-12))
    np.testing.assert_allclose(log_map(R), w, atol=1e-7)
    np.testing.assert_allclose(exp_map(log_map(R)), R, atol=1e-12)


def test_rhythm_two_to_one_above_onset():
    rh = Rhythm(2.0, math.radians(30))
    assert rh.scapular_rotation(math.radians(20)) == 0.0
    np.testing.assert_allclose(rh.scapular_rotation(math.radians(120)), math.radians(30))
    # the scapula turns upward: its lateral axis (Z) gains a superior component
    R = rh.R_thorax_scapula(np.eye(3), math.radians(120))
    assert R[1, 2] > 0.4


def test_glenohumeral_elevation_follows_the_rhythm():
    rhythm = Rhythm(2.0, math.radians(30))
    # scapula at rest aligned with the thorax: elevation in the coronal plane is in the scapular plane
    for elev_deg in (10.0, 40.0, 90.0, 150.0):
        q = np.array([0.0, math.radians(elev_deg), 0.0])
        st = ArmState.from_humerothoracic(q, np.zeros(3), np.zeros(3), np.eye(3), rhythm)
        expected_gh = math.radians(min(elev_deg, 30 + (elev_deg - 30) * 2 / 3))
        assert yxy_from_matrix(st.R_scapula_humerus)[1] == pytest.approx(expected_gh, abs=1e-12)
    # with the anatomy's rest orientation, below the onset R_sh = R_rest^T R_th
    model = ShoulderModel.from_config()
    q = np.array([0.3, math.radians(20), -0.4])
    st = ArmState.from_humerothoracic(q, np.zeros(3), np.zeros(3), model.anatomy.R_thorax_scapula_rest, rhythm)
    np.testing.assert_allclose(st.R_scapula_humerus, model.anatomy.R_thorax_scapula_rest.T @ matrix_from_yxy(q),
                               atol=1e-14)


def test_arm_state_from_rotation_equals_from_angles():
    model = ShoulderModel.from_config()
    q = random_angles(20)
    qd = RNG.normal(size=q.shape)
    qdd = RNG.normal(size=q.shape)
    a = ArmState.from_humerothoracic(q, qd, qdd, model.anatomy.R_thorax_scapula_rest, model.rhythm)
    R = matrix_from_yxy(q)
    w_t = np.einsum("nij,nj->ni", R, a.omega)
    al_t = np.einsum("nij,nj->ni", R, a.alpha)
    b = model.state_from_rotation(R, w_t, al_t)
    np.testing.assert_allclose(b.omega, a.omega, atol=1e-12)
    np.testing.assert_allclose(b.alpha, a.alpha, atol=1e-12)
    np.testing.assert_allclose(b.R_thorax_scapula, a.R_thorax_scapula, atol=1e-12)
