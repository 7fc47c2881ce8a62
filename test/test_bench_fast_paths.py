"""The fast paths that the benchmarks measure give the very outputs of the checked paths.

The compiled CDR writer of :mod:`shoulder_ros.codec` (used by ``bag process`` and, through
:func:`shoulder_ros.node.messages.cdr_serializer`, by the live node's publishers) must write the
bytes that rosbags' serialiser writes for the message :func:`~shoulder_ros.codec.build` makes,
for every output message, and fall back to that checked path (same bytes, or the same error) for
anything it does not take as it is.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from shoulder_ros import outputs
from shoulder_ros import codec
from shoulder_ros.model import ShoulderModel
from shoulder_ros.model.stream import DEFAULT_JOINT_NAMES, StabilityStream
from shoulder_ros.motions import varied_motion
from shoulder_ros.node import messages


def _checked(typename, fields, finite=True):
    store = codec.typestore()
    return bytes(store.serialize_cdr(codec.build(typename, fields, store, finite=finite), typename))


def _fast(typename, fields, finite=True):
    return codec.cdr_writer(typename)(fields, finite)


@pytest.fixture(scope="module", params=[("paper", "paper"), ("paper", "constrained"), ("paper", "penalty"),
                                        ("default", "constrained")])
def outputs_of_a_motion(request):
    """Stream outputs over a varied motion through the whole range (all solve statuses, loci valid or not)."""
    preset, mode = request.param
    model = ShoulderModel.from_config(preset=preset, load_sharing_mode=mode)
    stream = StabilityStream(model)
    t, q = varied_motion(1500, 200.0, seed=7)
    outs = [stream.process(1_704_067_200_000_000_000 + round(tk * 1e9), DEFAULT_JOINT_NAMES, qk.tolist())
            for tk, qk in zip(t, q)]
    return model, stream, [o for o in outs if hasattr(o, "result")], mode


def test_every_output_message_has_the_bytes_of_the_checked_path(outputs_of_a_motion):
    model, stream, outs, mode = outputs_of_a_motion
    statuses, valid = set(), set()
    for k, out in enumerate(outs):
        msgs = list(outputs.sample_messages(out, "glenoid", mode, model))
        if k % 25 == 0:
            msgs.append((outputs.MARKERS_TOPIC, outputs.MARKERS_TYPE, outputs.marker_array(out, model.anatomy)))
        for _, typename, fields in msgs:
            assert _fast(typename, fields) == _checked(typename, fields), (typename, k)
        statuses.add(int(out.result.status))
        r = out.result
        valid.update(bool(x) for x in (r.contact_locus_valid, r.rotator_cuff_locus_valid, r.deltoid_locus_valid))
    d = outputs.diagnostic_array(stream.stats, 123, name="n: glenohumeral stability", stale=False,
                                 input_rate_hz=200.0, state=stream.state, extra={"x": 1})
    assert _fast(outputs.DIAGNOSTICS_TYPE, d) == _checked(outputs.DIAGNOSTICS_TYPE, d)
    # the motion covers the interesting cases (the paper's six lines also reach best efforts, which
    # the default's 17 lines meet)
    assert statuses >= ({1, 2} if len(model.muscle_names) == 6 else {1}) and valid == {True, False}


@pytest.mark.parametrize("typename", [
    "shoulder_msgs/msg/StabilityEstimate", "shoulder_msgs/msg/Locus", "geometry_msgs/msg/WrenchStamped",
    "std_msgs/msg/Float64MultiArray", "std_msgs/msg/Bool", "visualization_msgs/msg/MarkerArray",
    "diagnostic_msgs/msg/DiagnosticArray", "sensor_msgs/msg/JointState", "sensor_msgs/msg/Imu",
    "std_msgs/msg/ColorRGBA", "builtin_interfaces/msg/Duration", "std_msgs/msg/Int16MultiArray",
    "std_msgs/msg/ByteMultiArray", "std_msgs/msg/UInt64", "std_msgs/msg/Int8",
])
def test_every_field_kind_and_alignment(typename):
    """All fields set (probe), all fields missing (defaults), and sequences of every length 0..9."""
    probe = messages.probe_fields(typename)
    assert _fast(typename, probe) == _checked(typename, probe)
    assert _fast(typename, {}) == _checked(typename, {})
    rng = np.random.default_rng(3)
    store = codec.typestore()
    for name, (kind, detail) in store.fielddefs[typename][1]:
        if kind.name != "SEQUENCE" or detail[0][0].name != "BASE":
            continue
        base = detail[0][1][0]
        for n in range(10):
            if base in ("float32", "float64"):
                seq = [float(x) for x in rng.normal(size=n)]
            elif base == "bool":
                seq = [bool(x) for x in rng.integers(0, 2, n)]
            elif base == "string":
                seq = ["x" * int(k) for k in rng.integers(0, 6, n)]
            else:
                seq = [int(x) for x in rng.integers(0, 100, n)]
            fields = dict(probe, **{name: seq})
            assert _fast(typename, fields) == _checked(typename, fields), (name, n)


def test_values_the_fast_writer_does_not_take_go_through_the_checked_path():
    ty = "geometry_msgs/msg/Vector3"
    # converted as build converts them: same bytes
    assert codec.serialize(ty, {"x": 1, "y": np.float64(2.5), "z": np.float32(0.5)}) == \
        _checked(ty, {"x": 1.0, "y": 2.5, "z": 0.5})
    arr = {"data": np.arange(4.0)}
    assert codec.serialize("std_msgs/msg/Float64MultiArray", arr) == _checked("std_msgs/msg/Float64MultiArray", arr)
    # refused with the checked path's message naming the field
    for fields, fragment in (({"x": math.nan}, "Vector3.x must be finite"), ({"x": "1"}, "must be a number"),
                             ({"x": True}, "must be a number"), ({"w": 1.0}, "unknown field(s) w")):
        with pytest.raises(codec.MessageBuildError, match=fragment.replace("(", r"\(").replace(")", r"\)")):
            codec.serialize(ty, fields)
    # non-finite values on request (test inputs only)
    assert codec.serialize(ty, {"x": math.inf}, finite=False) == _checked(ty, {"x": math.inf}, finite=False)
    # an integer out of its type's range is refused naming the field (not rosbags' bare struct.error)
    with pytest.raises(codec.MessageBuildError,
                       match=r"Header\.stamp\.sec must be an integer in \[-2147483648, 2147483647\] \(int32\), got 1099511627776"):
        codec.serialize("std_msgs/msg/Header", {"stamp": {"sec": 2**40}})


def test_node_serializers_decode_with_the_ros_type_support():
    """The bytes the node publishes decode (rclpy type support) as the message to_message builds does."""
    from rclpy.serialization import deserialize_message, serialize_message

    model = ShoulderModel.from_config()
    stream = StabilityStream(model)
    t, q = varied_motion(60, 100.0, seed=8)
    outs = [stream.process(10**18 + round(tk * 1e9), DEFAULT_JOINT_NAMES, qk.tolist()) for tk, qk in zip(t, q)]
    out = [o for o in outs if hasattr(o, "result")][-1]
    msgs = list(outputs.sample_messages(out, "glenoid", "paper"))
    msgs.append((outputs.MARKERS_TOPIC, outputs.MARKERS_TYPE, outputs.marker_array(out, model.anatomy)))
    for _, typename, fields in msgs:
        fn = messages.cdr_serializer(typename)
        assert fn is not None, typename
        cls = messages.message_class(typename)
        assert deserialize_message(fn(fields), cls) == \
            deserialize_message(serialize_message(messages.to_message(typename, fields)), cls), typename


def test_a_type_whose_bytes_fail_the_check_keeps_the_rclpy_path(monkeypatch):
    typename = "std_msgs/msg/ColorRGBA"
    monkeypatch.setattr(messages, "_serializers", {})
    real = codec.serialize

    def wrong(t, fields, store=None, **kw):  # e.g. a definition that differs from the installed one
        raw = real(t, fields, store, **kw)
        return raw[:-4] + bytes(4) if t == typename else raw

    monkeypatch.setattr(codec, "serialize", wrong)
    assert messages.cdr_serializer(typename) is None
    monkeypatch.setattr(codec, "serialize", real)
    monkeypatch.setattr(messages, "_serializers", {})
    assert messages.cdr_serializer(typename) is not None


def test_queued_samples_taken_at_once_use_the_loads_received_before_them(executor, ros_context, spin_until):
    """The node takes queued samples in one callback (no executor cycle each); a wrench received
    before them must still apply to them, as ``bag process`` (log-time order) applies it."""
    from geometry_msgs.msg import WrenchStamped

    from node_harness import JOINTS, T0_NS, publish_all, qos, reference, start, sweep

    MS = 1_000_000

    node, feeder, pub, col = start(executor, ros_context, spin_until)
    wrench = feeder.create_publisher(WrenchStamped, 'interaction_wrench', qos(10))
    assert spin_until(executor, lambda: wrench.get_subscription_count() >= 1, 10.0)
    q = sweep(10, 30.0, 60.0)
    samples = [(T0_NS + k * 10 * MS, q[k], None, None) for k in range(10)]
    publish_all(pub, samples[:5])
    assert spin_until(executor, lambda: col.all_have(5), 10.0)
    # the node is busy (not spinning) while a wrench and then five samples arrive
    w = WrenchStamped()
    w.header.frame_id = 'humerus'
    w.header.stamp.sec, w.header.stamp.nanosec = divmod(samples[5][0] - 1, 1_000_000_000)
    w.wrench.force.x, w.wrench.force.y, w.wrench.force.z = 4.0, 25.0, -2.0
    wrench.publish(w)
    time.sleep(0.05)
    publish_all(pub, samples[5:])
    time.sleep(0.3)
    assert spin_until(executor, lambda: col.all_have(10), 10.0)
    ref_stream, _ = reference([])
    ref = [ref_stream.process(s, JOINTS, list(qq)) for s, qq, _, _ in samples[:5]]
    ref_stream.add_wrench(samples[5][0] - 1, 'humerus', (4.0, 25.0, -2.0), (0.0, 0.0, 0.0))
    ref += [ref_stream.process(s, JOINTS, list(qq)) for s, qq, _, _ in samples[5:]]
    got = [list(m.muscle_forces) for m in col.msgs[outputs.STABILITY_TOPIC]]
    np.testing.assert_array_equal(got, [o.result.muscle_forces for o in ref])
    assert [m.hand_load for m in col.msgs[outputs.STABILITY_TOPIC]] == [0.0] * 10
