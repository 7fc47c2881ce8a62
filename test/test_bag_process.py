"""``bag process``: bags written here with rosbags, processed, read back and compared with the core.

The reference for every output is a direct :class:`StabilityStream` run fed the same messages
in the same order (the node's pipeline without ROS). Bags are written in both storages and both
metadata versions; bad samples, corrupt files and interrupted runs are exercised.
"""

from __future__ import annotations

import csv
import errno
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from shoulder_ros import codec, outputs
from shoulder_ros.bag import ProcessOptions, bag_info, process_bag
from shoulder_ros.bag.writer import TEMP_PREFIX, BagWriter
from shoulder_ros.cli import main as cli_main
from shoulder_ros.model import ShoulderModel
from shoulder_ros.model.core import Result
from shoulder_ros.model.stream import DEFAULT_JOINT_NAMES, REJECT_REASONS, Rejection, StabilityStream
from shoulder_ros.motions import builtin_motion
from shoulder_ros.table import write_csv

from ros_support import child_env

JS = "sensor_msgs/msg/JointState"
F64 = "std_msgs/msg/Float64"
WS = "geometry_msgs/msg/WrenchStamped"
ESTIMATE = "shoulder_msgs/msg/StabilityEstimate"
T0 = 1_700_000_000 * 1_000_000_000
MS = 1_000_000
PLANE, ELEV, AXIAL = DEFAULT_JOINT_NAMES


# -- writing and reading bags -----------------------------------------------------------------
def stamp(ns: int) -> dict:
    sec, nsec = divmod(int(ns), 1_000_000_000)
    return {"sec": sec, "nanosec": nsec}


def joint_state(stamp_ns, q, names=DEFAULT_JOINT_NAMES, velocity=()) -> dict:
    return {"header": {"stamp": stamp(stamp_ns), "frame_id": ""}, "name": list(names),
            "position": [float(x) for x in q], "velocity": [float(x) for x in velocity]}


def wrench(stamp_ns, force, torque=(0.0, 0.0, 0.0), frame="humerus") -> dict:
    return {"header": {"stamp": stamp(stamp_ns), "frame_id": frame},
            "wrench": {"force": dict(zip("xyz", map(float, force))), "torque": dict(zip("xyz", map(float, torque)))}}


def write_bag(path, records, *, storage="mcap", version=9, qos=None):
    """Write ``records`` [(topic, type, log_ns, fields dict or raw bytes)] with rosbags."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    store = codec.typestore()
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    with Writer(path, version=version, storage_plugin=plugin) as w:
        conns = {}
        for topic, typ, log_ns, payload in records:
            if (topic, typ) not in conns:
                conns[topic, typ] = w.add_connection(topic, typ, typestore=store,
                                                     offered_qos_profiles=(qos or {}).get(topic, ()))
            raw = payload if isinstance(payload, bytes) else codec.serialize(typ, payload, store, finite=False)
            w.write(conns[topic, typ], log_ns, raw)
    return Path(path)


def read_bag(path) -> dict:
    """topic -> [(log_ns, raw bytes)] in log-time order."""
    from rosbags.rosbag2 import Reader

    out = {}
    with Reader(path) as r:
        for conn, log_ns, raw in r.messages():
            out.setdefault(conn.topic, []).append((log_ns, bytes(raw)))
    return out


def decoded(path, topic, typ=ESTIMATE) -> list:
    return [(t, codec.plain(codec.deserialize(raw, typ))) for t, raw in read_bag(path).get(topic, [])]


def without_compute_time(est: dict) -> dict:
    return {k: v for k, v in est.items() if k != "compute_time"}


def direct_run(records, model=None):
    """Feed ``records`` to a StabilityStream exactly as the node (and bag process) do.

    Returns (stream, [(log_ns, StreamOutput)], rejected reasons of undecodable bytes).
    """
    model = ShoulderModel.from_config() if model is None else model
    s = StabilityStream(model)
    outs, undecodable = [], 0
    for topic, typ, log_ns, payload in sorted(records, key=lambda r: r[2]):
        if isinstance(payload, bytes):
            undecodable += topic == "/joint_states"
            continue
        if topic == "/joint_states":
            ns = payload["header"]["stamp"]["sec"] * 1_000_000_000 + payload["header"]["stamp"]["nanosec"]
            o = s.process(ns, payload["name"], payload["position"], payload["velocity"], receive_ns=log_ns,
                          monotonic_s=log_ns * 1e-9)
            if not isinstance(o, Rejection):
                outs.append((log_ns, o))
        elif topic == "/hand_load":
            s.add_hand_load(log_ns, payload["data"])
        elif topic == "/interaction_wrench":
            ns = payload["header"]["stamp"]["sec"] * 1_000_000_000 + payload["header"]["stamp"]["nanosec"]
            f, m = payload["wrench"]["force"], payload["wrench"]["torque"]
            s.add_wrench(ns or log_ns, payload["header"]["frame_id"], [f[a] for a in "xyz"], [m[a] for a in "xyz"])
    return s, outs, undecodable


def session(duration=2.0, rate_hz=100.0, velocities=True, extras=True):
    """A recorded session: the paper's motion, a hand load ramp, an interaction wrench, notes."""
    t, q = builtin_motion("abduction_external_rotation", duration=duration, rate_hz=rate_hz)
    qd = np.gradient(q, t, axis=0)
    records = []
    for k, (tk, qk) in enumerate(zip(t, q)):
        ns = T0 + int(round(tk * 1e9))
        records.append(("/joint_states", JS, ns + 2 * MS, joint_state(ns, qk, velocity=qd[k] if velocities else ())))
    if extras:
        for k in range(int(duration * 10)):
            records.append(("/hand_load", F64, T0 + k * 100 * MS + 1, {"data": 0.2 * k}))
        for k in range(int(duration * 20)):
            ns = T0 + k * 50 * MS + 3
            force = (2.0 * np.sin(k / 5), -5.0, 1.0)
            records.append(("/interaction_wrench", WS, ns, wrench(ns, force, (0.1, 0.0, 0.0))))
        for k in range(int(duration)):
            records.append(("/notes", "std_msgs/msg/String", T0 + k * 1000 * MS + 7, {"data": f"note {k}"}))
    return sorted(records, key=lambda r: r[2])


def temp_leftovers(folder) -> list:
    return [p.name for p in Path(folder).iterdir() if p.name.startswith(TEMP_PREFIX) or p.name.endswith(".part")]


def table_rows(path) -> list[dict]:
    """A per-sample table's rows without its wall-clock column (compute time differs between runs)."""
    with open(path, newline="", encoding="utf-8") as fh:
        return [{k: v for k, v in row.items() if k != "compute_time_us"} for row in csv.DictReader(fh)]


# -- round trips --------------------------------------------------------------------------------
@pytest.mark.parametrize("storage, version", [("mcap", 8), ("mcap", 9), ("sqlite3", 8), ("sqlite3", 9)])
def test_round_trip_matches_the_core(tmp_path, storage, version):
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

    zero = QosTime(0, 0)
    best_effort = Qos(QosHistory.KEEP_LAST, 5, QosReliability.BEST_EFFORT, QosDurability.VOLATILE, zero, zero,
                      QosLiveliness.AUTOMATIC, zero, False)
    records = session()
    inp = write_bag(tmp_path / "in", records, storage=storage, version=version, qos={"/joint_states": [best_effort]})
    out = tmp_path / "out"
    summary = process_bag(inp, out, ProcessOptions(storage=storage, version=version, batch=False))

    stream, ref, _ = direct_run(records)
    n_js = sum(r[0] == "/joint_states" for r in records)
    assert summary.joint.read == n_js == summary.processed == len(ref) == stream.stats.processed
    assert summary.rejected == 0
    assert summary.hand_load.accepted == summary.hand_load.read == 20
    assert summary.wrench.accepted == summary.wrench.read == 40
    assert summary.messages_read == len(records)

    # every per-sample output equals the core's, at the input's log time
    got = read_bag(out)
    for rel, typ in outputs.TOPICS.items():
        msgs = got["/" + rel]
        assert [t for t, _ in msgs] == [t for t, _ in ref], rel
        for (t, raw), (_, o) in zip(msgs, ref):
            expected = dict(outputs.sample_messages(o, "glenoid", stream.model.settings.load_sharing_mode, stream.model)[list(outputs.TOPICS).index(rel)][2])
            value = codec.plain(codec.deserialize(raw, typ))
            if typ == ESTIMATE:
                assert without_compute_time(value) == without_compute_time(expected)
                assert value["compute_time"] > 0
            else:
                assert value == expected, rel
    # the hand load and the wrench reached the model (they change the estimates)
    est = [e for _, e in decoded(out, "/stability")]
    assert est[-1]["hand_load"] == pytest.approx(3.8)
    assert any(o.wrench_applied for _, o in ref)

    # inputs copied byte for byte with their log times, types and QoS
    src = read_bag(inp)
    for topic in ("/joint_states", "/hand_load", "/interaction_wrench", "/notes"):
        assert got[topic] == src[topic], topic
    info = bag_info(out)
    assert info.storage == storage and info.version == version
    from rosbags.rosbag2 import Reader

    with Reader(out) as r:
        js = next(c for c in r.connections if c.topic == "/joint_states")
        assert js.ext.offered_qos_profiles == [best_effort]
        est_conn = next(c for c in r.connections if c.topic == "/stability")
        assert est_conn.msgtype == ESTIMATE and "float64 compute_time" in est_conn.msgdef.data

    # markers on a 30 Hz grid of sample stamps, diagnostics once per second of bag time
    markers = got["/glenohumeral/markers"]
    assert 29 * 2 <= len(markers) <= 31 * 2 + 1
    diags = decoded(out, "/diagnostics", outputs.DIAGNOSTICS_TYPE)
    first_log = records[0][2]
    ticks = [t for t, _ in diags]
    assert ticks[:2] == [first_log + 1_000_000_000, first_log + 2_000_000_000]
    final = {v["key"]: v["value"] for v in diags[-1][1]["status"][0]["values"]}
    assert final["processed"] == str(len(ref)) and final["received"] == str(n_js)
    assert diags[-1][1]["status"][0]["name"] == "/stability_node: glenohumeral stability"
    assert temp_leftovers(tmp_path) == []


def test_csv_is_the_table_of_the_core(tmp_path):
    records = session(duration=1.0, extras=False)
    inp = write_bag(tmp_path / "in", records)
    summary = process_bag(inp, tmp_path / "out", ProcessOptions(batch=False), csv=tmp_path / "table.csv")
    _, ref, _ = direct_run(records)
    assert summary.csv_rows == len(ref) == 101
    stamps = np.array([o.stamp_ns for _, o in ref])
    model = ShoulderModel.from_config()
    write_csv(tmp_path / "ref.csv", (stamps - stamps[0]) * 1e-9, Result.stack([o.result for _, o in ref]),
              muscle_names=model.muscle_names, group_names=model.group_names)
    with open(tmp_path / "table.csv") as f:
        got = list(csv.DictReader(f))
    with open(tmp_path / "ref.csv") as f:
        want = list(csv.DictReader(f))
    assert len(got) == len(want)
    for g, w in zip(got, want):
        assert {k: v for k, v in g.items() if k in w and k != "compute_time_us"} == \
            {k: v for k, v in w.items() if k != "compute_time_us"}
        assert g["stamp_ns"] == str(int(stamps[got.index(g)]))
    assert set(got[0]) - set(want[0]) == {"stamp_ns", "log_time_ns", "stamp_from_log_time", "settling",
                                          "wrench_applied"}


def test_chunked_csv_equals_one_table(tmp_path, monkeypatch):
    from shoulder_ros.bag import process as process_mod

    records = session(duration=1.0, extras=False)
    inp = write_bag(tmp_path / "in", records)
    process_bag(inp, tmp_path / "a", csv=tmp_path / "a.csv")
    monkeypatch.setattr(process_mod._CsvSink, "CHUNK", 7)
    process_bag(inp, tmp_path / "b", csv=tmp_path / "b.csv")

    assert table_rows(tmp_path / "a.csv") == table_rows(tmp_path / "b.csv")
    assert temp_leftovers(tmp_path) == []


def test_bare_mcap_file_and_node_parameters(tmp_path):
    """A storage file without metadata.yaml is a bag; node parameters change the pipeline."""
    records = session(duration=1.0, extras=False)
    inp = write_bag(tmp_path / "in", records)
    bare = tmp_path / "bare.mcap"
    shutil.copy(inp / "in.mcap", bare)
    params = {"threshold_deg": 5.0, "frame_id": "glenoid_r", "body_mass_kg": 80.0, "marker_rate_hz": 0.0}
    process_bag(bare, tmp_path / "out", ProcessOptions(parameters=params, namespace="/right", batch=False))
    model = ShoulderModel.from_config(None, threshold_deg=5.0, body_mass_kg=80.0)
    _, ref, _ = direct_run(records, model)
    est = decoded(tmp_path / "out", "/right/stability")
    assert [without_compute_time(e) for _, e in est] == [
        without_compute_time(outputs.stability_estimate(o, {"stamp": outputs.stamp_dict(o.stamp_ns),
                                                           "frame_id": "glenoid_r"},
                                                        model.settings.load_sharing_mode, model)) for _, o in ref]
    topics = read_bag(tmp_path / "out")
    assert "/right/glenohumeral/markers" not in topics and "/diagnostics" in topics


def test_a_topic_with_two_types_is_copied_faithfully(tmp_path):
    from rosbags.rosbag2 import Reader

    records = session(duration=0.2, extras=False)
    records += [("/mixed", "std_msgs/msg/String", T0 + 1, {"data": "a"}),
                ("/mixed", "std_msgs/msg/Bool", T0 + 2, {"data": True}),
                ("/mixed", "std_msgs/msg/String", T0 + 3, {"data": "b"})]
    inp = write_bag(tmp_path / "in", sorted(records, key=lambda r: r[2]))
    summary = process_bag(inp, tmp_path / "out")
    assert summary.written["/mixed"] == 3
    with Reader(tmp_path / "out") as r:
        got = [(c.msgtype, codec.plain(codec.deserialize(raw, c.msgtype))["data"])
               for c, _, raw in r.messages() if c.topic == "/mixed"]
    assert got == [("std_msgs/msg/String", "a"), ("std_msgs/msg/Bool", True), ("std_msgs/msg/String", "b")]


def test_recorded_outputs_are_kept_under_recorded(tmp_path):
    """A session recorded with the node running already has /stability: it is kept, renamed."""
    records = session(duration=0.5, extras=False)
    records.append(("/stability", ESTIMATE, T0 + 5 * MS, {"state": 2}))
    inp = write_bag(tmp_path / "in", sorted(records, key=lambda r: r[2]))
    summary = process_bag(inp, tmp_path / "out")
    got = read_bag(tmp_path / "out")
    assert summary.renamed == {"/stability": "/recorded/stability"}
    assert len(got["/recorded/stability"]) == 1 and len(got["/stability"]) == summary.processed == 51


# -- bad samples: counted, never lost -----------------------------------------------------------
def bad_session():
    """60 samples at 100 Hz with ten bad ones, a zero stamp, and bad auxiliary inputs."""
    t, q = builtin_motion("abduction", duration=0.59, rate_hz=100.0)
    recs = []
    for k, qk in enumerate(q):
        ns = T0 + k * 10 * MS
        log = ns + 1 * MS
        msg = joint_state(ns, qk)
        if k == 5:
            msg["position"][1] = float("nan")  # non_finite
        elif k == 8:
            msg = joint_state(ns, [qk[0], qk[2]], names=(PLANE, AXIAL))  # missing_joint
        elif k == 11:
            msg = joint_state(T0 + 10 * 10 * MS, qk)  # duplicate_stamp (same as k = 10)
        elif k == 14:
            msg = joint_state(T0 + 3 * 10 * MS, qk)  # out_of_order
        elif k == 17:
            msg = joint_state(ns, [], names=())  # empty
        elif k == 20:
            msg = joint_state(ns, qk[:2])  # length_mismatch (3 names, 2 positions)
        elif k == 23:
            msg = joint_state(ns, qk, velocity=(0.0, 0.0))  # length_mismatch (velocities)
        elif k == 26:
            msg = joint_state(ns, [qk[0], qk[1], qk[0], qk[2]], names=(PLANE, ELEV, PLANE, AXIAL))  # duplicate_joint
        elif k == 29:
            msg = joint_state(0, qk)  # zero stamp: the log time is used
        elif k == 32:
            msg = b"\x00\x01\x00\x00 not a joint state"  # undecodable
        elif k == 35:
            msg = joint_state(ns, qk, velocity=(0.0, float("inf"), 0.0))  # non_finite velocity
        recs.append(("/joint_states", JS, log, msg))
    recs += [("/hand_load", F64, T0 + 2 * MS, {"data": float("nan")}),
             ("/hand_load", F64, T0 + 3 * MS, {"data": -1.0}),
             ("/hand_load", F64, T0 + 4 * MS, {"data": 1.5}),
             ("/hand_load", F64, T0 + 6 * MS, b"\x00"),
             ("/interaction_wrench", WS, T0 + 7 * MS, wrench(T0 + 7 * MS, (1.0, 0.0, 0.0), frame="world")),
             ("/interaction_wrench", WS, T0 + 8 * MS, wrench(T0 + 8 * MS, (float("nan"), 0.0, 0.0))),
             ("/interaction_wrench", WS, T0 + 9 * MS, wrench(0, (1.0, 2.0, 0.0)))]
    return sorted(recs, key=lambda r: r[2])


EXPECTED_REJECTIONS = {"non_finite": 2, "missing_joint": 1, "duplicate_stamp": 1, "out_of_order": 1, "empty": 1,
                       "length_mismatch": 2, "duplicate_joint": 1, "undecodable": 1}


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_bad_samples_are_counted_per_reason(tmp_path, storage):
    records = bad_session()
    inp = write_bag(tmp_path / "in", records, storage=storage)
    summary = process_bag(inp, tmp_path / "out")
    j = summary.joint
    assert j.read == 60
    assert {k: v for k, v in j.rejected.items() if v} == EXPECTED_REJECTIONS
    assert j.read == j.accepted + j.rejected_total == 50 + 10
    stream, ref, undecodable = direct_run(records)
    assert undecodable == 1
    assert {k: v for k, v in stream.stats.rejected.items() if v} == \
        {k: v for k, v in EXPECTED_REJECTIONS.items() if k != "undecodable"}
    got = read_bag(tmp_path / "out")
    assert len(got["/stability"]) == len(got["/muscle_forces"]) == len(ref) == 50
    assert len(got["/joint_states"]) == 60  # every input message copied, bad ones too
    assert summary.zero_stamps == 1
    zero = [e for t, e in decoded(tmp_path / "out", "/stability") if t == T0 + 29 * 10 * MS + MS]
    assert outputs.stamp_dict(T0 + 29 * 10 * MS + MS) == zero[0]["header"]["stamp"]  # the log time
    h, w = summary.hand_load, summary.wrench
    assert (h.read, h.accepted) == (4, 1) and {k: v for k, v in h.rejected.items() if v} == \
        {"hand_load_non_finite": 1, "hand_load_negative": 1, "undecodable": 1}
    assert (w.read, w.accepted) == (3, 1) and {k: v for k, v in w.rejected.items() if v} == \
        {"wrench_wrong_frame": 1, "wrench_non_finite": 1}
    final = {v["key"]: v["value"] for v in
             decoded(tmp_path / "out", "/diagnostics", outputs.DIAGNOSTICS_TYPE)[-1][1]["status"][0]["values"]}
    assert final["rejected_non_finite"] == "2" and final["rejected_length_mismatch"] == "2"
    assert final["processed"] == "50" and final["received"] == "59"  # the undecodable one never reached it
    for est in (e for _, e in decoded(tmp_path / "out", "/stability")):
        assert all(np.isfinite(x) for x in est["muscle_forces"])


SAMPLE_KINDS = ("good", "nan", "missing", "duplicate_stamp", "backwards", "empty", "garbage", "zero_stamp")


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.sampled_from(SAMPLE_KINDS), min_size=1, max_size=25))
def test_counts_add_up_for_any_sequence(kinds):
    recs = []
    for k, kind in enumerate(kinds):
        ns = T0 + (k + 1) * 10 * MS
        q = (0.1, 0.4 + 0.01 * k, -0.1)
        msg = {"good": joint_state(ns, q), "nan": joint_state(ns, (0.1, float("nan"), 0.0)),
               "missing": joint_state(ns, q[:2], names=(PLANE, ELEV)),
               "duplicate_stamp": joint_state(ns - 10 * MS, q), "backwards": joint_state(ns - 25 * MS, q),
               "empty": joint_state(ns, [], names=()), "garbage": b"\x00\x01\x00\x00\xff",
               "zero_stamp": joint_state(0, q)}[kind]
        recs.append(("/joint_states", JS, ns, msg))
    with tempfile.TemporaryDirectory() as tmp:
        inp = write_bag(Path(tmp) / "in", recs)
        stream, ref, undecodable = direct_run(recs)
        if not ref:  # every sample rejected: a failure naming the reasons, and no output
            from shoulder_ros.bag.errors import BagError

            with pytest.raises(BagError, match=rf"all {len(kinds)} rejected \(100 %\)"):
                process_bag(inp, Path(tmp) / "out")
            assert not (Path(tmp) / "out").exists()
            return
        summary = process_bag(inp, Path(tmp) / "out")
        got = read_bag(Path(tmp) / "out")
    j = summary.joint
    assert j.read == len(kinds) == j.accepted + j.rejected_total
    assert j.accepted == len(ref) == len(got.get("/stability", []))
    assert j.rejected["undecodable"] == undecodable == kinds.count("garbage")
    assert {r: j.rejected[r] for r in REJECT_REASONS} == stream.stats.rejected


# -- errors: one line, non-zero exit, nothing left behind ----------------------------------------
def run_cli(capsys, *argv):
    code = cli_main(["bag", *map(str, argv)])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def good_bag(tmp_path, name="in", storage="mcap", duration=0.3):
    return write_bag(tmp_path / name, session(duration=duration, extras=False), storage=storage)


def truncate(path: Path, keep: float = 0.5):
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * keep)])


@pytest.mark.parametrize("damage, fragment", [
    ("missing", "does not exist"),
    ("not_a_bag", "is neither a bag nor a folder holding bags"),
    ("truncated_mcap", "is unreadable (corrupt or truncated?)"),
    ("empty_mcap", "is unreadable (corrupt or truncated?)"),
    ("garbage_db3", "is unreadable (corrupt or truncated?)"),
    ("truncated_db3", "is unreadable (corrupt or truncated?)"),
    ("storage_file_missing", "is unreadable (corrupt or truncated?)"),
])
def test_missing_or_corrupt_bag_gives_the_documented_error(tmp_path, capsys, damage, fragment):
    storage = "sqlite3" if "db3" in damage else "mcap"
    bag = tmp_path / "in"
    if damage == "missing":
        bag = tmp_path / "nothing_here"
    elif damage == "not_a_bag":
        bag.mkdir()
        (bag / "notes.txt").write_text("hello")
    else:
        good_bag(tmp_path, storage=storage)
        storage_file = bag / ("in.mcap" if storage == "mcap" else "in.db3")
        if damage.startswith("truncated"):
            truncate(storage_file)
        elif damage == "empty_mcap":
            storage_file.write_bytes(b"")
        elif damage == "garbage_db3":
            storage_file.write_bytes(b"SQLite format 3\x00" + b"\x17" * 4000)
        elif damage == "bad_metadata":
            (bag / "metadata.yaml").write_text("rosbag2_bagfile_information: [unclosed\n")
        elif damage == "storage_file_missing":
            storage_file.unlink()
    code, out, err = run_cli(capsys, "process", bag, "-o", tmp_path / "out")
    assert code == 1
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("shoulder-stability bag process: error: ")
    assert fragment in lines[0] and str(bag) in lines[0]
    assert not (tmp_path / "out").exists() and temp_leftovers(tmp_path) == []


def test_missing_topic_and_wrong_types(tmp_path, capsys):
    bag = good_bag(tmp_path)
    code, _, err = run_cli(capsys, "process", bag, "-o", tmp_path / "out", "--topic", "/arm/joint_states")
    assert code == 1 and "topic /arm/joint_states not found in bag" in err and "/joint_states" in err
    wrong = write_bag(tmp_path / "wrong", [("/joint_states", "std_msgs/msg/String", T0, {"data": "x"})])
    code, _, err = run_cli(capsys, "process", wrong, "-o", tmp_path / "out")
    assert code == 1 and "has type std_msgs/msg/String, expected sensor_msgs/msg/JointState" in err
    hand = write_bag(tmp_path / "hand", session(0.2, extras=False) + [("/hand_load", "std_msgs/msg/Float32", T0,
                                                                       {"data": 1.0})])
    code, _, err = run_cli(capsys, "process", hand, "-o", tmp_path / "out")
    assert code == 1 and "topic /hand_load" in err and "expected std_msgs/msg/Float64" in err
    assert not (tmp_path / "out").exists() and temp_leftovers(tmp_path) == []


def test_existing_output_needs_overwrite(tmp_path, capsys):
    bag = good_bag(tmp_path)
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("previous results")
    code, _, err = run_cli(capsys, "process", bag, "-o", out)
    assert code == 1 and "exists already (use --overwrite" in err
    assert (out / "keep.txt").read_text() == "previous results"
    (tmp_path / "t.csv").write_text("old")
    code, _, err = run_cli(capsys, "process", bag, "-o", tmp_path / "out2", "--csv", tmp_path / "t.csv")
    assert code == 1 and "t.csv exists already" in err and not (tmp_path / "out2").exists()
    code, out_text, _ = run_cli(capsys, "process", bag, "-o", out, "--csv", tmp_path / "t.csv", "--overwrite")
    assert code == 0 and "/joint_states: 31 read = 31 processed + 0 rejected" in out_text
    assert not (out / "keep.txt").exists() and bag_info(out).topic("/stability").count == 31
    assert (tmp_path / "t.csv").read_text().startswith("time_s,")
    assert temp_leftovers(tmp_path) == []


def test_output_location_errors(tmp_path, capsys):
    bag = good_bag(tmp_path)
    code, _, err = run_cli(capsys, "process", bag, "-o", tmp_path / "no" / "such" / "folder" / "out")
    assert code == 1 and "folder" in err and "does not exist" in err
    code, _, err = run_cli(capsys, "process", bag, "-o", "/sys/shoulder_out")
    assert code == 1 and ("permission denied" in err or "read-only" in err)
    code, _, err = run_cli(capsys, "process", bag, "-o", bag / "inside")
    assert code == 1 and "must not be the input bag" in err


def test_disk_full_leaves_nothing(tmp_path, capsys, monkeypatch):
    bag = good_bag(tmp_path, duration=1.0)
    calls = {"n": 0}
    import shoulder_ros.bag.writer as writer_module

    real = writer_module.write_messages

    def failing(writer, items):  # the device fills after 200 messages
        items = list(items)
        calls["n"] += len(items)
        if calls["n"] > 200:
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(writer, items)

    monkeypatch.setattr(writer_module, "write_messages", failing)
    code, _, err = run_cli(capsys, "process", bag, "-o", tmp_path / "out", "--csv", tmp_path / "t.csv")
    assert code == 1 and "no space left on the device writing" in err
    assert not (tmp_path / "out").exists() and not (tmp_path / "t.csv").exists()
    assert temp_leftovers(tmp_path) == []


def test_stop_request_mid_run_leaves_nothing(tmp_path):
    bag = good_bag(tmp_path, duration=1.0)
    seen = {"n": 0}

    def should_stop():
        seen["n"] += 1
        return seen["n"] > 40

    with pytest.raises(KeyboardInterrupt):
        process_bag(bag, tmp_path / "out", csv=tmp_path / "t.csv", should_stop=should_stop)
    assert not (tmp_path / "out").exists() and not (tmp_path / "t.csv").exists()
    assert temp_leftovers(tmp_path) == []


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_signal_during_processing_leaves_no_partial_output(tmp_path, sig):
    bag = write_bag(tmp_path / "long", session(duration=30.0, rate_hz=1000.0, extras=False))
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "shoulder_ros.cli", "bag", "process", str(bag), "-o", str(out),
                             "--csv", str(tmp_path / "t.csv")],
                            env=child_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:  # wait until it is writing its temporary output
            if any(tmp_path.glob(TEMP_PREFIX + "*/out/out.mcap")):
                break
            assert proc.poll() is None, proc.communicate()
            time.sleep(0.05)
        time.sleep(0.3)
        assert proc.poll() is None, "finished before the signal: make the bag longer"
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err
    assert "interrupted; nothing written to" in err
    assert not out.exists() and not (tmp_path / "t.csv").exists() and temp_leftovers(tmp_path) == []




def test_progress_of_one_bag_is_a_bar_when_asked_and_nothing_otherwise(tmp_path, capsys):
    bag = good_bag(tmp_path, duration=1.0)
    total = bag_info(bag).message_count
    code, _, err = run_cli(capsys, "process", bag, "-o", tmp_path / "a", "--progress")
    assert code == 0 and f"{bag.name}:" in err and f"/{total}" in err and "msg" in err, err
    code, _, err = run_cli(capsys, "process", bag, "-o", tmp_path / "b")  # stderr is not a terminal
    assert code == 0 and f"/{total}" not in err and "msg/s" not in err, err


#: a child that runs ``bag process`` and, once messages are being processed, sends itself SIGTERM
#: from inside a ctypes callback: the handler's KeyboardInterrupt is printed and dropped there, as
#: when the signal lands while numba's compiler calls back into Python (a CI run saw exactly this)
SWALLOWED_SIGNAL_CHILD = """
import ctypes, os, signal, sys
from shoulder_ros.bag import process
from shoulder_ros.cli import main

real = process.read_messages

def read_messages(*args, **kwargs):
    for n, item in enumerate(real(*args, **kwargs)):
        if n == 200:
            def callback():
                os.kill(os.getpid(), signal.SIGTERM)
                sum(range(10000))  # the handler runs here, inside the callback
            ctypes.CFUNCTYPE(None)(callback)()
            print("signal swallowed at message", n, file=sys.stderr)
        yield item

process.read_messages = read_messages
sys.exit(main(sys.argv[1:]))
"""


def test_a_signal_whose_interrupt_is_swallowed_still_stops_the_run(tmp_path):
    bag = write_bag(tmp_path / "long", session(duration=10.0, rate_hz=1000.0, extras=False))
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-c", SWALLOWED_SIGNAL_CHILD, "bag", "process", str(bag), "-o", str(out),
                           "--csv", str(tmp_path / "t.csv"), "--progress"],
                          env=child_env(), capture_output=True, text=True, timeout=300)
    assert "Exception ignored on calling ctypes callback" in proc.stderr  # the interrupt was lost there
    assert "signal swallowed at message 200" in proc.stderr
    assert proc.returncode == 130, proc.stderr
    assert "interrupted; nothing written to" in proc.stderr
    assert not out.exists() and not (tmp_path / "t.csv").exists() and temp_leftovers(tmp_path) == []


# -- several bags -----------------------------------------------------------------------------
def test_folder_of_bags_in_parallel(tmp_path, capsys):
    folder = tmp_path / "sessions"
    folder.mkdir()
    a = write_bag(folder / "a", session(duration=0.5, extras=False), storage="mcap")
    b = write_bag(folder / "b", bad_session(), storage="sqlite3")
    broken = write_bag(folder / "c", session(duration=0.5, extras=False))
    truncate(broken / "c.mcap")
    out = tmp_path / "results"
    code, text, err = run_cli(capsys, "process", folder, "-o", out, "--csv", tmp_path / "tables", "--jobs", "2")
    assert code == 1
    assert "bag " + str(broken) + " is unreadable" in err and "2 of 3 bags processed, 1 failed" in err
    assert sorted(p.name for p in out.iterdir()) == ["a", "b", "summary.csv"]
    assert sorted(p.name for p in (tmp_path / "tables").iterdir()) == ["a.csv", "b.csv"]
    assert "/joint_states: 60 read = 50 processed + 10 rejected" in text
    # the workers' results equal an in-process run of the same bag
    for name, src in (("a", a), ("b", b)):
        process_bag(src, tmp_path / f"single_{name}")
        par = [without_compute_time(e) for _, e in decoded(out / name, "/stability")]
        one = [without_compute_time(e) for _, e in decoded(tmp_path / f"single_{name}", "/stability")]
        assert par == one and len(par) in (51, 50)
    assert temp_leftovers(out) == [] and temp_leftovers(tmp_path) == []


def test_several_inputs_name_collision_and_json(tmp_path, capsys):
    import json

    (tmp_path / "x").mkdir()
    (tmp_path / "y").mkdir()
    good_bag(tmp_path / "x", name="s")
    good_bag(tmp_path / "y", name="s")
    code, _, err = run_cli(capsys, "process", tmp_path / "x" / "s", tmp_path / "y" / "s", "-o", tmp_path / "o")
    assert code == 1 and "several input bags are named s" in err and not (tmp_path / "o").exists()
    code, text, _ = run_cli(capsys, "process", tmp_path / "x" / "s", "-o", tmp_path / "o1", "--json")
    assert code == 0
    data = json.loads(text)
    assert data[0]["processed"] == 31 and data[0]["joint"]["read"] == 31 and data[0]["rejected"] == 0


def test_option_values_are_validated(tmp_path, capsys):
    bag = good_bag(tmp_path)
    for argv, fragment in ((["--set", "nonsense=1"], "unknown stability_node parameter(s) 'nonsense'"),
                           (["--set", "body_mass_kg=-3.0"], "body_mass_kg"),
                           (["--marker-rate", "-1"], "marker_rate_hz"),
                           (["--joint-names", "a", "a", "b"], "joint_names must be three distinct"),
                           (["--topic", "bad topic"], "must be a ROS topic name"),
                           (["--hand-load-topic", "/joint_states"], "three different topics"),
                           (["--params-file", tmp_path / "none.yaml"], "cannot read parameters file"),
                           (["--config", tmp_path / "none.yaml"], "does not exist"),
                           (["--jobs", "0"], "--jobs must be a positive integer")):
        code, _, err = run_cli(capsys, "process", bag, "-o", tmp_path / "out", *argv)
        assert code == 2 and fragment in err, (argv, err)
        assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()


def test_params_file_of_the_node_is_used(tmp_path):
    from shoulder_ros.node.params import node_parameters_from_file

    params = tmp_path / "p.yaml"
    params.write_text("/**/stability_node:\n  ros__parameters:\n    threshold_deg: 12.5\n    frame_id: gl\n")
    bag = good_bag(tmp_path)
    code = cli_main(["bag", "process", str(bag), "-o", str(tmp_path / "out"), "--params-file", str(params)])
    assert code == 0
    assert node_parameters_from_file(params) == {"threshold_deg": 12.5, "frame_id": "gl"}
    model = ShoulderModel.from_config(None, threshold_deg=12.5)
    _, ref, _ = direct_run(session(duration=0.3, extras=False), model)
    est = [e for _, e in decoded(tmp_path / "out", "/stability")]
    assert [e["state"] for e in est] == [int(o.result.state) for _, o in ref]
    assert {e["header"]["frame_id"] for e in est} == {"gl"}


def test_from_motion_and_info_commands(tmp_path, capsys):
    code, _, err = run_cli(capsys, "from-motion", tmp_path / "m", "--duration", "1", "--rate", "50",
                           "--storage", "sqlite3")
    assert code == 0 and "wrote 51 JointState samples" in err
    code, text, _ = run_cli(capsys, "info", tmp_path / "m")
    assert code == 0 and "sqlite3 (metadata version 8)" in text
    assert "/joint_states  sensor_msgs/msg/JointState  51 msgs" in text
    code, _, err = run_cli(capsys, "info", tmp_path / "nothing")
    assert code == 1 and "does not exist" in err
    code, _, err = run_cli(capsys, "from-motion", tmp_path / "m")
    assert code == 1 and "exists already" in err


def test_parallel_run_interrupted_leaves_nothing(tmp_path):
    folder = tmp_path / "sessions"
    folder.mkdir()
    for name in ("a", "b"):
        write_bag(folder / name, session(duration=30.0, extras=False))
    out = tmp_path / "results"
    proc = subprocess.Popen([sys.executable, "-m", "shoulder_ros.cli", "bag", "process", str(folder), "-o", str(out),
                             "--csv", str(tmp_path / "tables"), "--jobs", "2"],
                            env=child_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60
        while not any(out.glob(TEMP_PREFIX + "*/*/*.mcap")) and time.monotonic() < deadline:
            assert proc.poll() is None, proc.communicate()
            time.sleep(0.05)
        time.sleep(0.3)
        assert proc.poll() is None, "finished before the signal: make the bags longer"
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err
    assert "interrupted; unfinished bags left no output" in err
    assert not out.exists() or list(out.iterdir()) == []
    assert not (tmp_path / "tables").exists() or list((tmp_path / "tables").iterdir()) == []


def test_every_sample_rejected_is_a_failure_with_the_reason_and_no_output(tmp_path, capsys):
    """All samples rejected exited 0 (e.g. --joint-names a b c): now exit 1, the reason, the share."""
    recs = [("/joint_states", JS, T0 + k * MS, joint_state(T0 + k * MS, (0.0, float("nan"), 0.0))) for k in range(5)]
    bag = write_bag(tmp_path / "in", recs)
    code, text, err = run_cli(capsys, "process", bag, "-o", tmp_path / "out", "--csv", tmp_path / "t.csv")
    assert code == 1 and text == ""
    assert "no sample of /joint_states in " in err and "all 5 rejected (100 %): non_finite 5 (first: positions" in err
    assert not (tmp_path / "out").exists() and not (tmp_path / "t.csv").exists()
    good = good_bag(tmp_path, "good")
    code, _, err = run_cli(capsys, "process", good, "-o", tmp_path / "out2", "--joint-names", "a", "b", "c")
    assert code == 1 and len(err.strip().splitlines()) == 1
    assert "all 31 rejected (100 %): missing_joint 31 (first: missing 'a', 'b', 'c')" in err
    assert "the joint names looked for are a, b, c (--joint-names" in err
    assert not (tmp_path / "out2").exists() and temp_leftovers(tmp_path) == []


def test_the_share_rejected_is_reported(tmp_path, capsys):
    recs = session(duration=0.3, extras=False)
    recs[5] = ("/joint_states", JS, recs[5][2], joint_state(T0 + 50 * MS, (0.0, float("nan"), 0.0)))
    bag = write_bag(tmp_path / "in", recs)
    code, text, _ = run_cli(capsys, "process", bag, "-o", tmp_path / "out")
    assert code == 0
    assert "/joint_states: 31 read = 30 processed + 1 rejected (3.2 %): non_finite 1" in text


def test_rejected_samples_are_not_also_lost_and_pauses_are_not_loss(tmp_path):
    """A bag with 40 bad samples among 500 said "40 samples lost before recording"; two sessions
    14 s apart in one bag counted the pause as lost samples."""
    recs = []
    for k in range(500):
        ns = T0 + k * 10 * MS
        q = (0.1, float("nan"), 0.0) if k % 12 == 5 and k > 20 else (0.1, 0.5 + 0.001 * k, -0.1)
        recs.append(("/joint_states", JS, ns, joint_state(ns, q)))
    for k in range(300):
        ns = T0 + 499 * 10 * MS + 14_000 * MS + k * 10 * MS
        recs.append(("/joint_states", JS, ns, joint_state(ns, (0.1, 0.5, -0.1 + 0.001 * k))))
    summary = process_bag(write_bag(tmp_path / "in", recs), tmp_path / "out")
    j = summary.joint
    assert j.rejected_total == 40 and j.read == 800 == j.accepted + j.rejected_total
    assert summary.lost_from_stamp_gaps == 0 and summary.pauses == 1
    final = {v["key"]: v["value"] for v in
             decoded(tmp_path / "out", "/diagnostics", outputs.DIAGNOSTICS_TYPE)[-1][1]["status"][0]["values"]}
    assert final["lost_from_stamp_gaps"] == "0" and final["pauses"] == "1" and final["expected_samples"] == "800"
    assert "0 samples lost before recording (stamp gaps), 1 pauses between sessions" in "\n".join(summary.lines())


@pytest.mark.parametrize("text, fragment", [
    ("threshold_deg: 3", "threshold_deg must be a double (write 3.0"),
    ("gravity_direction: [0, -1, 0]", "gravity_direction must be a list of doubles"),
    ("queue_depth: 2.5", "queue_depth must be an integer"),
    ("lock_stability_settings: 'yes'", "lock_stability_settings must be true or false"),
    ("thresold_deg: 1.0", "unknown stability_node parameter(s) 'thresold_deg'"),
    ("threshold_deg: 120.0", "threshold_deg (in parameters) must be <= 90"),
    ("preset: nope", "preset must be one of default, paper"),
])
def test_the_parameters_the_node_refuses_are_refused_by_bag_process(tmp_path, capsys, text, fragment):
    """bag process accepted threshold_deg: 3, which the node refuses at start: one validation.
    (The node's side of the same cases: test_robust_config.py.)"""
    params = tmp_path / "p.yaml"
    params.write_text("/**:\n  ros__parameters:\n    " + text + "\n")
    code, _, err = run_cli(capsys, "process", good_bag(tmp_path), "-o", tmp_path / "out", "--params-file", params)
    assert code == 2 and fragment in err, err
    assert not (tmp_path / "out").exists()


def test_preset_option_uses_the_named_model_file(tmp_path, capsys):
    bag = good_bag(tmp_path)
    code, _, _ = run_cli(capsys, "process", bag, "-o", tmp_path / "out", "--preset", "paper")
    assert code == 0
    model = ShoulderModel.from_config(preset="paper")
    _, ref, _ = direct_run(session(duration=0.3, extras=False), model)
    got = [codec.plain(codec.deserialize(raw, "std_msgs/msg/Float64MultiArray"))["data"]
           for _, raw in read_bag(tmp_path / "out")["/muscle_forces"]]
    np.testing.assert_allclose(got, [o.result.muscle_forces for _, o in ref], rtol=0, atol=1e-9)
    code, _, err = run_cli(capsys, "process", bag, "-o", tmp_path / "out3", "--preset", "paper",
                           "--config", ShoulderModel.__module__ and str(Path(__file__).parent.parent / "config" /
                                                                        "model.yaml"))
    assert code == 2 and "give either model_config" in err


def test_temporary_folders_of_killed_runs_are_removed_by_the_next_run(tmp_path):
    import os
    import subprocess
    import sys

    from shoulder_ros.bag.writer import TEMP_PREFIX, AtomicOutput

    # a folder left by a process that no longer exists, and one of a live process
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    stale = tmp_path / f"{TEMP_PREFIX}{int(dead.stdout)}-abc"
    (stale / "out").mkdir(parents=True)
    live = tmp_path / f"{TEMP_PREFIX}{os.getpid()}-def"
    live.mkdir()
    with AtomicOutput(tmp_path / "result") as out:
        out.path.mkdir()
        out.commit()
    assert not stale.exists() and live.exists() and (tmp_path / "result").is_dir()


# -- files without a footer, damaged chunks --------------------------------------------------------
def chunked_bag(path, n=400, every=40):
    """A bag of ``n`` JointState samples at 100 Hz written in chunks of ``every`` messages, closed."""
    store = codec.typestore()
    w = BagWriter(path, store=store).open()
    w.add_topic("/joint_states", JS)
    for k in range(n):
        ns = T0 + k * 10 * MS
        w.write("/joint_states", ns, codec.serialize(JS, joint_state(ns, (0.1, 0.4 + 0.002 * k, -0.1)), store))
        if k % every == every - 1:
            w.flush()
    w.close()
    return Path(path)


@pytest.mark.parametrize("cut", [0.31, 0.62, 0.97])
def test_a_file_without_footer_is_read_up_to_its_last_complete_chunk(tmp_path, capsys, cut):
    """A killed writer leaves no footer ("File end magic is invalid" refused the whole file)."""
    from shoulder_ros.bag.recover import scan_mcap

    bag = chunked_bag(tmp_path / "in")
    storage = bag / "in.mcap"
    data = storage.read_bytes()
    storage.write_bytes(data[:int(len(data) * cut)])
    (bag / "metadata.yaml").unlink()  # as a recorder killed before closing leaves it
    scan = scan_mcap(storage)
    assert not scan.damaged and scan.message_count == 40 * len(scan.chunks) > 0
    code, text, _ = run_cli(capsys, "info", bag)
    assert code == 0 and f"messages:  {scan.message_count}" in text
    assert "recovered: in.mcap: recovered" in text and "complete chunks" in text
    code, text, err = run_cli(capsys, "process", bag, "-o", tmp_path / "out")
    assert code == 0, err
    assert f"/joint_states: {scan.message_count} read = {scan.message_count} processed" in text
    assert "input in.mcap: recovered" in text
    assert len(read_bag(tmp_path / "out")["/stability"]) == scan.message_count


def test_a_damaged_chunk_is_named_and_skip_corrupt_processes_the_rest(tmp_path, capsys):
    """200 bytes flipped failed the whole file with "Python int too large to convert to C ssize_t"."""
    bag = chunked_bag(tmp_path / "in")
    storage = bag / "in.mcap"
    data = bytearray(storage.read_bytes())
    off = len(data) // 3
    for i in range(200):
        data[off + i] ^= 0xFF
    storage.write_bytes(bytes(data))
    code, text, err = run_cli(capsys, "process", bag, "-o", tmp_path / "out")
    assert code == 1 and text == "" and len(err.strip().splitlines()) == 1
    assert f"bag {bag} is corrupt: in.mcap: " in err and "1 damaged: chunk " in err and " at byte " in err
    assert "--skip-corrupt reads the readable chunks" in err and not (tmp_path / "out").exists()
    m = __import__("re").search(r"(\d+) complete chunks \((\d+) messages\) readable", err)
    readable = int(m.group(2))
    assert 400 - 2 * 40 <= readable < 400
    code, text, err = run_cli(capsys, "process", bag, "-o", tmp_path / "out", "--skip-corrupt")
    assert code == 0, err
    assert f"/joint_states: {readable} read = {readable} processed" in text and "1 damaged: chunk" in text
    got = read_bag(tmp_path / "out")
    assert len(got["/stability"]) == readable and len(got["/joint_states"]) == readable
    code, text, _ = run_cli(capsys, "info", bag, "--skip-corrupt")
    assert code == 0 and f"messages:  {readable}" in text


def test_random_damage_never_crashes_the_scan_and_counts_add_up(tmp_path):
    from shoulder_ros.bag.recover import RecoveredReader, scan_mcap

    bag = chunked_bag(tmp_path / "in", n=200, every=20)
    clean = (bag / "in.mcap").read_bytes()
    rng = np.random.default_rng(7)
    for trial in range(25):
        data = bytearray(clean)
        for _ in range(int(rng.integers(1, 4))):
            off, n = int(rng.integers(8, len(data) - 1)), int(rng.integers(1, 300))
            for i in range(off, min(off + n, len(data))):
                data[i] = int(rng.integers(0, 256))
        f = tmp_path / f"t{trial}.mcap"
        f.write_bytes(bytes(data[:int(rng.integers(len(data) // 2, len(data) + 1))]))
        scan = scan_mcap(f)
        reader = RecoveredReader(scan)
        got = list(reader.messages())
        assert len(got) == reader.message_count <= 200
        assert [t for _, t, _ in got] == sorted(t for _, t, _ in got)
        # rosbags writes chunks without a checksum: bytes changed inside a message's data are found
        # only by decoding it (bag process counts it undecodable or rejects it), never by the scan
        assert all(c.topic == "/joint_states" for c, _, _ in got)


def test_bag_info_shows_iso_8601_start_end_and_duration(tmp_path, capsys):
    bag = write_bag(tmp_path / "in", [("/joint_states", JS, T0 + k * 10 * MS, joint_state(T0 + k * 10 * MS, (0.1, 0.5, 0.0)))
                                      for k in range(6)] + [("/joint_states", JS, T0 + 3_723_250 * MS,
                                                             joint_state(T0 + 3_723_250 * MS, (0.1, 0.5, 0.0)))])
    code, text, _ = run_cli(capsys, "info", bag)
    assert code == 0
    assert "start:     2023-11-14T22:13:20.000000000Z (1700000000.000000000 s, log time)" in text
    assert "end:       2023-11-14T23:15:23.250000000Z (1700003723.250000000 s, log time)" in text
    assert "duration:  3723.250 s (PT1H2M3.25S)" in text
    code, text, _ = run_cli(capsys, "info", bag, "--json")
    info = __import__("json").loads(text)[0]
    assert info["start"] == "2023-11-14T22:13:20.000000000Z" and info["end"].startswith("2023-11-14T23:15:23.25")


@pytest.mark.parametrize("command", ["info", "from-motion", "process", "record", "play"])
def test_every_bag_option_has_help_text(command):
    import argparse

    from shoulder_ros.cli import build_parser

    parser = build_parser()
    bag = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction)).choices["bag"]
    sub = next(a for a in bag._actions if isinstance(a, argparse._SubParsersAction)).choices[command]
    missing = [a.option_strings or a.dest for a in sub._actions if not a.help and a.dest != "help"]
    assert not missing, missing


def test_a_broken_metadata_file_is_read_from_the_mcap_chunks(tmp_path, capsys):
    bag = good_bag(tmp_path)
    (bag / "metadata.yaml").write_text("rosbag2_bagfile_information: [unclosed\n")
    code, text, err = run_cli(capsys, "process", bag, "-o", tmp_path / "out")
    assert code == 0, err
    assert "input in.mcap: recovered 1 complete chunks (31 messages) readable" in text
    assert "(rosbags: " in text and len(read_bag(tmp_path / "out")["/stability"]) == 31
