"""The anterior-instability warning of the default preset: quiet in ordinary motion, raised in the
apprehension position by a forward push, and the paper's external-rotation finding as an index.
"""

from __future__ import annotations

import numpy as np
import pytest

from shoulder_ros.model import ShoulderModel
from shoulder_ros.model.stability import StabilityState
from shoulder_ros.validation import instability


@pytest.fixture(scope="module")
def default_model():
    return ShoulderModel.from_config(preset="default", stability_demand=False)


@pytest.fixture(scope="module")
def ordinary(default_model):
    return instability.ordinary_motions(default_model, rate_hz=50.0)


def test_ordinary_motions_are_flagged_on_at_most_5_percent(ordinary):
    assert {(o.plane, o.hand_load_kg) for o in ordinary} == {
        (p, h) for p in ("coronal", "scapular", "sagittal") for h in (0.0, 2.0)}
    for o in ordinary:
        assert o.flagged_fraction <= 0.05, (o.plane, o.hand_load_kg, o.flagged_fraction)


def test_ninety_degrees_abduction_in_neutral_rotation_is_not_unstable(default_model):
    r = default_model.solve(np.radians([0.0, 90.0, 0.0]), np.zeros(3), np.zeros(3))
    assert int(r.state) != StabilityState.UNSTABLE
    assert bool(r.valid)
    assert 0.0 < float(r.anterior_capacity) < default_model.settings.capacity_threshold


def test_a_forward_push_in_the_apprehension_position_raises_the_flag(default_model):
    pushes = {er: instability.apprehension_push(default_model, er) for er in instability.ER_DEG}
    for er, p in pushes.items():
        assert p is not None and p > 0.0, (er, p)
        # just below the push the state is not unstable, at it it is
        below, _ = instability._flagged(default_model, er, p - 1.0)
        at, r = instability._flagged(default_model, er, p)
        assert at and not below
        assert float(r.anterior_capacity) > default_model.settings.capacity_threshold
    # (how the push depends on external rotation is measured in docs/validation.md: in this
    # muscle-only model it rises slightly, the opposite of the clinical expectation)


def test_the_push_needed_scales_with_the_threshold(default_model):
    """A lower capacity threshold warns at a smaller push (the sensitivity the docs tabulate)."""
    low = default_model.with_settings(capacity_threshold=0.5, capacity_hysteresis=0.05)
    p_low = instability.apprehension_push(low, 0.0)
    p_def = instability.apprehension_push(default_model, 0.0)
    assert p_low is not None and p_def is not None and p_low < p_def


def test_capacity_is_the_least_bounded_activation_keeping_the_force_inside_the_anterior_limit(default_model):
    """At the capacity found, bounded forces exist; with a little less capacity they do not."""
    import daqp  # noqa: PLC0415

    from shoulder_ros.validation.instability import _push_load  # noqa: PLC0415

    q, F = _push_load(60.0, 150.0)
    st = default_model.new_state()
    r = default_model.solve(q, np.zeros(3), np.zeros(3), external_force=F,
                            external_point=np.array(instability.PUSH_POINT_M), solver_state=st)
    s = float(r.anterior_capacity)
    assert 0.0 < s < 1.0
    model = default_model
    # the kernel solved min s^2 + eps |a|^2 on this sample's matrices (kept by the solver state);
    # the same problem, given to DAQP, with s fixed just below the optimum is infeasible, just above it feasible
    Ac, bu, bl, sense = model._cap_A.copy(), model._cap_bu.copy(), model._cap_bl.copy(), model._cap_sense.copy()
    model._capacity_fill(Ac, bu, bl, *st.cap_last)
    n = len(model.muscle_names)
    H, f = model._cap_H, model._cap_f
    for scale, feasible in ((1.0 + 1e-3, True), (1.0 - 1e-2, False)):
        bu2, bl2 = bu.copy(), bl.copy()
        bu2[n] = bl2[n] = s * scale
        _, _, flag, _ = daqp.solve(H, f, Ac, bu2, bl2, sense)
        assert (flag == 1) is feasible, (scale, flag)
