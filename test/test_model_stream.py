"""The stream engine shared by the node and the bag tools: rejections, stamps, gaps, inputs, hysteresis."""

import math

import numpy as np
import pytest

from shoulder_ros.model import ShoulderModel, StabilityState
from shoulder_ros.model.rotations import matrix_from_yxy
from shoulder_ros.model.stream import DEFAULT_JOINT_NAMES, Rejection, StabilityStream, StreamOutput

J = list(DEFAULT_JOINT_NAMES)
MS = 1_000_000


@pytest.fixture(scope="module")
def model():
    return ShoulderModel.from_config()


def pose(k):
    return [0.1, math.radians(40) + 0.001 * k, -0.2]


def test_every_sample_is_processed_or_rejected_with_a_reason(model):
    s = StabilityStream(model)
    cases = [
        (1 * MS, J, pose(0), ()),  # ok
        (2 * MS, [], [], ()),  # empty
        (3 * MS, J, [0.1, 0.2], ()),  # length mismatch
        (4 * MS, J, pose(1), [0.0]),  # velocity length mismatch
        (5 * MS, J[:2], pose(2)[:2], ()),  # missing joint
        (6 * MS, J + [J[0]], pose(3) + [0.0], ()),  # duplicate joint
        (7 * MS, J, [0.1, float("nan"), 0.0], ()),  # non finite
        (8 * MS, J, [0.1, 0.5, float("inf")], ()),  # non finite
        (9 * MS, J, pose(4), ()),  # ok
        (9 * MS, J, pose(5), ()),  # duplicate stamp
        (5 * MS, J, pose(6), ()),  # out of order
        (10 * MS, ["elbow"] + J, [1.0] + pose(7), ()),  # ok: other joints ignored
        (11 * MS, J, pose(8), [0.0, 0.1, 0.0]),  # ok with velocities
    ]
    outs = [s.process(*c) for c in cases]
    kinds = [type(o).__name__ for o in outs]
    assert kinds.count("StreamOutput") == 4
    st = s.stats
    assert st.received == len(cases)
    assert st.processed + st.rejected_total == st.received
    expected = {"empty": 1, "length_mismatch": 2, "missing_joint": 1, "duplicate_joint": 1, "non_finite": 2,
                "duplicate_stamp": 1, "out_of_order": 1}
    for k, v in expected.items():
        assert st.rejected[k] == v, (k, st.rejected)
    assert all(isinstance(o, Rejection) and o.detail for o in outs if not isinstance(o, StreamOutput))


def test_next_good_sample_after_bad_ones_is_processed_normally(model):
    a, b = StabilityStream(model), StabilityStream(model)
    ra = [a.process((k + 1) * 10 * MS, J, pose(k)) for k in range(20)]
    for k in range(20):
        b.process((k + 1) * 10 * MS - 3 * MS, J, [float("nan")] * 3)  # garbage in between
        rb = b.process((k + 1) * 10 * MS, J, pose(k))
        np.testing.assert_array_equal(rb.result.muscle_forces, ra[k].result.muscle_forces)


def test_zero_stamp_uses_receive_time(model):
    s = StabilityStream(model)
    o = s.process(0, J, pose(0), receive_ns=123 * MS)
    assert isinstance(o, StreamOutput) and o.stamp_from_receive_time and o.stamp_ns == 123 * MS
    assert s.stats.zero_stamps == 1


def test_lost_samples_counted_from_stamp_gaps(model):
    s = StabilityStream(model)
    k = 0
    for i in range(30):
        s.process((i + 1) * 4 * MS, J, pose(i))
        k = i + 1
    s.process((k + 1 + 5) * 4 * MS, J, pose(k))  # 5 samples missing
    assert s.stats.lost == 5
    # a long gap restarts the estimator
    s.process((k + 1 + 5) * 4 * MS + int(1e9), J, pose(k + 1))
    assert s.stats.restarts == 1


def test_hand_load_latest_at_or_before_the_stamp_and_timeout(model):
    s = StabilityStream(model, aux_timeout_s=0.2)
    assert s.add_hand_load(100 * MS, 2.0) is None
    assert s.add_hand_load(300 * MS, 4.0) is None
    assert s.add_hand_load(200 * MS, 3.0) is None  # out of order: inserted in place
    assert s.process(50 * MS, J, pose(0)).hand_load_kg == 0.0  # nothing at or before: configured (0)
    assert s.process(150 * MS, J, pose(1)).hand_load_kg == 2.0
    assert s.process(250 * MS, J, pose(2)).hand_load_kg == 3.0
    assert s.process(310 * MS, J, pose(3)).hand_load_kg == 4.0
    o = s.process(600 * MS, J, pose(4))  # 300 ms after the last value: lapsed
    assert o.hand_load_kg == 0.0 and s.stats.hand_load_lapsed == 1
    assert s.add_hand_load(700 * MS, float("nan")).reason == "hand_load_non_finite"
    assert s.add_hand_load(700 * MS, -1.0).reason == "hand_load_negative"
    assert s.stats.aux_rejected["hand_load_non_finite"] == 1


def test_interaction_wrench_enters_the_dynamics_and_other_frames_are_refused(model):
    s = StabilityStream(model)
    assert s.add_wrench(1 * MS, "world", [0, 1, 0], [0, 0, 0]).reason == "wrench_wrong_frame"
    assert s.add_wrench(1 * MS, "humerus", [0, float("nan"), 0], [0, 0, 0]).reason == "wrench_non_finite"
    assert s.stats.aux_rejected["wrench_wrong_frame"] == 1
    base = StabilityStream(model).process(2 * MS, J, pose(0))
    assert s.add_wrench(1 * MS, "humerus", [0.0, 20.0, 0.0], [0.5, 0.0, 0.0]) is None
    o = s.process(2 * MS, J, pose(0))
    assert o.wrench_applied
    state = model.state_from_rotation(matrix_from_yxy(pose(0)), np.zeros(3), np.zeros(3), angles=pose(0))
    direct = model.solve_state(state, external_force=[0.0, 20.0, 0.0], external_moment=[0.5, 0.0, 0.0],
                               external_point=model.default_external_point)
    np.testing.assert_allclose(o.result.muscle_forces, direct.muscle_forces, atol=1e-9)
    assert np.abs(o.result.muscle_forces - base.result.muscle_forces).max() > 1.0


def test_hysteresis_of_the_instability_state():
    s = StabilityStream(ShoulderModel.from_config(preset="paper"))  # the margin measure: threshold_deg applies
    s.set_threshold(math.radians(5.0), math.radians(2.0))
    seq = []
    for margin_deg in (10, 6, 4.9, 5.5, 6.9, 7.1, 4.0):
        seq.append(s.monitor.update(True, math.radians(margin_deg)))
    S, U = StabilityState.STABLE, StabilityState.UNSTABLE
    assert seq == [S, S, U, U, U, S, U]
    assert s.monitor.update(False, 0.0) == StabilityState.UNKNOWN
    with pytest.raises(ValueError):
        s.set_threshold(float("nan"), 0.0)


def test_reset_clears_counters_and_estimator(model):
    s = StabilityStream(model)
    for i in range(5):
        s.process((i + 1) * MS, J, pose(i))
    s.process(0, [], [])
    s.reset()
    assert s.stats.received == 0 and s.stats.rejected_total == 0
    assert isinstance(s.process(1 * MS, J, pose(0)), StreamOutput)  # an earlier stamp is fine after reset


def test_stream_equals_batch_path(model):
    t = np.arange(0.0, 3.0, 0.005)
    q = np.column_stack([0.2 + 0 * t, 0.3 + 0.8 * t, -0.3 * t])
    s = StabilityStream(model)
    outs = [s.process(int(round(ti * 1e9)) + 1, J, list(qi)) for ti, qi in zip(t, q)]
    b = model.solve_batch(t, q)
    np.testing.assert_allclose(np.array([o.result.muscle_forces for o in outs]), b.muscle_forces, rtol=1e-9, atol=1e-9)
    np.testing.assert_array_equal(np.array([int(o.result.state) for o in outs]), b.state)


def test_a_non_finite_result_is_never_passed_on():
    # Defence in depth: corrupt a constant of the model so that its outputs turn NaN; the stream
    # must reject the sample (counted) instead of passing the result on.
    broken = ShoulderModel.from_config()
    object.__setattr__(broken, "_g_c", (float("nan"), -9.8, 0.0))  # past the model's immutability
    r = broken.solve_batch(np.arange(3) * 0.01, np.tile([0.1, 0.8, 0.0], (3, 1)))
    assert not r.finite.any()
    s = StabilityStream(broken)
    out = s.process(1 * MS, J, pose(0))
    assert isinstance(out, Rejection) and out.reason == "non_finite_output"
    assert s.stats.rejected["non_finite_output"] == 1 and s.stats.processed == 0
    assert "contact_force" in out.detail


def _snapshot_scenario():
    """(stamp_ns, event, args) of a stream with loads, a wrench, rejections, a gap and an elbow-free motion."""
    t = np.arange(400) * 0.01
    q = np.column_stack([0.3 + 0.5 * np.sin(1.3 * t), 0.2 + 1.2 * np.abs(np.sin(0.9 * t)), -0.4 * np.sin(2.1 * t)])
    events = []
    for k in range(400):
        if 250 <= k < 260:
            continue  # 10 samples lost
        stamp = int(round(t[k] * 1e9)) + 1
        if k == 120:
            events.append(("hand", (stamp, 1.5)))
        if k == 300:
            events.append(("wrench", (stamp, "humerus", [0.0, 15.0, -5.0], [0.2, 0.0, 0.0])))
        if k == 310:
            events.append(("sample", (stamp, J, [0.1, float("nan"), 0.0])))  # rejected: non_finite
        if k == 320:
            events.append(("sample", (stamp - 30 * MS, J, list(q[k]))))  # rejected: out_of_order
        events.append(("sample", (stamp, J, list(q[k]))))
    return events


def _feed(s, events, start=0):
    """Feed ``events`` (from index ``start`` of the scenario: the receive clock is the index)."""
    out = []
    for i, (kind, args) in enumerate(events, start):
        if kind == "hand":
            s.add_hand_load(*args)
        elif kind == "wrench":
            s.add_wrench(*args)
        else:
            out.append(s.process(*args, monotonic_s=float(i)))
    return out


def _assert_same_outputs(got, want):
    assert len(got) == len(want)
    for g, w in zip(got, want):
        assert type(g) is type(w)
        if isinstance(w, Rejection):
            assert (g.reason, g.detail) == (w.reason, w.detail)
            continue
        assert (g.stamp_ns, g.settling, g.hand_load_kg, g.wrench_applied) == (w.stamp_ns, w.settling, w.hand_load_kg,
                                                                            w.wrench_applied)
        gd, wd = g.result.as_dict(), w.result.as_dict()
        gd.pop("compute_time"), wd.pop("compute_time")
        assert gd.keys() == wd.keys()
        for k in wd:  # bit for bit, qp_solves (the warm start) included
            np.testing.assert_array_equal(np.asarray(gd[k]), np.asarray(wd[k]), err_msg=k)


def _counters(s):
    st = s.stats
    return {k: (list(v) if k == "receive_times" else v) for k, v in vars(st).items() if k != "compute_times"}


@pytest.mark.parametrize("preset", [None, "paper"])
def test_a_restored_snapshot_gives_the_outputs_of_the_uninterrupted_stream(preset):
    model = ShoulderModel.from_config(preset=preset)
    events = _snapshot_scenario()
    cut = next(i for i, (kind, args) in enumerate(events) if kind == "sample" and args[0] > 2 * 10**9)
    ref = StabilityStream(model)
    want = _feed(ref, events)
    assert sum(isinstance(o, Rejection) for o in want) == 2 and ref.stats.lost == 10
    assert any(o.result.qp_solves > 0 for o in want if isinstance(o, StreamOutput))  # the warm start is used

    s = StabilityStream(model)
    head = _feed(s, events[:cut])
    snap = s.snapshot()
    solver_state, active = s.solver_state, s.solver_state.solver.active_set
    assert active is not None  # a warm start to restore
    _assert_same_outputs(head + _feed(s, events[cut:], cut), want)
    assert _counters(s) == _counters(ref)
    # the state after the snapshot is changed every way the stream allows, then restored
    s.set_default_hand_load(3.0)
    s.set_aux_timeout(0.05)
    s.set_wrench_point([0.0, -0.2, 0.0])
    s.set_threshold(0.5, 0.1)
    s.reset()  # a new solver state (no warm start), counters cleared
    assert s.solver_state.solver.active_set is None
    s.restore(snap)
    assert s.solver_state is solver_state and s.solver_state.solver.active_set == active
    _assert_same_outputs(head + _feed(s, events[cut:], cut), want)
    assert _counters(s) == _counters(ref)
    s.restore(snap)  # a snapshot restores any number of times
    _assert_same_outputs(head + _feed(s, events[cut:], cut), want)


def test_a_snapshot_restores_only_its_own_stream(model):
    a, b = StabilityStream(model), StabilityStream(model)
    with pytest.raises(ValueError, match="another stream"):
        b.restore(a.snapshot())
    with pytest.raises(ValueError, match="StreamSnapshot"):
        a.restore({"stats": None})


#: attributes of a stream fixed at its construction (not in a snapshot)
FIXED_FIELDS = {"model", "_solver_state", "elbow_joint_name", "_elbow_range", "joint_names", "_names_list", "_wanted",
                "wrench_frame", "wrench_sensor_frame", "wrench_sensor_R", "wrench_sensor_p", "gap_factor",
                "session_gap_ns"}


def test_every_attribute_of_the_stream_is_in_its_snapshot_or_fixed(model):
    s = StabilityStream(model, elbow_joint_name="elbow_flexion", wrench_sensor_frame="sensor")
    _feed(s, _snapshot_scenario()[:50])
    names = set(vars(s))
    state = set(StabilityStream.STATE_FIELDS)
    assert not state & FIXED_FIELDS
    assert names == state | FIXED_FIELDS, (
        f"attributes neither saved by snapshot() nor fixed: {sorted(names - state - FIXED_FIELDS)}; "
        f"listed but absent: {sorted((state | FIXED_FIELDS) - names)}")
    snap = s.snapshot()
    assert snap._state["_dif"] is not s._dif and snap._state["stats"] is not s.stats  # copies, not the live objects
