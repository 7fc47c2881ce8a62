"""Muscle paths: the wrapping test, continuity, tendon excursion (moment arms) by finite differences."""

import math

import numpy as np
import pytest

from shoulder_ros.model import MUSCLE_NAMES, ShoulderModel
from shoulder_ros.model.wrapping import muscle_paths, wraps_paper_test

RNG = np.random.default_rng(7)
C = np.array([0.003, -0.002, 0.004])
R = 0.024


def _random_points(n, rmin, rmax):
    d = RNG.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1)[:, None]
    return C + d * RNG.uniform(rmin, rmax, (n, 1))


@pytest.fixture(scope="module")
def model():
    return ShoulderModel.from_config()


def test_wrap_decision_equals_the_papers_algorithm_2():
    O = _random_points(5000, 1.2 * R, 5 * R)
    I = _random_points(5000, 1.01 * R, 5 * R)
    p = muscle_paths(O[:, None], I[:, None], C, R)
    paper = wraps_paper_test(O, I, C, R)
    assert 0.1 < paper.mean() < 0.9  # both outcomes are exercised
    np.testing.assert_array_equal(p.wrapped[:, 0], paper)


def test_wrapped_path_is_longer_than_the_chord_and_tangent_at_its_ends():
    O = _random_points(3000, 1.2 * R, 5 * R)
    I = _random_points(3000, 1.0 * R, 5 * R)
    p = muscle_paths(O[:, None], I[:, None], C, R)
    w = p.wrapped[:, 0]
    chord = np.linalg.norm(O - I, axis=1)
    assert np.all(p.length[w, 0] > chord[w])
    np.testing.assert_allclose(p.length[~w, 0], chord[~w], rtol=1e-14)
    # tangent point on the sphere, direction perpendicular to the radius there
    T = p.point[w, 0]
    np.testing.assert_allclose(np.linalg.norm(T - C, axis=1), R, rtol=1e-12)
    np.testing.assert_allclose(np.einsum("ij,ij->i", T - C, p.direction[w, 0]), 0.0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(p.direction[:, 0], axis=1), 1.0, rtol=1e-14)


def test_length_and_direction_continuous_through_the_wrapping_switch():
    # Sweep the origin across the tangent line of a fixed insertion.
    I = C + np.array([0.0, -1.5 * R, 0.0])
    angles = np.linspace(0.7, 1.4, 20001)  # gamma crosses beta_o + beta_i = 2.07 rad
    O = C + 3 * R * np.column_stack([np.sin(angles), np.cos(angles), np.zeros_like(angles)])
    p = muscle_paths(O[:, None], I[None], C, R)
    assert p.wrapped.any() and (~p.wrapped).any()
    switch = np.flatnonzero(np.diff(p.wrapped[:, 0]))
    assert len(switch) >= 1
    dL = np.abs(np.diff(p.length[:, 0]))
    step = np.median(dL)
    assert dL[switch].max() < 5 * step  # no jump at the switch
    assert np.abs(np.diff(p.direction[:, 0], axis=0)).max() < 1e-3


def test_insertion_on_the_surface_leaves_tangentially():
    I = C + R * np.array([1.0, 0.0, 0.0])
    O = C + np.array([-0.05, 0.04, 0.0])  # behind the head: wraps
    p = muscle_paths(O[None, None], I[None], C, R)
    assert p.wrapped[0, 0]
    expected = math.sqrt(np.sum((O - C) ** 2) - R**2) + R * (
        math.atan2(np.linalg.norm(np.cross(O - C, I - C)), np.dot(O - C, I - C)) - math.acos(R / np.linalg.norm(O - C)))
    assert p.length[0, 0] == pytest.approx(expected, rel=1e-14)


def test_collinear_origin_centre_insertion_is_finite_and_deterministic():
    I = C + np.array([0.0, -1.3 * R, 0.0])
    O = C + np.array([0.0, 2.5 * R, 0.0])
    p1 = muscle_paths(O[None, None], I[None], C, R)
    p2 = muscle_paths(O[None, None], I[None], C, R)
    for f in ("length", "direction", "point", "moment"):
        v = getattr(p1, f)
        assert np.all(np.isfinite(v))
        np.testing.assert_array_equal(v, getattr(p2, f))
    # the length does not depend on the chosen plane: compare with a slightly perturbed origin
    eps = 1e-9
    for d in np.eye(3):
        q = muscle_paths((O + eps * d)[None, None], I[None], C, R)
        assert q.length[0, 0] == pytest.approx(p1.length[0, 0], abs=1e-8)


def _grid():
    phis = np.radians([-60.0, 0.0, 45.0, 90.0])
    thetas = np.radians([0.5, 2.0, 15.0, 45.0, 90.0, 130.0])
    psis = np.radians([-60.0, 0.0, 50.0])
    return np.array([[f, t, p] for f in phis for t in thetas for p in psis])


def test_moment_arms_equal_tendon_excursion(model):
    q = _grid()
    ma = model.moment_arms(q)
    h = 1e-7
    fd = np.empty_like(ma)
    for i in range(3):
        dq = np.zeros(3)
        dq[i] = h
        fd[:, i, :] = -(model.muscle_lengths(q + dq) - model.muscle_lengths(q - dq)) / (2 * h)
    wrapped = model.muscle_paths(q).wrapped
    # the grid exercises both wrapped and straight paths for most muscles
    both = [(wrapped[:, j].any() and (~wrapped[:, j]).any()) for j in range(6)]
    assert sum(both) >= 3, dict(zip(MUSCLE_NAMES, both))
    np.testing.assert_allclose(ma, fd, atol=2e-8)  # metres: 2e-5 mm


def test_moment_arms_continuous_near_zero_elevation(model):
    # The Euler singularity at theta = 0 must not show in lengths or moment vectors.
    thetas = np.linspace(-1e-3, 1e-3, 201)
    q = np.column_stack([np.full_like(thetas, 0.4), thetas, np.full_like(thetas, -0.3)])
    p = model.muscle_paths(q)
    assert np.all(np.isfinite(p.moment))
    assert np.abs(np.diff(p.length, axis=0)).max() < 1e-4


@pytest.mark.parametrize("preset", ["paper", "default"])
def test_one_sample_and_a_batch_share_one_compiled_path_stage(preset):
    # The kernel's path stage is one compiled function for one sample and for a batch: one-shot
    # solves and solve_batch give the same lengths, wrapping, lines of action and muscle angles
    # on the same poses, to the last bits that the girdle rotations (still evaluated in each
    # form's own arithmetic) differ by.
    from shoulder_ros.motions import varied_motion  # noqa: PLC0415
    m = ShoulderModel.from_config(preset=preset)
    t, q = varied_motion(300, 100.0, seed=2)
    batch = m.solve_batch(t, q)
    one = [m.solve(q[k], np.zeros(3), np.zeros(3)) for k in range(len(t))]
    for field in ("muscle_lengths", "muscle_wrapped", "muscle_directions", "muscle_anterior_angles"):
        np.testing.assert_allclose(np.array([getattr(r, field) for r in one], dtype=float),
                                   np.asarray(getattr(batch, field), dtype=float), rtol=0, atol=1e-13, err_msg=field)
    assert batch.muscle_wrapped.any() and (~batch.muscle_wrapped).any()
