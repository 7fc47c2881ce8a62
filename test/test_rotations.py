"""shoulder_ros.model.rotations against scipy.spatial.transform and finite differences.

Every rotation of the project is built in :mod:`shoulder_ros.model.rotations` (arrays and the
component form of the per-sample kernel); ``scipy.spatial.transform.Rotation`` is the
independent reference here and is kept out of the per-sample code. The last tests scan the
sources: no other module defines a rotation builder.
"""

import ast
import math
import re
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from shoulder_ros.model import rotations as rot
from shoulder_ros.model.vec3 import ARRAY, FLOAT, rows

ROOT = Path(__file__).resolve().parents[1]
RNG = np.random.default_rng(20261217)
N = 300


def _angles(n=N, theta_margin=0.05):
    return np.column_stack([RNG.uniform(-math.pi, math.pi, n), RNG.uniform(theta_margin, math.pi - theta_margin, n),
                            RNG.uniform(-math.pi, math.pi, n)])


def _wrap(a):
    return (np.asarray(a) + math.pi) % (2 * math.pi) - math.pi


def _stack_rows(R_rows, n):
    return np.stack([np.stack([np.broadcast_to(np.ravel(R_rows[i][j]), (n,)) for j in range(3)], -1)
                     for i in range(3)], -2)


# ---------------------------------------------------------------------------------------------
# Against scipy.spatial.transform.Rotation
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("axis", ["x", "y", "z"])
def test_elementary_rotations_match_scipy(axis):
    a = RNG.uniform(-2 * math.pi, 2 * math.pi, N)
    R = getattr(rot, f"rot_{axis}")(a)
    assert R.shape == (N, 3, 3)
    np.testing.assert_allclose(R, Rotation.from_euler(axis, a[:, None]).as_matrix(), atol=1e-15)
    np.testing.assert_allclose(getattr(rot, f"rot_{axis}")(0.4), Rotation.from_euler(axis, 0.4).as_matrix(),
                               atol=1e-15)


def test_yxy_matrix_is_scipy_intrinsic_YXY_with_the_elevation_about_minus_x():
    q = _angles()
    expected = Rotation.from_euler("YXY", np.column_stack([q[:, 0], -q[:, 1], q[:, 2]])).as_matrix()
    np.testing.assert_allclose(rot.matrix_from_yxy(q), expected, atol=1e-14)
    for k in range(0, N, 37):  # the float rows of the kernel
        np.testing.assert_allclose(np.array(rot.yxy_matrix_rows(*q[k])), expected[k], atol=1e-14)


def test_yxy_angles_match_scipy_decomposition():
    R = Rotation.random(N, random_state=1).as_matrix()
    # scipy: R = Ry(a) Rx(b) Ry(c), b in [0, pi]; Rx(b) = Ry(pi) Rx(-b) Ry(-pi), so phi = a + pi, psi = c - pi
    a, b, c = Rotation.from_matrix(R).as_euler("YXY").T
    q = rot.yxy_from_matrix(R)
    np.testing.assert_allclose(q[:, 1], b, atol=1e-9)
    np.testing.assert_allclose(_wrap(q[:, 0] - (a + math.pi)), 0.0, atol=1e-9)
    np.testing.assert_allclose(_wrap(q[:, 2] - (c - math.pi)), 0.0, atol=1e-9)
    assert np.all((q[:, 0] > -math.pi - 1e-12) & (q[:, 0] <= math.pi)) and np.all(q[:, 1] >= 0.0)
    # the component form, floats and arrays
    batch = np.column_stack(rot.yxy_rows(rows(R, True), ARRAY))
    np.testing.assert_allclose(batch, q, atol=1e-15)
    for k in range(0, N, 29):
        np.testing.assert_allclose(rot.yxy_rows(rows(R[k], False), FLOAT), q[k], atol=1e-15)


@pytest.mark.parametrize("theta", [0.0, 1e-12, math.pi, math.pi - 1e-12])
@pytest.mark.parametrize("phi, psi", [(0.4, 0.3), (-0.4, -0.3), (0.2, 0.9), (-2.5, 0.4)])
def test_yxy_at_the_poles_puts_the_whole_turn_in_phi(theta, phi, psi):
    R = rot.matrix_from_yxy([phi, theta, psi])
    for q in (rot.yxy_from_matrix(R), np.array(rot.yxy_rows(rows(R, False), FLOAT)),
              np.column_stack(rot.yxy_rows(rows(R[None], True), ARRAY))[0]):
        assert q[2] == 0.0
        np.testing.assert_allclose(rot.matrix_from_yxy(q), R, atol=1e-11)


def test_yxz_sequence_matches_scipy_intrinsic_YXZ():
    q = np.column_stack([RNG.uniform(-math.pi, math.pi, N), RNG.uniform(-1.5, 1.5, N), RNG.uniform(-math.pi, math.pi, N)])
    expected = Rotation.from_euler("YXZ", q).as_matrix()
    np.testing.assert_allclose(rot.matrix_from_yxz(q), expected, atol=1e-14)
    np.testing.assert_allclose(_stack_rows(rot.yxz_rows(q[:, 0], q[:, 1], q[:, 2], ARRAY), N), expected, atol=1e-14)
    for k in range(0, N, 31):
        np.testing.assert_allclose(np.array(rot.yxz_rows(*q[k], FLOAT)), expected[k], atol=1e-14)
    np.testing.assert_allclose(rot.yxz_angles(expected), q, atol=1e-9)
    np.testing.assert_allclose(rot.yxz_angles(expected), Rotation.from_matrix(expected).as_euler("YXZ"), atol=1e-9)


def test_rows_times_rot_x_is_the_matrix_product():
    R = Rotation.random(N, random_state=2).as_matrix()
    a = RNG.uniform(-math.pi, math.pi, N)
    expected = R @ Rotation.from_euler("x", a[:, None]).as_matrix()
    got = _stack_rows(rot.rows_times_rot_x(rows(R, True), a[:, None], ARRAY), N)
    np.testing.assert_allclose(got, expected, atol=1e-15)
    for k in range(0, N, 23):
        np.testing.assert_allclose(np.array(rot.rows_times_rot_x(rows(R[k], False), float(a[k]), FLOAT)),
                                   expected[k], atol=1e-15)


def _rotvecs():
    w = RNG.normal(size=(N, 3))
    w *= RNG.uniform(0.0, math.pi - 1e-3, (N, 1)) / np.linalg.norm(w, axis=1)[:, None]
    tiny = np.array([[1e-14, 0.0, 0.0], [0.0, 0.0, 0.0], [3e-5, -2e-5, 1e-5], [0.0, 2e-4, 0.0]])
    return np.vstack([w, tiny])


def test_exp_and_log_match_scipy_rotation_vectors():
    w = _rotvecs()
    expected = Rotation.from_rotvec(w).as_matrix()
    np.testing.assert_allclose(rot.exp_map(w), expected, atol=1e-15)
    np.testing.assert_allclose(rot.log_map(expected), w, atol=1e-12)
    for k in list(range(0, N, 19)) + list(range(N, len(w))):
        np.testing.assert_allclose(np.array(rot.exp_rows(tuple(w[k]))), expected[k], atol=1e-15)
        np.testing.assert_allclose(rot.log_rows(rows(expected[k], False)), w[k], atol=1e-12)


def test_log_near_a_half_turn_gives_angle_pi_and_the_same_rotation():
    axes = RNG.normal(size=(50, 3))
    axes /= np.linalg.norm(axes, axis=1)[:, None]
    R = Rotation.from_rotvec(axes * (math.pi - 1e-9)).as_matrix()
    w = rot.log_map(R)
    np.testing.assert_allclose(np.linalg.norm(w, axis=1), math.pi - 1e-9, atol=1e-7)
    np.testing.assert_allclose(Rotation.from_rotvec(w).as_matrix(), R, atol=1e-12)
    for k in range(0, 50, 7):
        wk = np.array(rot.log_rows(rows(R[k], False)))
        np.testing.assert_allclose(Rotation.from_rotvec(wk).as_matrix(), R[k], atol=1e-12)


def test_axis_rotation_matches_scipy():
    k = np.array([0.3, -0.5, 0.8])
    k /= np.linalg.norm(k)
    t = RNG.uniform(-math.pi, math.pi, N)
    expected = Rotation.from_rotvec(t[:, None] * k).as_matrix()
    np.testing.assert_allclose(rot.axis_rotation(k, t), expected, atol=1e-15)
    np.testing.assert_allclose(rot.axis_rotation(k, 0.7), Rotation.from_rotvec(0.7 * k).as_matrix(), atol=1e-15)
    K = rot.skew(k)
    for i in range(0, N, 17):
        np.testing.assert_allclose(rot.axis_rotation_from_skew(K, K @ K, float(t[i])), expected[i], atol=1e-15)


def test_quaternion_matches_scipy_xyzw():
    quat = Rotation.random(N, random_state=3).as_quat()  # x, y, z, w
    for k in range(N):
        np.testing.assert_allclose(rot.matrix_from_quaternion(*quat[k]), Rotation.from_quat(quat[k]).as_matrix(),
                                   atol=1e-15)


def test_skew_is_the_cross_product_and_is_rotation_tells_rotations_apart():
    a, b = RNG.normal(size=(N, 3)), RNG.normal(size=(N, 3))
    np.testing.assert_allclose(np.einsum("nij,nj->ni", rot.skew(a), b), np.cross(a, b), atol=1e-14)
    R = Rotation.random(N, random_state=4).as_matrix()
    assert np.all(rot.is_rotation(R, tol=1e-12))
    assert not np.any(rot.is_rotation(-R))  # determinant -1
    assert not np.any(rot.is_rotation(R * 1.01))
    assert rot.is_rotation(np.eye(2)) is False


@pytest.mark.parametrize("fn", [rot.matrix_from_yxy, rot.matrix_from_yxz])
def test_angle_arrays_of_the_wrong_shape_are_refused(fn):
    with pytest.raises(ValueError, match=r"angles must have shape \(\.\.\., 3\), got \(2,\)"):
        fn([0.1, 0.2])


# ---------------------------------------------------------------------------------------------
# Rates against finite differences (the rotation vector of scipy as the reference)
# ---------------------------------------------------------------------------------------------
def test_angular_velocity_matches_finite_differences_of_the_rotation():
    q, qd = _angles(), RNG.normal(size=(N, 3))
    h = 1e-6
    Rm = Rotation.from_matrix(rot.matrix_from_yxy(q - h * qd))
    Rp = Rotation.from_matrix(rot.matrix_from_yxy(q + h * qd))
    omega_fd = (Rm.inv() * Rp).as_rotvec() / (2 * h)  # distal frame
    np.testing.assert_allclose(rot.angular_velocity_from_yxy(q, qd), omega_fd, atol=1e-7)


def test_partial_velocity_rate_and_angular_acceleration_match_finite_differences():
    q, qd, qdd = _angles(), RNG.normal(size=(N, 3)), RNG.normal(size=(N, 3))
    h = 1e-6
    dE = (rot.partial_velocities(q + h * qd) - rot.partial_velocities(q - h * qd)) / (2 * h)
    np.testing.assert_allclose(rot.partial_velocities_rate(q, qd), dE, atol=1e-7)

    def omega(t):
        return rot.angular_velocity_from_yxy(q + qd * t + 0.5 * qdd * t * t, qd + qdd * t)

    alpha_fd = (omega(h) - omega(-h)) / (2 * h)
    np.testing.assert_allclose(rot.angular_acceleration_from_yxy(q, qd, qdd), alpha_fd, atol=1e-6)


# ---------------------------------------------------------------------------------------------
# One rotation module
# ---------------------------------------------------------------------------------------------
#: names of functions that build or take apart a rotation: only shoulder_ros/model/rotations.py
#: defines them
ROTATION_NAME = re.compile(
    r"^_*(rot_[xyz]|rot[xyz]|r[xyz]|matrix_from_\w+|\w+_from_matrix|\w*quaternion\w*|\w*quat_\w+|\w*_to_matrix"
    r"|\w*yx[yz]\w*|\w*euler\w*|exp_\w+|log_(map|rows)|\w*axis_rotation\w*|\w*axis_angle\w*|\w*rodrigues\w*"
    r"|skew|\w*rotvec\w*|\w*_times_rot_\w+)$", re.IGNORECASE)
ROTATION_MODULE = ROOT / "shoulder_ros" / "model" / "rotations.py"


def rotation_builders(source: str) -> list:
    """(line, name) of every function or lambda-bound name in ``source`` that names a rotation builder."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and ROTATION_NAME.match(node.name):
            found.append((node.lineno, node.name))
        elif isinstance(node, ast.Assign) and isinstance(node.value, ast.Lambda):
            found += [(node.lineno, t.id) for t in node.targets if isinstance(t, ast.Name) and ROTATION_NAME.match(t.id)]
    return found


def _sources():
    files = [p for d in ("shoulder_ros", "tools", "benchmarks") for p in sorted((ROOT / d).rglob("*.py"))]
    assert len(files) > 20 and ROTATION_MODULE in files
    return [p for p in files if p != ROTATION_MODULE]


def test_no_module_but_rotations_defines_a_rotation_builder():
    offenders = [f"{p.relative_to(ROOT)}:{line}: {name}" for p in _sources()
                 for line, name in rotation_builders(p.read_text(encoding="utf-8"))]
    assert not offenders, "rotation builders outside shoulder_ros/model/rotations.py:\n" + "\n".join(offenders)


def test_the_scan_finds_the_builders_of_the_rotation_module_and_planted_ones():
    names = {name for _, name in rotation_builders(ROTATION_MODULE.read_text(encoding="utf-8"))}
    public = {n for n in rot.__all__ if callable(getattr(rot, n))} - {"partial_velocities", "partial_velocities_rate",
                                                                       "angular_velocity_from_yxy",
                                                                       "angular_acceleration_from_yxy", "is_rotation"}
    assert public <= names, public - names
    planted = ("def rot_z(a):\n    pass\n"
               "class A:\n    def yxz_angles_deg(self, R):\n        pass\n"
               "Rx = lambda a: a\n"
               "def quat_to_matrix(q):\n    pass\n"
               "def glenoid_frame(n):\n    pass\n")
    assert sorted(n for _, n in rotation_builders(planted)) == ["Rx", "quat_to_matrix", "rot_z", "yxz_angles_deg"]


def test_vec3_holds_plain_vector_algebra_only():
    from shoulder_ros.model import vec3  # noqa: PLC0415

    assert not [n for n in vec3.__all__ if ROTATION_NAME.match(n)]
    for n in ("exp_rows", "log_rows", "yxy_matrix_rows"):
        assert not hasattr(vec3, n)


def test_yxy_rates_rows_equal_the_array_functions():
    from shoulder_ros.model.rotations import angular_acceleration_from_yxy, angular_velocity_from_yxy, yxy_rates_rows

    rng = np.random.default_rng(7)
    for _ in range(50):
        q, qd, qdd = rng.normal(size=(3, 3)) * (1.5, 3.0, 20.0)[0]
        w, a = yxy_rates_rows(q.tolist(), qd.tolist(), qdd.tolist())
        np.testing.assert_allclose(w, angular_velocity_from_yxy(q, qd), rtol=0, atol=1e-13)
        np.testing.assert_allclose(a, angular_acceleration_from_yxy(q, qd, qdd), rtol=0, atol=1e-12)
