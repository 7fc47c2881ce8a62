"""The project's moment arms against OpenSim's (the reference model): the claimed agreement.

docs/validation.md claims the mean absolute differences of shoulder_ros.validation.moment_arms
.CLAIMED_MAD_MM; these tests fail if the agreement on the CI grid falls below the claim, and
check the comparison itself (frames, poses, method) against independent computations.
OpenSim is a test requirement (requirements/test.txt); it is not skipped.
"""

from __future__ import annotations

import importlib.util
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from shoulder_ros.model import ShoulderModel
from shoulder_ros.model.anatomy import MUSCLE_NAMES
from shoulder_ros.validation import moment_arms as ma
from shoulder_ros.validation.opensim_reference import (
    COORDINATES,
    ELEMENT_LINES,
    OpenSimUnavailable,
    ReferenceModel,
    import_opensim,
)

REPO = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def model():
    return ShoulderModel.from_config()


@pytest.fixture(scope="module")
def reference():
    return ReferenceModel()


@pytest.fixture(scope="module")
def ci(model, reference):
    return ma.compare(model, ma.CI_GRID, reference)


def test_ci_grid_is_a_subset_of_the_documented_grid():
    assert set(ma.CI_GRID) <= set(ma.FULL_GRID)
    assert len(ma.CI_GRID) >= 20


@pytest.mark.parametrize("element", MUSCLE_NAMES)
def test_agreement_is_at_least_the_claimed_one(ci, element):
    mad = ci.element_mad_mm()[element]
    assert mad <= ma.CLAIMED_MAD_MM[element], (
        f"{element}: mean absolute moment-arm difference {mad:.2f} mm on the CI grid exceeds the "
        f"{ma.CLAIMED_MAD_MM[element]} mm claimed in docs/validation.md")


def test_agreement_on_the_documented_grid(model, reference):
    full = ma.compare(model, ma.FULL_GRID, reference).element_mad_mm()
    for element, mad in full.items():
        assert mad <= ma.CLAIMED_MAD_MM[element], (element, mad)


def test_claims_are_the_ones_in_the_write_up():
    text = (REPO / "docs" / "validation.md").read_text(encoding="utf-8")
    for element, claim in ma.CLAIMED_MAD_MM.items():
        row = next(line for line in text.splitlines() if line.startswith(f"| {element} | {ELEMENT_LINES[element][0]}"))
        assert row.rstrip().endswith(f"<= {claim:.1f} |"), row


def test_claims_are_not_loose(ci):
    """A claim far above the measured agreement could not catch a regression."""
    for element, mad in ci.element_mad_mm().items():
        assert ma.CLAIMED_MAD_MM[element] - mad <= 1.0, element


def test_straight_lines_without_wrap_objects_agree_exactly(model):
    """With every OpenSim wrap object off and the project's lines straight, both compute the same lengths:
    the ISB frames, the pose conversion and the effective points are right."""
    bare = ReferenceModel(inactive_wraps="all")
    cmp = ma.compare(model, ma.CI_GRID[:8], bare, wrap=False)
    assert np.max(np.abs(cmp.line_project - cmp.line_opensim)) < 1e-8
    assert np.max(np.abs(cmp.element_project - cmp.element_opensim)) < 1e-8


def test_reference_points_are_the_default_anatomy(model, reference):
    """The comparison's effective points, combined by force weights, are the anatomy's attachments."""
    for j, (element, names) in enumerate(ELEMENT_LINES.items()):
        w = reference.element_weights(element)
        o = sum(wi * reference.lines[n].origin for wi, n in zip(w, names))
        i = sum(wi * reference.lines[n].insertion for wi, n in zip(w, names))
        assert np.allclose(o, model.anatomy.origins[j], atol=6e-6), element  # file rounded to 0.01 mm
        if not model.anatomy.muscles[j].insertion_projected:
            assert np.allclose(i, model.anatomy.insertions[j], atol=6e-6), element
    centre, radius = reference.head_sphere("hhead")
    assert np.allclose(centre, model.anatomy.head_centre, atol=6e-6)
    assert radius == pytest.approx(model.anatomy.head_radius, abs=1e-6)


def test_pose_conversion_is_a_rotation_and_matches_the_coordinates(reference):
    """At plane_elv = shoulder_elv = axial_rot = 0 the humerus is OpenSim's rest; elevation turns it by the angle."""
    R0 = reference.set_pose(0.0, 0.0, 0.0)
    R1 = reference.set_pose(0.0, math.radians(40.0), 0.0)
    for R in (R0, R1):
        assert np.allclose(R.T @ R, np.eye(3), atol=1e-12) and np.linalg.det(R) == pytest.approx(1.0)
    angle = math.degrees(math.acos(np.clip((np.trace(R1 @ R0.T) - 1) / 2, -1, 1)))
    assert angle == pytest.approx(40.0, abs=1e-9)


def test_finite_differences_match_the_moment_about_the_coordinate_axis(model, reference):
    """For a rigid rotation -dL/dq_i equals the moment of the unit muscle force about the joint centre
    projected on the axis of coordinate i; checks the central differences of the comparison."""
    q = [math.radians(x) for x in (30.0, 75.0, -30.0)]
    cmp = ma.compare(model, [(30.0, 75.0, -30.0)], reference)
    R = reference.set_pose(*q)
    paths = model._paths(R[None])  # humerus frame
    moment_s = R @ paths.moment[0].T  # (3, 6) scapula frame
    h = 1e-6
    for i in range(3):
        qp, qm = list(q), list(q)
        qp[i] += h
        qm[i] -= h
        W = (reference.set_pose(*qp) - reference.set_pose(*qm)) / (2 * h) @ R.T  # skew(axis)
        axis = np.array([W[2, 1], W[0, 2], W[1, 0]])
        assert np.allclose(axis @ moment_s, cmp.element_project[0, i], atol=2e-6), COORDINATES[i]


def test_opensim_moment_arm_is_minus_dl_dq_where_its_path_is_shortest(reference):
    """OpenSim's computeMomentArm has the sign and units this comparison assumes (-dL/dq, m) for the
    lines whose wrapping solution is the shortest path; for the others docs/validation.md gives the
    measured difference (opensim_consistency)."""
    names = ["DeltoideusScapula_M", "DeltoideusScapula_P", "Supraspinatus_A", "TeresMinor"]
    cons = ma.opensim_consistency(reference, ma.CI_GRID[:6])
    for n in names:
        assert cons[n][0] < 0.05, n  # mm
    q = [0.0, math.radians(60.0), 0.0]
    reference.set_pose(*q)
    arm = reference.moment_arms(names)[1]
    h = 1e-4
    reference.set_pose(q[0], q[1] + h, q[2])
    lp = reference.lengths(names)
    reference.set_pose(q[0], q[1] - h, q[2])
    lm = reference.lengths(names)
    assert np.allclose(arm, -(lp - lm) / (2 * h), atol=1e-5)
    assert arm[0] > 0.02  # the middle deltoid abducts (about 35 mm at 60 deg)


def test_decomposition_and_tables(model):
    dec = ma.decompose(model, ma.CI_GRID[:6])
    assert set(dec.total) == set(MUSCLE_NAMES)
    assert max(dec.straight_check.values()) < 1e-6
    # single-line elements: the same line, up to the 0.01 mm rounding of the anatomy file
    assert dec.combining["AD"] < 0.01 and dec.combining["MD"] < 0.01
    text = ma.decomposition_markdown(dec)
    assert text.count("\n") == 8
    table = ma.element_table_markdown(dec.full, "shoulder_elv")
    assert table.startswith("| element | plane_elv |") and " / " in table


def test_derive_anatomy_report_uses_the_same_comparison():
    spec = importlib.util.spec_from_file_location("derive_anatomy", REPO / "tools" / "derive_anatomy.py")
    da = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(da)
    assert not hasattr(da, "moment_arm_comparison")  # the logic lives in shoulder_ros.validation
    text = da.moment_arm_markdown(str(REPO / "data" / "reference" / "thoracoscapular_shoulder.osim"))
    assert text == ma.moment_arm_markdown()
    # the first per-line value is the anterior deltoid's elevation moment arm at 15 deg of abduction
    row = next(line for line in text.splitlines() if line.startswith("| DeltoideusClavicle_A"))
    assert row.split("|")[2].strip() == "7.2 / 6.9"


def test_unknown_wrap_object_is_refused():
    with pytest.raises(ValueError, match="unknown wrap object.*nosuchwrap"):
        ReferenceModel(inactive_wraps=["nosuchwrap"])


def test_bad_grid_is_refused(model, reference):
    with pytest.raises(ValueError, match="grid"):
        ma.compare(model, [(0.0, 30.0)], reference)
    with pytest.raises(ValueError, match="finite"):
        reference.set_pose(0.0, float("nan"), 0.0)


def test_missing_reference_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="reference model not found"):
        ReferenceModel(tmp_path / "none.osim")


def test_missing_opensim_gives_the_install_command(monkeypatch):
    monkeypatch.setitem(sys.modules, "opensim", None)  # makes ``import opensim`` raise ImportError
    with pytest.raises(OpenSimUnavailable, match="pip install opensim"):
        import_opensim()


def test_validation_package_imports_without_opensim_or_matplotlib():
    import subprocess

    from ros_support import child_env

    code = ("import sys\n"
            "import shoulder_ros.validation.moment_arms, shoulder_ros.validation.report, shoulder_ros.figures\n"
            "import shoulder_ros.commands.simulate\n"
            "print(','.join(m for m in ('opensim', 'matplotlib', 'rclpy') if m in sys.modules))\n")
    out = subprocess.run([sys.executable, "-c", code], env=child_env(), capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""
