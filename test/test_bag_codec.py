"""The bag tools' type store and message builder: plain dicts of outputs.py -> CDR bytes.

Bytes built here are read back with rosbags and with the real ROS type support
(rclpy.serialization), so a message written to a bag is what a ROS subscriber would decode.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from shoulder_ros import outputs
from shoulder_ros import codec

from msg_samples import MUSCLES, full_estimate, full_muscle_forces, plain as rclpy_plain, stream_run


@pytest.fixture(scope="module")
def stream_outputs():
    return stream_run()


def test_every_shoulder_msgs_type_is_registered():
    store = codec.typestore()
    for name in ("shoulder_msgs/msg/Locus", "shoulder_msgs/msg/StabilityEstimate", "shoulder_msgs/msg/MuscleForce",
                 "shoulder_msgs/msg/MuscleForces"):
        assert codec.known_type(name, store)
        msgdef, _ = store.generate_msgdef(name, ros_version=2)
        assert msgdef.strip()
    names = [n for n, _ in store.fielddefs["shoulder_msgs/msg/StabilityEstimate"][1]]
    assert names[:3] == ["header", "state", "anterior_instability"]
    assert "compute_time" in names


def test_every_output_message_round_trips_through_rosbags(stream_outputs):
    model, stream, outs = stream_outputs
    out = outs[len(outs) // 2]
    msgs = list(outputs.sample_messages(out, "glenoid", "paper", model))
    msgs.append((outputs.MARKERS_TOPIC, outputs.MARKERS_TYPE, outputs.marker_array(out, model.anatomy)))
    msgs.append((outputs.DIAGNOSTICS_TOPIC, outputs.DIAGNOSTICS_TYPE,
                 outputs.diagnostic_array(stream.stats, 5, name="n", stale=False, input_rate_hz=50.0,
                                          state=stream.state)))
    assert len(msgs) == len(outputs.TOPICS) + 2
    for topic, typename, fields in msgs:
        raw = codec.serialize(typename, fields)
        back = codec.plain(codec.deserialize(raw, typename))
        # every key of the dict arrives with its value; fields the dict leaves out are defaults
        for key, value in fields.items():
            assert _close(back[key], value), (topic, key)


def _close(a, b):
    if isinstance(b, dict):
        return all(_close(a[k], v) for k, v in b.items())
    if isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(_close(x, y) for x, y in zip(a, b))
    if isinstance(b, float):
        return a == b or (math.isclose(a, b, rel_tol=1e-6) and isinstance(a, float))  # float32 fields (colours)
    return a == b


def test_bytes_decode_with_the_ros_type_support(stream_outputs):
    """The CDR a bag holds is what rclpy (the real type support) decodes."""
    from rclpy.serialization import deserialize_message
    from shoulder_msgs.msg import StabilityEstimate

    model, _, outs = stream_outputs
    fields = outputs.stability_estimate(outs[-1], {"stamp": {"sec": 7, "nanosec": 9}, "frame_id": "glenoid"}, "paper",
                                        model)
    msg = deserialize_message(codec.serialize("shoulder_msgs/msg/StabilityEstimate", fields), StabilityEstimate)
    got = rclpy_plain(msg)
    for key, value in fields.items():
        assert _close(got[key], value), key


def test_names_and_groups_come_from_the_model(stream_outputs):
    model, _, outs = stream_outputs
    r = outs[-1].result
    msgs = {topic: fields for topic, _, fields in outputs.sample_messages(outs[-1], "glenoid", "paper", model)}
    named = msgs[outputs.NAMED_MUSCLE_TOPIC]
    assert [m["name"] for m in named["muscles"]] == list(model.muscle_names)
    assert [m["force"] for m in named["muscles"]] == r.muscle_forces.tolist()
    assert [m["activation"] for m in named["muscles"]] == r.activations.tolist()
    assert [m["stress"] for m in named["muscles"]] == r.muscle_stresses.tolist()
    assert named["header"] == msgs[outputs.CONTACT_TOPIC]["header"]  # the input's stamp, the glenoid frame
    assert named["header"]["stamp"] == outputs.stamp_dict(outs[-1].stamp_ns)
    array = msgs[outputs.MUSCLE_TOPIC]
    assert array["layout"]["dim"][0]["label"] == "muscle forces [N]: " + ",".join(model.muscle_names)
    assert array["layout"]["dim"][0]["size"] == len(model.muscle_names) == len(array["data"])
    est = msgs[outputs.STABILITY_TOPIC]
    assert est["muscle_names"] == list(model.muscle_names)
    assert est["group_names"] == list(model.group_names)
    for k, g in enumerate(model.group_names):
        w = est["group_wrenches"][k]
        assert [w["force"][a] for a in "xyz"] == r.group_forces[k].tolist(), g
        assert [w["torque"][a] for a in "xyz"] == r.group_moments[k].tolist(), g
        assert est["group_loci"][k]["valid"] == bool(r.group_locus_valid[k])
    # the paper's two groups keep their own fields, equal to their entries in the group arrays
    d = model.group_names.index("deltoid")
    assert est["deltoid"] == est["group_wrenches"][d]
    assert est["anterior_capacity_used"] == float(r.anterior_capacity)
    assert est["anterior_capacity_feasible"] is bool(r.anterior_capacity_feasible)
    assert est["stability_measure"] == model.settings.stability_measure


def test_names_that_do_not_fit_the_result_are_an_error(stream_outputs):
    model, _, outs = stream_outputs

    class Other:
        muscle_names = ("A", "B")
        group_names = ("deltoid", "rotator_cuff")

    with pytest.raises(ValueError, match=r"the result has \d+ muscles .* pass model="):
        outputs.sample_messages(outs[-1], "glenoid", "paper", Other())
    with pytest.raises(ValueError, match="distinct"):
        outputs.output_names(type("Twice", (), {"muscle_names": ("A", "A"), "group_names": ()})())


def test_named_muscle_forces_bytes_equal_rosbags_and_rclpy():
    """The fast writer, rosbags' serialiser and the ROS type support agree on MuscleForces."""
    from rclpy.serialization import deserialize_message, serialize_message
    from shoulder_msgs.msg import MuscleForces

    typename = "shoulder_msgs/msg/MuscleForces"
    sample = full_muscle_forces()
    fields = rclpy_plain(sample)
    store = codec.typestore()
    fast = codec.cdr_writer(typename, store)(fields, True)
    slow = bytes(store.serialize_cdr(codec.build(typename, fields, store), typename))
    assert fast == slow
    assert deserialize_message(fast, MuscleForces) == sample
    assert deserialize_message(serialize_message(sample), MuscleForces) == sample
    assert [m["name"] for m in codec.plain(codec.deserialize(fast, typename))["muscles"]] == MUSCLES
    with pytest.raises(codec.MessageBuildError, match=r"muscles\[0\].force must be finite"):
        codec.serialize(typename, {"muscles": [{"name": "AD", "force": float("nan")}]})


def test_rclpy_message_equals_rosbags_message():
    """A full estimate built from plain fields equals the rclpy sample message field by field."""
    from rclpy.serialization import deserialize_message
    from shoulder_msgs.msg import StabilityEstimate

    sample = full_estimate()
    fields = rclpy_plain(sample)
    raw = codec.serialize("shoulder_msgs/msg/StabilityEstimate", fields)
    assert rclpy_plain(deserialize_message(raw, StabilityEstimate)) == fields
    assert codec.plain(codec.deserialize(raw, "shoulder_msgs/msg/StabilityEstimate")) == fields


def test_missing_fields_take_defaults():
    msg = codec.build("visualization_msgs/msg/Marker", {"ns": "x", "id": 3})
    assert msg.ns == "x" and msg.id == 3
    assert msg.text == "" and msg.frame_locked is False
    assert isinstance(msg.points, list) and msg.points == []
    assert msg.pose.orientation.w == 0.0
    js = codec.build("sensor_msgs/msg/JointState", {})
    assert js.position.dtype == np.float64 and js.position.size == 0


@pytest.mark.parametrize("typename, fields, fragment", [
    ("std_msgs/msg/Bool", {"data": True, "datum": 1}, "unknown field(s) datum"),
    ("geometry_msgs/msg/Vector3", {"x": float("nan")}, "geometry_msgs/msg/Vector3.x must be finite"),
    ("geometry_msgs/msg/Vector3", {"x": "1"}, "must be a number"),
    ("std_msgs/msg/Bool", {"data": 1}, "must be a bool"),
    ("std_msgs/msg/Header", {"stamp": {"sec": 1.5}}, "std_msgs/msg/Header.stamp.sec must be an integer"),
    ("shoulder_msgs/msg/StabilityEstimate", {"humerothoracic_angles": [0.0, 1.0]}, "must have 3 elements"),
    ("shoulder_msgs/msg/StabilityEstimate", {"contact_locus": 3}, "contact_locus must be a dict"),
    ("shoulder_msgs/msg/StabilityEstimate", {"muscle_names": "AD"}, "muscle_names must be a list"),
    ("no_msgs/msg/Nothing", {}, "unknown message type"),
])
def test_bad_fields_are_named(typename, fields, fragment):
    with pytest.raises(codec.MessageBuildError) as info:
        codec.build(typename, fields)
    assert fragment in str(info.value)


def test_ensure_type_loads_installed_msg_files(tmp_path, monkeypatch):
    from rosbags.typesys import Stores, get_typestore

    share = tmp_path / "share" / "demo_msgs" / "msg"
    share.mkdir(parents=True)
    (share / "Inner.msg").write_text("float64 value\n")
    (share / "Outer.msg").write_text("std_msgs/Header header\ndemo_msgs/Inner[] items\n")
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(tmp_path))
    store = get_typestore(Stores.ROS2_JAZZY)
    assert codec.ensure_type("demo_msgs/msg/Outer", store)
    raw = codec.serialize("demo_msgs/msg/Outer", {"items": [{"value": 2.5}]}, store)
    assert codec.plain(codec.deserialize(raw, "demo_msgs/msg/Outer", store))["items"] == [{"value": 2.5}]
    assert not codec.ensure_type("demo_msgs/msg/Absent", store)


def test_type_hashes_match_the_ros_build():
    """The type_description_hash written into bags equals the one ROS generates for each type,
    so rosbag2 (ros2 bag play/info on a full install) sees the types it knows."""
    import json
    import sys
    from pathlib import Path

    store = codec.typestore()
    types = set(outputs.TOPICS.values()) | {outputs.MARKERS_TYPE, outputs.DIAGNOSTICS_TYPE,
                                             "sensor_msgs/msg/JointState", "std_msgs/msg/Float64"}
    checked = 0
    for typename in sorted(types):
        pkg, _, name = typename.split("/")
        description = Path(sys.prefix) / "share" / pkg / "msg" / f"{name}.json"
        assert description.is_file(), description
        data = json.loads(description.read_text())
        ros_hash = next(h["hash_string"] for h in data["type_hashes"] if h["type_name"] == typename)
        assert store.hash_rihs01(typename) == ros_hash, typename
        checked += 1
    assert checked == len(types) >= 8


def test_bag_process_writes_the_named_stamped_muscle_forces(tmp_path):
    """The processed bag holds /glenohumeral/muscle_forces: the model's names, the inputs' stamps."""
    from rosbags.rosbag2 import Reader

    from shoulder_ros.cli import main
    from shoulder_ros.model import ShoulderModel

    src, out = tmp_path / "in", tmp_path / "out"
    assert main(["bag", "from-motion", str(src), "--duration", "0.5", "--rate", "20"]) == 0
    assert main(["bag", "process", str(src), "-o", str(out), "--no-progress"]) == 0
    store = codec.typestore()
    with Reader(out) as reader:
        conns = {c.topic: c for c in reader.connections}
        named = conns["/glenohumeral/muscle_forces"]
        assert named.msgtype == "shoulder_msgs/msg/MuscleForces"
        rows = {c.topic: [codec.plain(store.deserialize_cdr(raw, c.msgtype)) for c, _, raw in reader.messages([c])]
                for c in (named, conns["/joint_states"], conns["/muscle_forces"], conns["/stability"])}
    names = list(ShoulderModel.from_config().muscle_names)
    assert len(rows["/glenohumeral/muscle_forces"]) == len(rows["/joint_states"]) == 11
    for msg, js, array, est in zip(*rows.values()):
        assert msg["header"]["stamp"] == js["header"]["stamp"] and msg["header"]["frame_id"] == "glenoid"
        assert [m["name"] for m in msg["muscles"]] == names == est["muscle_names"]
        assert [m["force"] for m in msg["muscles"]] == array["data"] == est["muscle_forces"]
        assert array["layout"]["dim"][0]["label"] == "muscle forces [N]: " + ",".join(names)


# -- the learned writer: a template of the first message's layout ---------------------------------
def test_the_learned_writer_gives_the_bytes_of_serialize_for_a_whole_stream(stream_outputs):
    model, _, outs = stream_outputs
    writers = {}
    for out in outs:
        for topic, typename, fields in outputs.sample_messages(out, "glenoid", "constrained", model):
            w = writers.setdefault(topic, codec.LearnedWriter(typename))
            assert w.write(fields) == codec.serialize(typename, fields), topic
    assert set(writers) == set(outputs.TOPICS)
    for topic, w in writers.items():  # every message after the first through the template
        assert w.learned == 1 and w.template is not None, topic
        assert w.template.fast == len(outs) - 1 and w.template.slow == 0 and w.template.mismatches == 0, topic


def test_the_learned_writer_relearns_after_a_run_of_another_layout(stream_outputs, monkeypatch):
    model, _, outs = stream_outputs
    monkeypatch.setattr(codec.LearnedWriter, "RELEARN_AFTER", 5)
    typename = outputs.TOPICS[outputs.STABILITY_TOPIC]
    w = codec.LearnedWriter(typename)

    def estimate(out, mode):
        return dict(outputs.sample_messages(out, "glenoid", mode, model, [outputs.STABILITY_TOPIC])[0][2])

    for k, out in enumerate(outs[:20]):  # the mode's string changes after 3 messages
        fields = estimate(out, "paper" if k < 3 else "constrained")
        assert w.write(fields) == codec.serialize(typename, fields)
    assert w.learned == 2  # the first message, then the fifth of the other layout
    assert w.template.fast == 20 - 3 - 5 and w.template.slow == 0


def test_the_learned_writer_raises_as_serialize_does_and_keeps_serialize_for_what_it_cannot_learn(
        stream_outputs):
    typename = outputs.TOPICS[outputs.CONTACT_TOPIC]
    w = codec.LearnedWriter(typename)
    bad = {"header": {"stamp": {"sec": 1, "nanosec": 0}, "frame_id": "g"},
           "wrench": {"force": {"x": math.nan, "y": 0.0, "z": 0.0}}}
    with pytest.raises(codec.MessageBuildError, match="finite"):
        w.write(bad)
    assert w.template is None and w.learned == 0  # nothing learned from a message that does not fit
    good = {"header": bad["header"], "wrench": {"force": {"x": 1.0, "y": 2.0, "z": 3.0}}}
    assert w.write(good) == codec.serialize(typename, good) and w.learned == 1
    with pytest.raises(codec.MessageBuildError, match="finite"):
        w.write(bad)  # through serialize(), which names the field
    # a float32 changes: a layout the template writer does not take
    f32 = codec.LearnedWriter("std_msgs/msg/Float32")
    for x in (1.5, 2.5, -3.0):
        assert f32.write({"data": x}) == codec.serialize("std_msgs/msg/Float32", {"data": x})
    assert f32.template is None and f32.learned == 0


def test_the_learned_writer_takes_other_sequence_lengths_through_serialize():
    typename = "std_msgs/msg/Float64MultiArray"
    w = codec.LearnedWriter(typename)

    def msg(data, dims=1):
        return {"layout": {"dim": [{"label": "x", "size": 3, "stride": 3}] * dims, "data_offset": 0}, "data": data}

    for m in (msg([1.0, 2.0, 3.0]), msg([1.0, 2.0, 3.0, 4.0]), msg([1.0, 2.0]), msg([1.0, 2.0, 3.0], 0),
              msg([4.0, 5.0, 6.0])):
        assert w.write(m) == codec.serialize(typename, m)
    assert (w.template.fast, w.template.slow) == (1, 3)


def test_the_learned_writer_of_the_markers_changes_only_their_sample_fields(stream_outputs):
    model, _, outs = stream_outputs
    w = codec.LearnedWriter(outputs.MARKERS_TYPE, variable=outputs.MARKER_SAMPLE_FIELDS)
    for out in outs:
        fields = outputs.marker_array(out, model.anatomy)
        assert w.write(fields) == codec.serialize(outputs.MARKERS_TYPE, fields)
    assert w.learned == 1 and w.template.fast == len(outs) - 1 and w.template.slow == 0
