"""Contact-force plausibility, sensitivity, the figures and the generated write-up.

The OpenSim comparison is in test_validation_opensim.py, the paper's findings in
test_paper_findings.py.
"""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ros_support import child_env
from shoulder_ros import figures
from shoulder_ros.model.stability import inside_region
from shoulder_ros.validation import contact, reference_data, sensitivity
from shoulder_ros.validation.runs import (
    COMBINED,
    PURE,
    at_elevation,
    elevation_window,
    paper_model,
    run_motion,
    validation_model,
)

TOOLS_DIR = Path(__file__).resolve().parents[1] / "tools"
if str(TOOLS_DIR) not in sys.path:  # the page's generators (tools/validation_report/)
    sys.path.insert(0, str(TOOLS_DIR))

from validation_report import tables  # noqa: E402

REPO = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def model():
    """The paper's reproduction runs on the paper preset."""
    return paper_model()


@pytest.fixture(scope="module")
def pure(model):
    return run_motion(model, PURE)


@pytest.fixture(scope="module")
def pure_2kg(model):
    return run_motion(model, PURE, hand_load_kg=2.0)


@pytest.fixture(scope="module")
def combined(model):
    return run_motion(model, COMBINED)


# -- runs --------------------------------------------------------------------------------------------
def test_validation_model_gives_the_default_results(pure):
    """Switching the optional stability demand off changes none of the validated outputs."""
    from shoulder_ros.model import ShoulderModel
    from shoulder_ros.motions import builtin_motion

    t, q = builtin_motion(PURE, duration=2.0, rate_hz=50.0)
    a = ShoulderModel.from_config(preset="paper").solve_batch(t, q)
    b = paper_model().solve_batch(t, q)
    for name in ("muscle_forces", "contact_force", "anterior_margin", "contact_locus", "state"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    a = ShoulderModel.from_config().solve_batch(t, q)
    b = validation_model().solve_batch(t, q)
    for name in ("muscle_forces", "contact_force", "anterior_margin", "contact_locus", "state"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name


def test_at_elevation_interpolates(pure):
    el = pure.elevation_deg
    k = 400
    assert at_elevation(pure, el, el[k]) == pytest.approx(el[k])
    mid = 0.5 * (el[k] + el[k + 1])
    v = np.asarray(pure.result.contact_force_magnitude)
    assert at_elevation(pure, v, mid) == pytest.approx(0.5 * (v[k] + v[k + 1]))
    xy = at_elevation(pure, np.asarray(pure.result.contact_locus), 90.0)
    assert xy.shape == (2,)
    with pytest.raises(ValueError, match="outside the motion's range"):
        at_elevation(pure, v, 151.0)
    with pytest.raises(ValueError, match="lo_deg <= hi_deg"):
        elevation_window(pure, 90.0, 30.0)


def test_at_elevation_refuses_a_motion_that_does_not_rise(model):
    t = np.linspace(0.0, 2.0, 41)
    q = np.stack([np.zeros(41), np.radians(60 + 20 * np.sin(t * 3)), np.zeros(41)], 1)
    run = figures.ResultSet("wave", model.solve_batch(t, q), t)
    with pytest.raises(ValueError, match="does not rise strictly"):
        at_elevation(run, np.asarray(run.result.contact_force_magnitude), 60.0)


# -- contact force -----------------------------------------------------------------------------------
def test_contact_summary(pure, pure_2kg, model):
    s0 = contact.summarise(pure, 0.0)
    s2 = contact.summarise(pure_2kg, 2.0)
    bw = model.body_weight
    assert bw == pytest.approx(75.0 * 9.80665)
    mag = np.asarray(pure.result.contact_force_magnitude)
    assert s0.peak_n == pytest.approx(mag.max())
    assert s0.peak_pct_bw == pytest.approx(100 * mag.max() / bw)
    for e in contact.ELEVATIONS_DEG:
        assert s0.at_pct_bw[e] == pytest.approx(100 * s0.at_n[e] / bw)
        # the hand load raises the force at every reported elevation, by more than its weight
        assert s2.at_n[e] > s0.at_n[e] + 2.0 * 9.80665
    # the force rises through the reported elevations, as in every model and in vivo
    assert s0.at_n[30.0] < s0.at_n[60.0] < s0.at_n[90.0] <= s0.peak_n
    # plausibility (not tuning): unloaded at 90 deg within the up-to-90 %BW of model studies, and below the
    # in vivo maximum with 2 kg
    refs = {r.key: r for r in reference_data.CONTACT_FORCE_REFERENCES}
    assert 10.0 < s0.at_pct_bw[90.0] <= refs["model_90deg"].pct_bw
    assert s2.peak_pct_bw < refs["in_vivo_max"].pct_bw


def test_contact_markdown_lists_values_and_sources(pure, pure_2kg):
    text = tables.contact_markdown([contact.summarise(pure, 0.0), contact.summarise(pure_2kg, 2.0)])
    assert "| 0 kg |" in text and "| 2 kg |" in text
    for r in reference_data.CONTACT_FORCE_REFERENCES:
        assert reference_data.CITATIONS[r.source] in text
    assert "%BW" in text


def test_contact_force_balances_the_arm(pure, model):
    """Newton's law for the slow motion: contact force = muscle forces + weight (inertia negligible)."""
    r = pure.result
    k = 600
    total = np.asarray(r.rotator_cuff_force)[k] + np.asarray(r.deltoid_force)[k]
    # weight of the arm in the glenoid frame
    R_gs = model.anatomy.glenoid.R_scapula_glenoid.T
    from shoulder_ros.model.kinematics import ArmState

    st = ArmState.from_humerothoracic(r.humerothoracic[k], np.zeros(3), np.zeros(3),
                                      model.anatomy.R_thorax_scapula_rest, model.rhythm)
    g_glenoid = R_gs @ st.R_thorax_scapula.T @ model.settings.gravity_thorax
    expected = total + model.anatomy.arm.mass * g_glenoid
    assert np.allclose(np.asarray(r.contact_force)[k], expected, atol=0.5)  # N; inertia of the slow motion


# -- sensitivity -------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def sens():
    return sensitivity.sensitivity()


def test_sensitivity_rows(sens):
    assert [r.parameter for r in sens].count("max_stress") == len(sensitivity.PARAMETERS["max_stress"][3])
    assert sum(r.is_default for r in sens) == len(sensitivity.PARAMETERS)
    defaults = [r for r in sens if r.is_default]
    # one change at a time: every default row is the same model
    assert all(r.peak_n == pytest.approx(defaults[0].peak_n) for r in defaults)
    for r in sens:
        assert math.isfinite(r.peak_n) and math.isfinite(r.end_margin_deg)
        assert "best_effort" not in r.pure_status_counts and "failed" not in r.pure_status_counts


def test_body_mass_scales_newtons_not_percent_body_weight(sens):
    rows = [r for r in sens if r.parameter == "body_mass_kg"]
    for r in rows:
        assert r.peak_pct_bw == pytest.approx(rows[0].peak_pct_bw, rel=1e-6)
        assert r.peak_n / r.value == pytest.approx(rows[0].peak_n / rows[0].value, rel=1e-6)
        assert r.end_margin_deg == pytest.approx(rows[0].end_margin_deg, abs=1e-6)


def test_k_only_matters_through_the_bounds(sens, pure):
    """No muscle is at its upper bound in the default run, so k changes nothing."""
    assert float(np.max(pure.result.activations)) < 0.2
    rows = [r for r in sens if r.parameter == "max_stress"]
    for r in rows:
        assert r.peak_n == pytest.approx(rows[0].peak_n, rel=1e-9)
        assert r.end_margin_deg == pytest.approx(rows[0].end_margin_deg, abs=1e-9)


def test_rhythm_ratio_changes_the_results(sens):
    rows = {r.value: r for r in sens if r.parameter == "rhythm_ratio"}
    assert rows[3.0].peak_n > rows[2.0].peak_n > rows[1.5].peak_n


def test_sensitivity_markdown(sens):
    text = tables.sensitivity_markdown(sens)
    assert text.count("(default)") == len(sensitivity.PARAMETERS)
    assert "25 N/cm^2" in text and "24.54 mm (default)" in text and "2:1 (default)" in text


# -- figures -----------------------------------------------------------------------------------------
def test_stability_rim_is_the_boundary_of_inside_region(model):
    rim = figures.stability_rim(model.anatomy, 73)
    r = model.anatomy.glenoid.radius
    bsa = model.anatomy.glenoid.balance_stability_angles
    for x, y in rim[:-1]:
        z = -math.sqrt(r * r - x * x - y * y)
        for scale, expect in ((0.98, True), (1.02, False)):
            # a direction slightly inside / outside the rim, by scaling its angles
            ap, si = math.atan2(x, -z) * scale, math.atan2(y, -z) * scale
            force = (math.tan(ap), math.tan(si), -1.0)  # the direction with those angles
            assert bool(inside_region(tuple(np.array(c) for c in force), bsa)) is expect


def test_a_force_on_the_rim_to_rounding_counts_as_inside(model):
    # the constrained load sharing puts the force on the rim: within RIM_TOLERANCE of the
    # region's ellipse it is inside (live and in chunks offline alike), beyond it outside
    from shoulder_ros.model.stability import RIM_TOLERANCE

    bsa = model.anatomy.glenoid.balance_stability_angles
    for ta, ts, c, s in ((math.tan(bsa["anterior"]), math.tan(bsa["superior"]), 0.6, 0.8),
                         (math.tan(bsa["posterior"]), math.tan(bsa["inferior"]), -0.8, -0.6)):
        for t2, expect in ((1.0, True), (1.0 + 0.5 * RIM_TOLERANCE, True), (1.0 + 4 * RIM_TOLERANCE, False)):
            k = math.sqrt(t2)
            force = (np.array(ta * c * k * 300.0), np.array(ts * s * k * 300.0), np.array(-300.0))
            assert bool(inside_region(force, bsa)) is expect, (t2, c)


def test_figure_functions_draw_several_sets(pure, pure_2kg, combined, model, tmp_path):
    sets = [pure, pure_2kg]
    figs = {
        "c": figures.contact_force_figure(sets),
        "m": figures.muscle_forces_figure(sets),
        "l": figures.locus_figure(sets, model.anatomy, "deltoid"),
        "b": figures.balance_angles_figure([combined, pure], model.anatomy),
    }
    assert len(figs["l"].axes) >= 2  # one panel per set (+ colour bar)
    for name, fig in figs.items():
        path = tmp_path / f"{name}.png"
        fig.savefig(path, dpi=50)
        assert path.read_bytes()[:4] == b"\x89PNG"
    texts = [t.get_text() for t in figs["c"].findobj(match=lambda a: hasattr(a, "get_text"))]
    joined = " ".join(texts)
    assert "Bergmann et al. 2011" in joined and "%BW" in joined and "(deg)" in joined


def test_figure_inputs_are_checked(pure, model):
    with pytest.raises(ValueError, match="at least one result set"):
        figures.contact_force_figure([])
    with pytest.raises(TypeError, match="ResultSet"):
        figures.muscle_forces_figure([pure.result])
    with pytest.raises(ValueError, match="kind must be one of"):
        figures.locus_figure(pure, model.anatomy, "biceps")
    single = figures.ResultSet("one sample", pure.result.sample(10))
    with pytest.raises(ValueError, match="batch result"):
        figures.contact_force_figure(single)


def test_figures_do_not_touch_pyplot_state():
    code = ("import matplotlib\nmatplotlib.use('svg')\n"
            "from shoulder_ros import figures\nfrom shoulder_ros.validation.runs import run_motion, validation_model\n"
            "r = run_motion(validation_model(), 'abduction', duration=1.0, rate_hz=20.0)\n"
            "figures.contact_force_figure([r])\n"
            "import sys\nprint(matplotlib.get_backend(), 'matplotlib.pyplot' in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", code], env=child_env(), capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["svg", "False"]


# -- the write-up ------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def validate_runs(tmp_path_factory):
    """tools/validate.py --check on the real page and on a stale copy, the two at once (about 30 s each)."""
    stale = tmp_path_factory.mktemp("stale_docs")
    (stale / "validation.md").write_text("# stale\n", encoding="utf-8")
    procs = {name: subprocess.Popen([sys.executable, str(REPO / "tools" / "validate.py"), "--check", *extra],
                                    env=child_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for name, extra in (("page", []), ("stale", ["--docs", str(stale)]))}
    out = {}
    for name, p in procs.items():
        stdout, stderr = p.communicate(timeout=600)
        out[name] = subprocess.CompletedProcess(p.args, p.returncode, stdout, stderr)
    return out


def test_validation_page_is_up_to_date(validate_runs):
    """docs/validation.md holds the numbers a new computation gives (tools/validate.py --check)."""
    result = validate_runs["page"]
    assert result.returncode == 0, result.stdout + result.stderr


def test_committed_figures_exist():
    from validation_report.report import FIGURE_CAPTIONS

    page = (REPO / "docs" / "validation.md").read_text(encoding="utf-8")
    for name in figures.PAPER_FIGURES:
        path = REPO / "docs" / "figures" / name
        assert path.is_file() and path.read_bytes()[:4] == b"\x89PNG", name
        assert f"(figures/{name})" in page and name in FIGURE_CAPTIONS


def test_validate_check_detects_a_stale_page(validate_runs):
    result = validate_runs["stale"]
    assert result.returncode == 1
    assert "differs from a new computation" in result.stderr
