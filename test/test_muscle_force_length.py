"""Muscle force-length properties in the anterior stability capacity (setting muscle_force_length).

Curve values at known points (Thelen 2003), the rigid-tendon fibre length, the derived data
against OpenSim, the setting's validation, and its effect on the instability scenarios: the
forward push that raises the flag in the apprehension position falls as external rotation grows,
and the capacity used rises towards end-range external rotation.
"""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from shoulder_ros.model import ConfigError, ShoulderModel
from shoulder_ros.model.fibres import (active_force_length, default_fibres_file, fibre_length, load_fibres,
                                       passive_force_length)
from shoulder_ros.model.stability import StabilityState
from shoulder_ros.validation import instability

ROOT = Path(__file__).resolve().parents[1]


# -- the curves -------------------------------------------------------------------------------
def test_active_force_length_at_known_points():
    assert active_force_length(1.0) == 1.0
    # exp(-(0.5)^2 / 0.45) on both sides of the optimum (Thelen 2003, gamma 0.45)
    assert active_force_length(0.5) == pytest.approx(math.exp(-0.25 / 0.45), rel=1e-12)
    assert active_force_length(1.5) == pytest.approx(0.5738, abs=1e-4)
    l = np.linspace(0.2, 1.8, 161)
    f = active_force_length(l)
    assert np.all(np.diff(f[l <= 1.0]) > 0) and np.all(np.diff(f[l >= 1.0]) < 0)


def test_passive_force_is_zero_up_to_the_optimal_length_and_one_at_sixty_percent_strain():
    l = np.linspace(0.0, 1.0, 101)
    assert np.all(passive_force_length(l) == 0.0)
    assert passive_force_length(1.6) == pytest.approx(1.0, rel=1e-12)  # FmaxMuscleStrain 0.6
    assert passive_force_length(1.3) == pytest.approx(math.expm1(2.5) / math.expm1(5.0), rel=1e-12)
    # continuous at the optimal length, and increasing beyond it
    assert passive_force_length(1.0 + 1e-9) < 1e-9
    beyond = passive_force_length(np.linspace(1.0, 1.8, 81))
    assert np.all(np.diff(beyond) > 0)


def test_rigid_tendon_fibre_length():
    lopt, lts, pen = 0.07, 0.05, math.radians(5.0)
    # at the optimal fibre length the muscle-tendon length is l_TS + l_opt cos(alpha_opt)
    l, c = fibre_length(lts + lopt * math.cos(pen), lopt, lts, pen)
    assert float(l) == pytest.approx(1.0, abs=1e-12) and float(c) == pytest.approx(math.cos(pen), abs=1e-12)
    # continuous through the tendon slack length (pennated: fibre at its height, cos 0)
    L = lts + np.array([-1e-3, -1e-9, 0.0, 1e-9, 1e-3])
    l, c = fibre_length(L, lopt, lts, pen)
    assert np.all(np.isfinite(l)) and np.all(np.isfinite(c))
    assert abs(l[1] - l[3]) < 1e-6 and abs(c[1] - c[3]) < 1e-6
    # without pennation the fibre is the length beyond the slack length
    l, c = fibre_length(lts + 0.035, lopt, lts, 0.0)
    assert float(l) == pytest.approx(0.5) and float(c) == 1.0


def _millard():
    m = ShoulderModel.from_config(preset="default", stability_demand=False, muscle_force_length=True)
    assert m._fibres.curves == "millard_2012"  # the default curves: the reference model's
    return m._fibres


def test_the_reference_model_curves_at_known_points():
    f = _millard()
    a, p = f.curve_values(np.array([0.0, 0.3, 0.4441, 1.0, 1.7, 1.8123, 2.0, 2.5]))
    assert a[3] == pytest.approx(1.0, abs=1e-12)
    assert np.all(a[[0, 1, 2]] < 1e-5) and np.all(a[[5, 6, 7]] < 1e-5)  # active from 0.4441 to 1.8123 only
    assert np.all(p[:4] == 0.0)  # no passive force up to the optimal length
    assert p[4] == pytest.approx(1.0, abs=1e-9)  # one maximal force at 70 % strain
    assert p[7] == pytest.approx(1.0 + 0.8 / 0.35, rel=1e-9)  # linear beyond, slope 1/0.35, extrapolated
    l = np.linspace(0.0, 3.0, 3001)
    a, p = f.curve_values(l)
    assert np.all(np.diff(p) >= 0.0) and np.max(np.abs(np.diff(p))) < 0.01 and np.max(np.abs(np.diff(a))) < 0.01


def test_the_curve_table_matches_opensim_between_its_samples():
    opensim = pytest.importorskip("opensim")
    mm = opensim.Millard2012EquilibriumMuscle()
    A, P = mm.getActiveForceLengthCurve(), mm.getFiberForceLengthCurve()
    A.setMinValue(0.0)  # the reference model's property (minimum_value 0)
    f = _millard()
    l = np.random.default_rng(2).uniform(0.0, 2.6, 300)
    a, p = f.curve_values(l)
    assert np.abs(a - [A.calcValue(float(x)) for x in l]).max() < 1e-3  # linear between samples 0.005 apart
    assert np.abs(p - [P.calcValue(float(x)) for x in l]).max() < 2e-4


# -- the data -------------------------------------------------------------------------------
def test_fibre_data_cover_the_default_lines_and_the_paper_six():
    for preset in ("default", "paper"):
        m = ShoulderModel.from_config(preset=preset)
        f = load_fibres(default_fibres_file(), m.muscle_names, anatomy_name=m.anatomy.name)
        assert sorted(set(f.element.tolist())) == list(range(len(m.muscle_names)))
        w = np.zeros(len(m.muscle_names))
        np.add.at(w, f.element, f.weight)
        assert np.allclose(w, 1.0)


def test_fibre_data_are_up_to_date_with_the_reference_model():
    pytest.importorskip("opensim")
    r = subprocess.run([sys.executable, str(ROOT / "tools" / "derive_fibres.py"), "--check"], capture_output=True,
                       text=True, timeout=600)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]


def test_fitted_lengths_follow_opensim_at_the_apprehension_poses():
    """The scapula-to-humerus lines' fitted lengths against OpenSim's paths at the same rotation."""
    pytest.importorskip("opensim")
    from scipy.optimize import least_squares  # noqa: PLC0415

    from shoulder_ros.model.rotations import matrix_from_yxy  # noqa: PLC0415
    from shoulder_ros.validation.opensim_reference import ReferenceModel  # noqa: PLC0415

    m = ShoulderModel.from_config(preset="default", stability_demand=False, muscle_force_length=True)
    f = m._fibres
    assert len(f.fit_lines) >= 11
    ref = ReferenceModel()
    names = [f.names[k] for k in f.fit_lines]
    for er in instability.ER_DEG:
        q, _ = instability._push_load(er, 0.0)
        R = matrix_from_yxy(np.asarray(m.solve(q, np.zeros(3), np.zeros(3)).glenohumeral))
        sol = least_squares(lambda x: (ref.set_pose(*x) - R).ravel(), (0.0, 0.0, 0.0))
        assert np.abs(sol.fun).max() < 1e-8
        fitted = f.line_lengths(m.muscle_lengths(np.zeros(3)), R)[f.fit_lines]
        assert np.abs(fitted - ref.lengths(names)).max() < 0.01, (er, dict(zip(names, fitted - ref.lengths(names))))


def test_the_fit_is_bounded_for_any_rotation_and_mirrors_for_a_left_shoulder():
    from shoulder_ros.model.rotations import matrix_from_yxy  # noqa: PLC0415

    right = ShoulderModel.from_config(preset="default", stability_demand=False, muscle_force_length=True)
    left = ShoulderModel.from_config(preset="default", stability_demand=False, muscle_force_length=True, side="left")
    rng = np.random.default_rng(3)
    R = matrix_from_yxy(rng.uniform(-np.pi, np.pi, (500, 3)))
    L = right._fibres.line_lengths(np.full((500, len(right.muscle_names)), 0.1), R)
    assert np.all(np.isfinite(L)) and np.abs(L).max() < 1.0
    # the same anatomical pose on both sides (ISB mirrored frames): the same capacity used
    for q in (np.radians([0.0, 90.0, -90.0]), np.radians([30.0, 60.0, -45.0])):
        a, b = right.solve(q, np.zeros(3), np.zeros(3)), left.solve(q, np.zeros(3), np.zeros(3))
        assert float(a.anterior_capacity) == pytest.approx(float(b.anterior_capacity), rel=1e-6, abs=1e-9)


@pytest.mark.parametrize("change, message", [
    (lambda d: d["muscles"]["AD"]["lines"][0].update(optimal_fibre_length_m=-0.1), "optimal_fibre_length_m"),
    (lambda d: d["muscles"]["SC"]["lines"][1].update(tendon_slack=0.05), "tendon_slack"),
    (lambda d: d["muscles"].pop("IS"), "muscles.IS"),
    (lambda d: d.update(schema="x"), "schema"),
    (lambda d: d["muscles"]["MD"]["lines"][0].update(pennation_deg=float("nan")), "pennation_deg"),
    (lambda d: d["muscles"]["SC"]["lines"][0].update(path_length_fit=[0.1] * 3), "path_length_fit"),
    (lambda d: d["muscles"]["SC"]["lines"][0].update(path_length_offset_m=0.0), "exactly one"),
    (lambda d: d["muscles"]["LDS"]["lines"][0].pop("path_length_offset_m"), "exactly one"),
    (lambda d: d["curve_tables"]["millard_2012"]["passive"].reverse(), "must not decrease"),
    (lambda d: d["curve_tables"].pop("millard_2012"), "millard_2012"),
])
def test_a_bad_fibre_file_is_refused_naming_the_field(tmp_path, change, message):
    data = yaml.safe_load(default_fibres_file().read_text())
    change(data)
    p = tmp_path / "fibres.yaml"
    p.write_text(yaml.safe_dump(data))
    m = ShoulderModel.from_config(preset="default", stability_demand=False)
    with pytest.raises(ConfigError, match=message):
        load_fibres(p, m.muscle_names, curves="millard_2012")


def test_the_setting_is_validated():
    with pytest.raises(ConfigError, match="muscle_force_length"):
        ShoulderModel.from_config(preset="default", muscle_force_length="yes please")
    with pytest.raises(ConfigError, match="force_length_curves"):
        ShoulderModel.from_config(preset="default", muscle_force_length=True, force_length_curves="hill_1938")
    with pytest.raises(ConfigError, match="capacity measure only"):
        ShoulderModel.from_config(preset="paper", muscle_force_length=True)
    with pytest.raises(ConfigError, match="path-length offsets"):
        m = ShoulderModel.from_config(preset="default", stability_demand=False)
        load_fibres(default_fibres_file(), m.muscle_names, anatomy_name="another subject")


# -- the model -------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def models():
    off = ShoulderModel.from_config(preset="default", stability_demand=False, muscle_force_length=False)
    on = ShoulderModel.from_config(preset="default", stability_demand=False, muscle_force_length=True)
    return off, on


def test_only_the_capacity_changes(models):
    """The load sharing and every other output are those of the model without the setting."""
    off, on = models
    q, F = instability._push_load(60.0, 150.0)
    kw = dict(external_force=F, external_point=np.array(instability.PUSH_POINT_M))
    a, b = off.solve(q, np.zeros(3), np.zeros(3), **kw), on.solve(q, np.zeros(3), np.zeros(3), **kw)
    for name in ("muscle_forces", "contact_force", "anterior_margin", "muscle_lengths"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert float(a.anterior_capacity) != float(b.anterior_capacity)
    # the batch path computes the same capacity as the one-sample path
    t = np.arange(3) * 0.01
    qs = np.repeat(q[None, :], 3, axis=0)
    rb = on.solve_batch(t, qs, qdot=np.zeros((3, 3)), external_force=F,
                        external_point=np.array(instability.PUSH_POINT_M))
    assert np.allclose(rb.anterior_capacity, float(b.anterior_capacity), rtol=1e-7, atol=1e-9)


def test_ordinary_motions_stay_quiet(models):
    _, on = models
    for o in instability.ordinary_motions(on, rate_hz=25.0):
        assert o.flagged_fraction <= 0.05, (o.plane, o.hand_load_kg, o.flagged_fraction)
        assert o.peak_capacity < 0.5, (o.plane, o.hand_load_kg, o.peak_capacity)


def test_neutral_ninety_degrees_abduction_is_not_unstable(models):
    _, on = models
    r = on.solve(np.radians([0.0, 90.0, 0.0]), np.zeros(3), np.zeros(3))
    assert int(r.state) != StabilityState.UNSTABLE and bool(r.valid)
    assert 0.0 < float(r.anterior_capacity) < 0.2


@pytest.mark.parametrize("curves", ["millard_2012", "thelen_2003"])
def test_the_push_that_raises_the_flag_falls_with_external_rotation(models, curves):
    off, on = models
    on = on.with_settings(force_length_curves=curves)
    pushes = [instability.apprehension_push(on, er, tol_n=2.0) for er in instability.ER_DEG]
    assert all(p is not None and p > 0.0 for p in pushes), pushes
    assert pushes[0] > pushes[1] > pushes[2], pushes
    # without the fibre properties it rises (the muscle-only model's geometry alone)
    plain = [instability.apprehension_push(off, er, tol_n=2.0) for er in instability.ER_DEG]
    assert plain[0] < plain[2], plain


def test_the_capacity_used_rises_towards_end_range_external_rotation(models):
    _, on = models
    sweep = instability.external_rotation_sweep(on, er_deg=np.array([45.0, 60.0, 75.0, 90.0]))
    cap = sweep["capacity"]
    assert np.all(np.diff(cap) > 0), cap
    assert cap[-1] > 1.5 * cap[0]


def test_with_the_elbow_flexed_as_in_the_clinical_test_the_push_still_falls(models):
    _, on = models
    pushes = [instability.apprehension_push(on, er, tol_n=2.0, elbow_flexion_deg=90.0) for er in instability.ER_DEG]
    assert all(p is not None for p in pushes) and pushes[0] > pushes[1] > pushes[2], pushes
    flexed = instability.external_rotation_sweep(on, er_deg=np.array([0.0, 90.0]), elbow_flexion_deg=90.0)
    straight = instability.external_rotation_sweep(on, er_deg=np.array([0.0, 90.0]))
    # the forearm's weight changes the gravity moment, so the elbow angle reaches the capacity
    assert not np.allclose(flexed["capacity"], straight["capacity"])
    assert flexed["capacity"][1] > flexed["capacity"][0]


def test_one_sample_and_batch_factors_agree():
    from shoulder_ros.model.rotations import matrix_from_yxy  # noqa: PLC0415

    f = ShoulderModel.from_config(preset="default", stability_demand=False, muscle_force_length=True)._fibres
    rng = np.random.default_rng(5)
    R = matrix_from_yxy(rng.uniform(-3.0, 3.0, (40, 3)))
    L = rng.uniform(0.02, 0.4, (40, 17))
    fa, fp = f.factors(L, R)
    assert np.all(np.isfinite(fa)) and np.all(np.isfinite(fp)) and np.all(fa >= 0) and np.all(fp >= 0)
    for i in range(40):
        a, p = f.factors(L[i], R[i])
        assert np.allclose(a, fa[i], rtol=1e-12, atol=1e-15) and np.allclose(p, fp[i], rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("curves", ["millard_2012", "thelen_2003"])
def test_compiled_factors_equal_the_reference_formulas(curves):
    # factors() runs compiled; the NumPy formulas of the fibre lengths and the curves are its reference
    from shoulder_ros.model.rotations import matrix_from_yxy  # noqa: PLC0415

    f = ShoulderModel.from_config(preset="default", stability_demand=False, muscle_force_length=True,
                                  force_length_curves=curves)._fibres
    rng = np.random.default_rng(6)
    R = matrix_from_yxy(rng.uniform(-3.0, 3.0, (60, 3)))
    L = rng.uniform(0.02, 0.4, (60, 17))
    fa, fp = f.factors(L, R)
    l, cos_a = f.normalised_lengths(L, R)
    a_ref, p_ref = f.curve_values(l)
    M = f.membership
    np.testing.assert_allclose(fa, (f.weight * a_ref * cos_a) @ M, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(fp, (f.weight * p_ref * cos_a) @ M, rtol=1e-12, atol=1e-15)
    assert (fa > 0).any() and (fp > 0).any()
