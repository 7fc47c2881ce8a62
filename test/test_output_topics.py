"""``output_topics``: the per-sample topics the node publishes and ``bag process`` writes.

The validation of the parameter (one table entry, one check), the messages built for a subset
(only those), a node with a subset or none over real DDS (graph, messages, counters), a refused
value at start (in process and from the command line), and ``bag process`` with a subset (only
those connections, the same messages as with every topic, the same table).
"""

from __future__ import annotations

import csv
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from shoulder_ros import codec, outputs
from shoulder_ros.bag import ProcessOptions, process_bag
from shoulder_ros.model import ShoulderModel
from shoulder_ros.model.stream import DEFAULT_JOINT_NAMES, StabilityStream
from shoulder_ros.model.validation import ConfigError
from shoulder_ros.motions import builtin_motion
from shoulder_ros.runtime import PARAMS_BY_NAME, check_parameters, check_value, diagnostics_status

from node_harness import T0_NS, compare_fields, publish_all, reference, start, sweep
from ros_support import child_env

ALL = list(outputs.TOPICS)
FEW = ["glenohumeral/contact_force", "anterior_instability"]
MS = 1_000_000


# -- the parameter and its validation ----------------------------------------------------------
def test_the_parameter_is_one_read_only_string_array_defaulting_to_every_topic():
    spec = PARAMS_BY_NAME["output_topics"]
    assert spec.type == "string[]" and spec.read_only and spec.setting is None
    assert spec.default == ALL
    for topic in ALL:
        assert topic in spec.description, topic


@pytest.mark.parametrize("value", [ALL, FEW, ["stability"], [], list(reversed(ALL))])
def test_any_set_of_distinct_topic_names_is_accepted_as_given(value):
    assert check_parameters({"output_topics": value}) == {"output_topics": value}
    assert check_value("output_topics", tuple(value)) == value


@pytest.mark.parametrize("value, pattern", [
    (["glenohumeral/contact_force", "contact"], r"output_topics: unknown topic\(s\) 'contact' in "
                                                r"\['glenohumeral/contact_force', 'contact'\]; the per-sample "
                                                r"topics are glenohumeral/contact_force, .*, stability$"),
    (["/anterior_instability"], r"unknown topic\(s\) '/anterior_instability'.* \(names relative to the node "
                                r"namespace, without a leading /\)"),
    (["stability", "x", "y"], r"unknown topic\(s\) 'x', 'y'"),
    (["glenohumeral/markers"], r"unknown topic\(s\) 'glenohumeral/markers'"),
    (["stability", "anterior_instability", "stability"], r"output_topics: 'stability' given more than once in "
                                                         r"\['stability', 'anterior_instability', 'stability'\]"),
    ("stability", r"output_topics must be a list of strings, got 'stability'"),
    ([1, 2], r"output_topics must be a list of strings"),
    (None, r"output_topics must be a list of strings, got None"),
])
def test_a_bad_value_is_refused_naming_it_and_the_valid_names(value, pattern):
    with pytest.raises(ConfigError, match=pattern):
        check_parameters({"output_topics": value})


def test_an_empty_list_is_allowed_only_for_output_topics():
    assert check_parameters({"output_topics": []}) == {"output_topics": []}
    with pytest.raises(ConfigError, match="joint_names must be a list of strings"):
        check_parameters({"joint_names": []})


def test_bag_process_options_refuse_a_bad_value_with_the_same_message():
    with pytest.raises(ConfigError, match=r"unknown topic\(s\) 'contact_force'"):
        ProcessOptions(parameters={"output_topics": ["contact_force"]}).validated()


# -- the messages of a subset ------------------------------------------------------------------
def _outputs(n=40):
    model = ShoulderModel.from_config()
    stream = StabilityStream(model)
    q = sweep(n, 20.0, 80.0)
    outs = [stream.process(T0_NS + k * 10 * MS, list(DEFAULT_JOINT_NAMES), list(q[k]), []) for k in range(n)]
    return model, outs


def test_a_subset_builds_exactly_those_messages_equal_to_the_full_set():
    model, outs = _outputs()
    mode = model.settings.load_sharing_mode
    for o in outs[::7]:
        full = outputs.sample_messages(o, "glenoid", mode, model)
        assert [t for t, _, _ in full] == ALL
        for subset in (FEW, ["stability", "muscle_forces"], list(reversed(ALL)), ["muscle_forces"], []):
            got = outputs.sample_messages(o, "glenoid", mode, model, subset)
            assert [t for t, _, _ in got] == [t for t in ALL if t in subset]  # in the order of TOPICS
            assert got == [m for m in full if m[0] in subset]
        flag = outputs.sample_messages(o, "glenoid", mode, model, ["anterior_instability"])[0][2]["data"]
        assert flag is outputs.stability_estimate(o, {"stamp": {}, "frame_id": ""}, mode, model)["anterior_instability"]


def test_a_message_left_out_is_not_built(monkeypatch):
    model, outs = _outputs(5)

    def refuse(*args, **kwargs):
        raise AssertionError("the stability estimate was built")

    monkeypatch.setattr(outputs, "stability_estimate", refuse)
    monkeypatch.setattr(outputs, "muscle_forces_named", refuse)
    got = outputs.sample_messages(outs[-1], "glenoid", "paper", model, [t for t in ALL if t not in (
        "stability", "glenohumeral/muscle_forces")])
    assert [t for t, _, _ in got] == ALL[:4] + ["anterior_instability"]
    assert got[3][2]["data"] == [float(x) for x in outs[-1].result.muscle_forces]


def test_the_diagnostics_name_the_topics_published():
    stream = StabilityStream(ShoulderModel.from_config())
    common = dict(name="n", now_ns=0, last_input_ns=None, stale_timeout_ns=1, published=0, markers_published=0)

    def values(**kw):
        return {kv["key"]: kv["value"] for kv in diagnostics_status(stream, 0, **common, **kw)["status"][0]["values"]}

    assert values(output_topics=FEW)["output_topics"] == "glenohumeral/contact_force, anterior_instability"
    assert values(output_topics=[])["output_topics"] == "none"
    assert "output_topics" not in values()


# -- the node over DDS ---------------------------------------------------------------------------
def _published_by_node(node, name="stability_node", namespace="/"):
    """{topic: [types]} the graph reports for the node (rosout and parameter_events left out)."""
    return {t: list(ty) for t, ty in node.get_publisher_names_and_types_by_node(name, namespace)
            if t not in ("/rosout", "/parameter_events")}


def test_a_node_with_a_subset_publishes_exactly_those_topics(executor, ros_context, spin_until):
    node, feeder, pub, col = start(executor, ros_context, spin_until,
                                   {"output_topics": list(reversed(FEW)), "diagnostics_period_s": 0.1})
    graph = {}
    assert spin_until(executor, lambda: graph.update(_published_by_node(col.node)) or len(graph) >= 4, 10.0)
    assert graph == {"/glenohumeral/contact_force": ["geometry_msgs/msg/WrenchStamped"],
                     "/anterior_instability": ["std_msgs/msg/Bool"],
                     "/glenohumeral/markers": ["visualization_msgs/msg/MarkerArray"],
                     "/diagnostics": ["diagnostic_msgs/msg/DiagnosticArray"]}
    for topic in ALL:
        assert col.node.count_publishers("/" + topic) == (1 if topic in FEW else 0), topic
    assert list(node.get_parameter("output_topics").value) == list(reversed(FEW))

    # 30 samples at 100 Hz with three missing (lost from the stamp gaps)
    q = sweep(33, 20.0, 70.0)
    samples = [(T0_NS + k * 10 * MS, q[k], None, None) for k in range(33) if k not in (20, 21, 22)]
    publish_all(pub, samples)
    assert spin_until(executor, lambda: col.all_have(30, FEW), 20.0)
    spin_until(executor, lambda: False, 0.3)  # anything else in flight arrives
    for topic in ALL:
        assert col.count(topic) == (30 if topic in FEW else 0), topic
    assert col.count(outputs.MARKERS_TOPIC) >= 1
    stream, ref = reference(samples)
    mode = stream.model.settings.load_sharing_mode
    for k, out in enumerate(ref):
        for topic, _, fields in outputs.sample_messages(out, "glenoid", mode, stream.model, FEW):
            compare_fields(col.msgs[topic][k], fields)
    d = col.fresh_diagnostics(executor, spin_until, "/stability_node")
    assert d["output_topics"] == "glenohumeral/contact_force, anterior_instability"
    assert (d["received"], d["processed"], d["published_samples"], d["lost_from_stamp_gaps"]) == ("30", "30", "30", "3")
    assert d["expected_samples"] == "33" and d["output_errors"] == "0"


def test_a_node_with_no_per_sample_topic_keeps_markers_diagnostics_and_counters(executor, ros_context, spin_until):
    from rcl_interfaces.msg import ParameterType

    node, feeder, pub, col = start(executor, ros_context, spin_until,
                                   {"output_topics": [], "diagnostics_period_s": 0.1, "marker_rate_hz": 1000.0})
    assert node.get_parameter("output_topics").value == []
    described = node.describe_parameter("output_topics")
    assert described.type == ParameterType.PARAMETER_STRING_ARRAY and described.read_only
    assert described.additional_constraints.startswith("distinct names among glenohumeral/contact_force, ")
    graph = {}
    assert spin_until(executor, lambda: graph.update(_published_by_node(col.node)) or len(graph) >= 2, 10.0)
    assert set(graph) == {"/glenohumeral/markers", "/diagnostics"}
    q = sweep(20)
    publish_all(pub, [(T0_NS + k * 10 * MS, q[k], None, None) for k in range(20)])
    assert spin_until(executor, lambda: col.count(outputs.MARKERS_TOPIC) >= 20, 20.0)
    d = col.fresh_diagnostics(executor, spin_until, "/stability_node")
    assert d["output_topics"] == "none"
    assert (d["processed"], d["published_samples"], d["markers_published"]) == ("20", "20", "20")
    assert all(col.count(t) == 0 for t in ALL)


def test_a_bad_value_at_start_stops_the_node_with_the_message(ros_context):
    from rclpy.parameter import Parameter

    from shoulder_ros.node.stability_node import StabilityNode

    for value, fragment in ((["glenohumeral/contact_force", "flag"], "unknown topic(s) 'flag'"),
                            (["stability", "stability"], "'stability' given more than once")):
        with pytest.raises(ConfigError) as err:
            StabilityNode(context=ros_context, parameter_overrides=[Parameter("output_topics", value=value)])
        assert fragment in str(err.value), str(err.value)


def _run_node(args, tmp_path, name, seconds=None):
    """stability_node in its own process with ``--ros-args`` ``args``: (exit code or None, log)."""
    log = tmp_path / f"{name}.log"
    with open(log, "w") as f:
        proc = subprocess.Popen([sys.executable, "-m", "shoulder_ros.node.stability_node", "--ros-args", *args],
                                stdout=f, stderr=subprocess.STDOUT, env=child_env(), stdin=subprocess.DEVNULL)
        try:
            code = proc.wait(60.0 if seconds is None else seconds)
        except subprocess.TimeoutExpired:
            code = None
        if proc.poll() is None:
            proc.send_signal(2)
            proc.wait(15.0)
    return code, log.read_text()


def test_command_line_values_unknown_refused_and_empty_accepted(tmp_path, executor, ros_context, spin_until):
    code, log = _run_node(["-p", "output_topics:=[glenohumeral/contact_force, contact]"], tmp_path, "bad")
    assert code == 2, log
    assert re.search(r"cannot start: output_topics: unknown topic\(s\) 'contact' in .*the per-sample topics are "
                     r"glenohumeral/contact_force, ", log), log
    assert "Traceback" not in log

    # -p output_topics:=[] (rcl gives it no type): the node starts with no per-sample topic
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.node import Node

    ns = f"/t{os.getpid()}_empty"
    watcher = Node("watcher", namespace=ns, context=ros_context)
    executor.add_node(watcher)
    seen = []
    watcher.create_subscription(DiagnosticArray, "/diagnostics", lambda m: seen.extend(
        {kv.key: kv.value for kv in st.values} for st in m.status if st.name.startswith(ns + "/")), 10)
    log = tmp_path / "empty.log"
    with open(log, "w") as f:
        proc = subprocess.Popen([sys.executable, "-m", "shoulder_ros.node.stability_node", "--ros-args", "-r",
                                 f"__ns:={ns}", "-p", "output_topics:=[]", "-p", "diagnostics_period_s:=0.2"],
                                stdout=f, stderr=subprocess.STDOUT, env=child_env(), stdin=subprocess.DEVNULL)
        try:
            assert spin_until(executor, lambda: bool(seen), 60.0), log.read_text()
            assert seen[-1]["output_topics"] == "none"
            graph = {}
            assert spin_until(executor, lambda: graph.update(_published_by_node(watcher, namespace=ns)) or
                              len(graph) >= 2, 10.0)
            assert set(graph) == {f"{ns}/glenohumeral/markers", "/diagnostics"}, graph
        finally:
            proc.send_signal(2)
            assert proc.wait(15.0) == 0, log.read_text()
    assert "per-sample topics: none" in log.read_text()


# -- bag process ---------------------------------------------------------------------------------
def _write_bag(path, duration=1.0, rate_hz=100.0):
    from rosbags.rosbag2 import Writer

    t, q = builtin_motion("abduction_external_rotation", duration=duration, rate_hz=rate_hz)
    store = codec.typestore()
    with Writer(path, version=9) as w:
        js = w.add_connection("/joint_states", "sensor_msgs/msg/JointState", typestore=store)
        hl = w.add_connection("/hand_load", "std_msgs/msg/Float64", typestore=store)
        for k, (tk, qk) in enumerate(zip(t, q)):
            ns = T0_NS + int(round(tk * 1e9))
            if k % 10 == 0:
                w.write(hl, ns + 1, codec.serialize("std_msgs/msg/Float64", {"data": 0.1 * k / 10}, store))
            sec, nsec = divmod(ns, 1_000_000_000)
            w.write(js, ns + 2 * MS, codec.serialize("sensor_msgs/msg/JointState", {
                "header": {"stamp": {"sec": sec, "nanosec": nsec}, "frame_id": ""}, "name": list(DEFAULT_JOINT_NAMES),
                "position": [float(x) for x in qk], "velocity": []}, store))
    return Path(path)


def _read_bag(path) -> tuple[dict, dict]:
    """({topic: type}, {topic: [(log_ns, raw bytes)]})."""
    from rosbags.rosbag2 import Reader

    msgs = {}
    with Reader(path) as r:
        types = {c.topic: c.msgtype for c in r.connections}
        for conn, log_ns, raw in r.messages():
            msgs.setdefault(conn.topic, []).append((log_ns, bytes(raw)))
    return types, msgs


def _without_compute_time(raw):
    value = codec.plain(codec.deserialize(raw, "shoulder_msgs/msg/StabilityEstimate"))
    value.pop("compute_time")
    return value


def _diag_values(raw):
    d = codec.plain(codec.deserialize(raw, "diagnostic_msgs/msg/DiagnosticArray"))
    return {kv["key"]: kv["value"] for kv in d["status"][0]["values"]}


def _table(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    drop = [k for k, name in enumerate(rows[0]) if name.startswith("compute_time")]
    return [[v for k, v in enumerate(row) if k not in drop] for row in rows]


@pytest.mark.parametrize("batch", [True, False], ids=["chunks", "per-sample"])
def test_bag_process_writes_exactly_the_chosen_topics_with_the_same_messages(tmp_path, batch):
    inp = _write_bag(tmp_path / "in")
    full, part, none = tmp_path / "full", tmp_path / "part", tmp_path / "none"
    subset = ["stability", "glenohumeral/contact_force", "muscle_forces"]
    s_full = process_bag(inp, full, ProcessOptions(batch=batch, chunk_samples=32), csv=tmp_path / "full.csv")
    s_part = process_bag(inp, part, ProcessOptions(parameters={"output_topics": subset}, batch=batch,
                                                   chunk_samples=32), csv=tmp_path / "part.csv")
    process_bag(inp, none, ProcessOptions(parameters={"output_topics": []}, batch=batch, chunk_samples=32))
    types_full, msgs_full = _read_bag(full)
    types_part, msgs_part = _read_bag(part)
    types_none, msgs_none = _read_bag(none)
    inputs = {"/joint_states": "sensor_msgs/msg/JointState", "/hand_load": "std_msgs/msg/Float64"}
    rest = {"/glenohumeral/markers": outputs.MARKERS_TYPE, "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray"}
    assert types_full == {**inputs, **rest, **{"/" + t: ty for t, ty in outputs.TOPICS.items()}}
    assert types_part == {**inputs, **rest, **{"/" + t: outputs.TOPICS[t] for t in subset}}
    assert types_none == {**inputs, **rest}
    assert s_part.processed == s_full.processed == len(msgs_full["/joint_states"]) > 90
    assert s_part.written == {t: n for t, n in s_full.written.items() if t.lstrip("/") not in ALL or
                              t.lstrip("/") in subset}
    for topic in ("/glenohumeral/contact_force", "/muscle_forces", "/glenohumeral/markers",
                  "/joint_states", "/hand_load"):
        assert msgs_part[topic] == msgs_full[topic], topic
        assert msgs_none.get(topic, []) == (msgs_full[topic] if topic in inputs or "markers" in topic else []), topic
    assert [t for t, _ in msgs_part["/stability"]] == [t for t, _ in msgs_full["/stability"]]
    assert [_without_compute_time(r) for _, r in msgs_part["/stability"]] == [
        _without_compute_time(r) for _, r in msgs_full["/stability"]]
    # the counts and the lost-sample monitor are those of every topic; the diagnostics name the topics
    last_full, last_part = _diag_values(msgs_full["/diagnostics"][-1][1]), _diag_values(msgs_part["/diagnostics"][-1][1])
    assert last_part.pop("output_topics") == "glenohumeral/contact_force, muscle_forces, stability"
    assert last_full.pop("output_topics") == ", ".join(ALL)
    assert _diag_values(msgs_none["/diagnostics"][-1][1])["output_topics"] == "none"
    skip = {"compute_time_p50_ms", "compute_time_p99_ms", "source"}
    assert {k: v for k, v in last_part.items() if k not in skip} == {k: v for k, v in last_full.items() if k not in skip}
    # the table keeps every column
    assert _table(tmp_path / "part.csv") == _table(tmp_path / "full.csv")


def test_bag_process_command_line_takes_the_parameter(tmp_path, capsys):
    from shoulder_ros.cli import main as cli_main

    inp = _write_bag(tmp_path / "in", duration=0.3)
    params = tmp_path / "p.yaml"
    params.write_text("/**:\n  ros__parameters:\n    output_topics: [stability]\n")
    assert cli_main(["bag", "process", str(inp), "-o", str(tmp_path / "a"), "--params-file", str(params)]) == 0
    assert cli_main(["bag", "process", str(inp), "-o", str(tmp_path / "b"),
                     "--set", "output_topics=[anterior_instability]"]) == 0
    assert cli_main(["bag", "process", str(inp), "-o", str(tmp_path / "c"), "--set", "output_topics=[]"]) == 0
    capsys.readouterr()
    per_sample = {name: {t for t in _read_bag(tmp_path / name)[0] if t.lstrip("/") in ALL} for name in "abc"}
    assert per_sample == {"a": {"/stability"}, "b": {"/anterior_instability"}, "c": set()}
    code = cli_main(["bag", "process", str(inp), "-o", str(tmp_path / "d"), "--set", "output_topics=[stabilty]"])
    err = capsys.readouterr().err
    assert code == 2 and "output_topics: unknown topic(s) 'stabilty'" in err, err
    assert not (tmp_path / "d").exists()
