"""Property-based tests over the whole input space: outputs finite, bounds held, residual or status."""

import math
import os

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from shoulder_ros.model import ShoulderModel, SolveStatus
from shoulder_ros.model.core import INPUT_LIMITS
from shoulder_ros.model.stream import DEFAULT_JOINT_NAMES, REJECT_REASONS, Rejection, StabilityStream, StreamOutput

MODELS = {mode: ShoulderModel.from_config(load_sharing_mode=mode) for mode in ("paper", "constrained", "penalty")}

finite = dict(allow_nan=False, allow_infinity=False)
angle = st.floats(-1e6, 1e6, **finite)
rate = st.floats(-INPUT_LIMITS["qdot"], INPUT_LIMITS["qdot"], **finite)
acc = st.floats(-INPUT_LIMITS["qddot"], INPUT_LIMITS["qddot"], **finite)
vec = lambda lim: st.tuples(*[st.floats(-lim, lim, **finite)] * 3)  # noqa: E731
# HYPOTHESIS_EXAMPLES=3000 runs a longer search (checked before release: 3000 examples pass)
PROFILE = settings(max_examples=int(os.environ.get("HYPOTHESIS_EXAMPLES", "150")), deadline=None, suppress_health_check=[HealthCheck.too_slow])


def check(model, r):
    for name, v in r.as_dict().items():
        assert np.all(np.isfinite(np.asarray(v, dtype=float))), name
    assert np.all(r.muscle_forces >= 0.0)
    assert np.all(r.muscle_forces <= model.max_forces * (1 + 1e-12))
    status = r.solve_status
    if status in (SolveStatus.CLOSED_FORM, SolveStatus.BOUNDED):
        assert float(r.moment_residual) < 1e-6
    else:
        assert not bool(r.valid)
    if not bool(r.contact_locus_valid):
        assert not bool(r.valid) and tuple(r.contact_locus) == (0.0, 0.0)


@PROFILE
@given(q=st.tuples(angle, angle, angle), qd=st.tuples(rate, rate, rate), qdd=st.tuples(acc, acc, acc),
       load=st.floats(0.0, INPUT_LIMITS["hand_load_kg"], **finite), force=vec(1e4), moment=vec(1e3),
       mode=st.sampled_from(sorted(MODELS)))
def test_any_finite_input_gives_finite_bounded_outputs(q, qd, qdd, load, force, moment, mode):
    model = MODELS[mode]
    r = model.solve(q, qd, qdd, hand_load_kg=load, external_force=force, external_moment=moment)
    check(model, r)


@PROFILE
@given(q=st.tuples(st.floats(-math.pi, math.pi), st.floats(0.0, math.pi), st.floats(-math.pi, math.pi)),
       qd=st.tuples(*[st.floats(-5.0, 5.0)] * 3), qdd=st.tuples(*[st.floats(-50.0, 50.0)] * 3),
       load=st.floats(0.0, 10.0))
def test_physiological_inputs_are_balanced_or_say_why(q, qd, qdd, load):
    model = MODELS["paper"]
    r = model.solve(q, qd, qdd, hand_load_kg=load)
    check(model, r)
    if r.solve_status == SolveStatus.BEST_EFFORT:
        assert float(r.moment_residual) > 1e-7  # the balance really is out of reach


def test_inputs_beyond_the_range_are_refused_clearly():
    model = MODELS["paper"]
    with pytest.raises(ValueError, match=r"qdot must lie within \+/-10000"):
        model.solve([0, 1, 0], [2e4, 0, 0], [0, 0, 0])
    with pytest.raises(ValueError, match="hand_load_kg must be finite"):
        model.solve([0, 1, 0], [0, 0, 0], [0, 0, 0], hand_load_kg=1e5)
    with pytest.raises(ValueError, match="external_force must lie within"):
        model.solve([0, 1, 0], [0, 0, 0], [0, 0, 0], external_force=[1e8, 0, 0])


sample = st.tuples(
    st.integers(-5, 400),  # stamp in ms (0: unstamped, negatives: out of order)
    st.lists(st.sampled_from(list(DEFAULT_JOINT_NAMES) + ["elbow", ""]), max_size=5),
    st.lists(st.floats(allow_nan=True, allow_infinity=True, width=64), max_size=5),
    st.lists(st.floats(-100, 100), max_size=5),
)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(samples=st.lists(sample, max_size=40))
def test_stream_never_raises_and_accounts_for_every_sample(samples):
    stream = StabilityStream(MODELS["paper"])
    for ms, names, pos, vel in samples:
        out = stream.process(ms * 1_000_000, names, pos, vel, receive_ns=(ms + 1000) * 1_000_000)
        assert isinstance(out, (StreamOutput, Rejection))
        if isinstance(out, StreamOutput):
            check(MODELS["paper"], out.result)
        else:
            assert out.reason in REJECT_REASONS
    s = stream.stats
    assert s.processed + s.rejected_total == s.received == len(samples)
