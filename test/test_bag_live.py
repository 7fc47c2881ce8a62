"""``bag play`` and ``bag record`` over real DDS, and a replay into a live stability_node.

Nothing is mocked: the node runs as a child process of this venv, the player and the recorder
use rclpy with rmw_fastrtps_cpp, and the bags are read back with rosbags. The decisive test
replays a bag into the live node and compares every StabilityEstimate it publishes with the one
``bag process`` writes for the same messages.
"""

from __future__ import annotations

import math
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from shoulder_ros import codec
from shoulder_ros.bag import ProcessOptions, process_bag
from shoulder_ros.bag.play import PlayOptions, play
from shoulder_ros.cli import main as cli_main

from msg_samples import full_estimate, plain
from ros_support import child_env
from test_bag_process import JS, MS, T0, WS, decoded, joint_state, read_bag, session, wrench, write_bag

BIN = Path(sys.executable).parent


def _magnitude(v) -> float:
    """The largest finite magnitude in a message field (nested dicts and lists)."""
    if isinstance(v, dict):
        return max([0.0] + [_magnitude(x) for x in v.values()])
    if isinstance(v, (list, tuple)):
        return max([0.0] + [_magnitude(x) for x in v])
    if isinstance(v, float) and math.isfinite(v):
        return abs(v)
    return 0.0


def _close(a, b, tol):
    """``a`` equals ``b`` to ``tol`` for numbers (bag process solves in chunks: equal to rounding)."""
    if isinstance(b, dict):
        return a.keys() == b.keys() and all(_close(a[k], b[k], tol) for k in b)
    if isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(_close(x, y, tol) for x, y in zip(a, b))
    if isinstance(b, float):
        return math.isclose(a, b, rel_tol=0.0, abs_tol=tol)
    return a == b


def _stop(proc, sig=signal.SIGINT, timeout=20):
    if proc.poll() is None:
        proc.send_signal(sig)
        try:
            proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    return proc.returncode


# Intermittent: in 1 of 9 runs on the 2-core machine (2026-12-17, default preset) the node published
# 200 of the 201 estimates and the missing one never came; not understood yet (the assertion now
# names the missing stamps and shows bag play's report). One rerun, so that a repeat is a failure.
@pytest.mark.flaky(reruns=1)
def test_replay_into_live_node_matches_bag_process(tmp_path, executor, spin_until):
    """bag play -> stability_node (child process) -> /stability == bag process of the same bag."""
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from shoulder_msgs.msg import StabilityEstimate

    # joint states at 100 Hz and an interaction wrench that changes every 0.5 s; each wrench is
    # logged 40 ms before its stamp, so it reaches the node well before the samples that use it
    records = [r for r in session(duration=2.0, extras=False)]
    for k in range(4):
        ns = T0 + 250 * MS + k * 500 * MS
        records.append(("/interaction_wrench", WS, ns - 40 * MS, wrench(ns, (3.0 * (k + 1), -10.0, 2.0 * k))))
    records.sort(key=lambda r: r[2])
    bag = write_bag(tmp_path / "session", records)
    n = sum(r[0] == "/joint_states" for r in records)

    node_log = open(tmp_path / "node.log", "w+")  # a file, not a pipe: a chatty child never blocks
    node_proc = subprocess.Popen([str(BIN / "stability_node")], env=child_env(), stdout=node_log,
                                 stderr=subprocess.STDOUT, text=True)
    try:
        probe = rclpy.create_node("bag_replay_probe", context=executor.context)
        executor.add_node(probe)
        received = []
        probe.create_subscription(StabilityEstimate, "/stability", received.append,
                                  QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
        assert spin_until(executor, lambda: probe.count_publishers("/stability") >= 1, 30.0), "node did not start"
        play_log = open(tmp_path / "play.log", "w+")
        player = subprocess.Popen([sys.executable, "-m", "shoulder_ros.cli", "bag", "play", str(bag),
                                   "--wait-for", "/joint_states", "/interaction_wrench", "--delay", "1.0"],
                                  env=child_env(), stdout=play_log, stderr=subprocess.STDOUT, text=True)
        try:
            spin_until(executor, lambda: len(received) >= n and player.poll() is not None, 90.0)
            spin_until(executor, lambda: False, 0.3)  # anything still in flight
        finally:
            _stop(player)
        play_log.seek(0)
        play_err = play_log.read()
        assert player.returncode == 0, play_err
        assert f"/joint_states: {n}" in play_err and "/interaction_wrench: 4" in play_err
    finally:
        code = _stop(node_proc)
        node_log.seek(0)
        node_text = node_log.read()
    assert code == 0, node_text

    process_bag(bag, tmp_path / "processed")
    offline = [e for _, e in decoded(tmp_path / "processed", "/stability")]
    live = [plain(m) for m in received]
    assert len(offline) == n
    missing = sorted({(e["header"]["stamp"]["sec"], e["header"]["stamp"]["nanosec"]) for e in offline}
                     - {(e["header"]["stamp"]["sec"], e["header"]["stamp"]["nanosec"]) for e in live})
    assert len(live) == n, (f"the node published {len(live)} of {n} estimates; missing stamps {missing[:5]}\n"
                            f"{node_text}\nbag play:\n{play_err}")
    applied = 0
    for e in live + offline:
        e.pop("compute_time")
    # 1e-9 of each field's largest magnitude over the session (and of 1), as test_bag_batch.py
    tol = {key: 1e-9 * max(1.0, max(_magnitude(e[key]) for e in offline)) for key in offline[0]}
    for k, (a, b) in enumerate(zip(live, offline)):
        assert a.keys() == b.keys()
        bad = [key for key in b if not _close(a[key], b[key], tol[key])]
        assert not bad, f"sample {k} differs: {', '.join(bad)}"
        applied += a["rotator_cuff"] != offline[0]["rotator_cuff"]
    assert applied > n // 2  # the estimates change along the motion (a comparison of constants proves nothing)


@pytest.fixture
def probe(executor):
    import rclpy

    node = rclpy.create_node("bag_play_probe", context=executor.context)
    executor.add_node(node)
    return node


def _play_in_thread(path, options, context):
    result = {}

    def run():
        try:
            result["summary"] = play(path, options, context=context, log=result.setdefault("log", []).append)
        except BaseException as err:  # noqa: BLE001 - reported by the test
            result["error"] = err

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    return thread, result


def _custom_type_bag(path, records):
    """A bag with the given records plus a topic of a type no Python package provides."""
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore, get_types_from_msg

    store = codec.typestore()
    custom = get_typestore(Stores.ROS2_JAZZY)
    custom.register(get_types_from_msg("float64 value\n", "nothere_msgs/msg/Thing"))
    with Writer(path, version=9) as w:
        conns = {}
        for topic, typ, log_ns, fields in records:
            if topic not in conns:
                conns[topic] = w.add_connection(topic, typ, typestore=store)
            w.write(conns[topic], log_ns, codec.serialize(typ, fields, store))
        c = w.add_connection("/thing", "nothere_msgs/msg/Thing", typestore=custom)
        w.write(c, T0 + 10 * MS, bytes(custom.serialize_cdr(custom.types["nothere_msgs/msg/Thing"](value=1.0),
                                                           "nothere_msgs/msg/Thing")))
    return path


def test_play_republishes_recorded_bytes_with_clock(tmp_path, executor, probe, spin_until):
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String

    records = [("/joint_states", JS, T0 + k * 20 * MS, joint_state(T0 + k * 20 * MS, (0.1, 0.01 * k, 0.0)))
               for k in range(51)]
    records += [("/notes", "std_msgs/msg/String", T0 + k * 300 * MS + 5, {"data": f"n{k}"}) for k in range(4)]
    records.sort(key=lambda r: r[2])
    bag = _custom_type_bag(tmp_path / "bag", records)
    recorded = read_bag(bag)["/joint_states"]

    arrivals, raw, notes, clock = [], [], [], []
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    probe.create_subscription(JointState, "/joint_states", lambda m: (raw.append(m), arrivals.append(time.monotonic())),
                              qos, raw=True)
    probe.create_subscription(String, "/notes", lambda m: notes.append(m.data), qos)
    probe.create_subscription(Clock, "/clock", lambda m: clock.append(m.clock.sec * 10**9 + m.clock.nanosec), qos)

    opts = PlayOptions(rate=2.0, clock=True, clock_hz=50.0, wait_for=("/joint_states", "/notes", "/clock"),
                       delay_s=0.3)
    thread, result = _play_in_thread(bag, opts, executor.context)
    spin_until(executor, lambda: not thread.is_alive() and len(raw) >= 51 and len(notes) >= 4, 60.0)
    spin_until(executor, lambda: False, 0.2)
    assert "error" not in result, result.get("error")
    summary = result["summary"]
    assert [bytes(r) for r in raw] == [r for _, r in recorded]  # the bytes of the bag, in order
    assert notes == ["n0", "n1", "n2", "n3"]
    assert summary.published == {"/joint_states": 51, "/notes": 4}
    assert "/thing" in summary.skipped and "cannot be imported" in summary.skipped["/thing"]
    assert any("nothere_msgs/msg/Thing" in line for line in result["log"])
    # paced: 1 s of bag time at rate 2 spreads over about 0.5 s (generous bounds on a shared machine)
    span = arrivals[-1] - arrivals[0]
    assert 0.2 < span < 3.0, span
    # the clock follows bag time: never backwards within a pass, ends at the last message
    assert clock and all(b >= a for a, b in zip(clock, clock[1:]))
    assert clock[0] >= T0 and clock[-1] == max(r[2] for r in records) and summary.clock_messages == len(clock)


def test_play_window_and_loop(tmp_path, executor, probe, spin_until):
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    records = [("/joint_states", JS, T0 + k * 10 * MS, joint_state(T0 + k * 10 * MS, (0.0, 0.02 * k, 0.0)))
               for k in range(100)]
    bag = write_bag(tmp_path / "bag", records)
    got = []
    probe.create_subscription(JointState, "/replayed", lambda m: got.append(m.header.stamp.nanosec),
                              QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
    opts = PlayOptions(rate=4.0, start_s=0.5, duration_s=0.2, loop=True, max_loops=2,
                       remap={"/joint_states": "/replayed"}, wait_for=("/replayed",), delay_s=0.2)
    thread, result = _play_in_thread(bag, opts, executor.context)
    spin_until(executor, lambda: not thread.is_alive() and len(got) >= 40, 60.0)
    assert "error" not in result, result.get("error")
    window = [(T0 + k * 10 * MS) % 10**9 for k in range(50, 70)]  # log times in [0.5 s, 0.7 s)
    assert got == window + window
    assert result["summary"].passes == 2 and result["summary"].published == {"/replayed": 40}


def test_play_and_record_command_errors(tmp_path, capsys):
    def run(*argv):
        code = cli_main(["bag", *map(str, argv)])
        return code, capsys.readouterr().err

    code, err = run("play", tmp_path / "missing")
    assert code == 1 and "does not exist" in err
    code, err = run("play", tmp_path / "missing", "--rate", "0")
    assert code == 2 and "rate (--rate) must be a number in (0, 1000]" in err
    code, err = run("play", tmp_path / "missing", "--remap", "a=b")
    assert code == 2 and "--remap expects FROM:=TO" in err
    bag = write_bag(tmp_path / "bag", session(duration=0.2, extras=False))
    code, err = run("play", bag, "--start", "5")
    assert code == 1 and "start offset 5 s is past the end" in err
    code, err = run("play", bag, "--topics", "/other")
    assert code == 1 and "nothing to play" in err
    code, err = run("record", bag, "--topics", "/joint_states")
    assert code == 1 and "exists already" in err
    code, err = run("record", tmp_path / "new", "--topics", "no good")
    assert code == 2 and "must be a ROS topic name" in err
    assert not (tmp_path / "new").exists()


@pytest.mark.parametrize("storage, sig", [("mcap", signal.SIGINT), ("sqlite3", signal.SIGTERM)])
def test_record_live_topics_into_a_valid_bag(tmp_path, executor, probe, spin_until, storage, sig):
    from rclpy.duration import Duration
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from shoulder_msgs.msg import StabilityEstimate

    out = tmp_path / "recorded"
    rec_log = open(tmp_path / "record.log", "w+")
    rec = subprocess.Popen([sys.executable, "-m", "shoulder_ros.cli", "bag", "record", str(out), "--topics",
                            "/joint_states", "/stability", "--storage", storage],
                           env=child_env(), stdout=rec_log, stderr=subprocess.STDOUT, text=True)
    try:
        qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        js_pub = probe.create_publisher(JointState, "/joint_states", qos)
        est_pub = probe.create_publisher(StabilityEstimate, "/stability", qos)
        assert spin_until(executor, lambda: js_pub.get_subscription_count() >= 1
                          and est_pub.get_subscription_count() >= 1, 30.0), "recorder did not subscribe"
        sent = []
        for k in range(50):
            m = JointState()
            m.header.stamp.sec, m.header.stamp.nanosec = divmod(T0 + (k + 1) * 10 * MS, 10**9)
            m.name = list(("humerothoracic_plane_of_elevation", "humerothoracic_elevation",
                           "humerothoracic_axial_rotation"))
            m.position = [0.1, 0.02 * k, -0.05]
            js_pub.publish(m)
            sent.append(plain(m))
            time.sleep(0.002)
        est = full_estimate()
        for _ in range(3):
            est_pub.publish(est)
        assert js_pub.wait_for_all_acked(Duration(seconds=10)) and est_pub.wait_for_all_acked(Duration(seconds=10))
        spin_until(executor, lambda: False, 0.5)
        rec.send_signal(sig)
        rec.wait(timeout=30)
    finally:
        _stop(rec)
    rec_log.seek(0)
    err = rec_log.read()
    assert rec.returncode == 0, err
    assert "subscribed to /joint_states (sensor_msgs/msg/JointState)" in err
    assert "/joint_states: 50 (sensor_msgs/msg/JointState)" in err

    got = read_bag(out)
    assert len(got["/joint_states"]) == 50 and len(got["/stability"]) == 3
    back = [codec.plain(codec.deserialize(raw, JS)) for _, raw in got["/joint_states"]]
    assert back == sent
    est_back = codec.plain(codec.deserialize(got["/stability"][0][1], "shoulder_msgs/msg/StabilityEstimate"))
    assert est_back == plain(est)
    times = [t for t, _ in got["/joint_states"]]
    assert times == sorted(times) and abs(times[0] - time.time_ns()) < 120 * 10**9  # receive times (now)
    from rosbags.interfaces import QosReliability
    from rosbags.rosbag2 import Reader

    with Reader(out) as r:
        conn = next(c for c in r.connections if c.topic == "/joint_states")
        assert conn.ext.offered_qos_profiles[0].reliability == QosReliability.RELIABLE
        assert "float64[] position" in conn.msgdef.data
    # a recorded bag is a bag like any other
    summary = process_bag(out, tmp_path / "processed", ProcessOptions())
    assert summary.processed == 50 and summary.renamed == {"/stability": "/recorded/stability"}


@pytest.mark.parametrize("seed", [11, 29])
def test_a_recorder_killed_outright_loses_at_most_its_last_flush_interval(tmp_path, executor, probe, spin_until,
                                                                          seed):
    """kill -9 of bag record left a 0-byte mcap (6 s) or one bag info and bag process refused
    (30 s, "File end magic is invalid"). Now the chunks are written every --flush-interval (0.25 s)
    and every message received more than that (plus scheduling slack) before the kill is read back."""
    import random

    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    from shoulder_ros.bag.reader import bag_info

    interval, slack = 0.25, 0.5
    out = tmp_path / "recording"
    rec_log = open(tmp_path / "record.log", "w+")
    rec = subprocess.Popen([sys.executable, "-m", "shoulder_ros.cli", "bag", "record", str(out), "--topics",
                            "/joint_states", "--flush-interval", str(interval)],
                           env=child_env(), stdout=rec_log, stderr=subprocess.STDOUT, text=True)
    sent = {}  # k -> monotonic time of publication
    try:
        pub = probe.create_publisher(JointState, "/joint_states", QoSProfile(depth=100,
                                                                             reliability=ReliabilityPolicy.RELIABLE))
        assert spin_until(executor, lambda: pub.get_subscription_count() >= 1, 30.0), "recorder did not subscribe"
        spin_until(executor, lambda: False, 0.3)
        kill_after = random.Random(seed).uniform(1.0, 2.5)
        start = time.monotonic()
        k = 0
        while time.monotonic() - start < kill_after:
            m = JointState()
            m.header.stamp.sec, m.header.stamp.nanosec = divmod(T0 + k * 5 * MS, 10**9)
            m.name = ["humerothoracic_plane_of_elevation", "humerothoracic_elevation", "humerothoracic_axial_rotation"]
            m.position = [0.1, 0.3 + 0.001 * k, float(k)]
            pub.publish(m)
            sent[k] = time.monotonic()
            k += 1
            executor.spin_once(timeout_sec=0.0)
            time.sleep(0.004)
        rec.send_signal(signal.SIGKILL)
        killed_at = time.monotonic()
        rec.wait(timeout=10)
    finally:
        _stop(rec)
    assert rec.returncode == -signal.SIGKILL
    assert not (out / "metadata.yaml").exists()  # the recorder never closed the bag
    info = bag_info(out)
    assert info.recovery is not None and info.message_count > 0
    from shoulder_ros.bag.reader import open_bag

    reader = open_bag(out)
    got = [int(codec.deserialize(raw, JS).position[2]) for _, _, raw in reader.messages()]
    reader.close()
    assert got == list(range(got[0], got[0] + len(got)))  # a gap-free run: nothing but the tail is missing
    due = [j for j, t in sent.items() if j >= got[0] and t < killed_at - interval - slack]
    assert due and set(due) <= set(got), (len(due), len(got), len(sent))
    summary = process_bag(out, tmp_path / "processed", ProcessOptions())
    assert summary.joint.read == len(got) and summary.recovered.startswith("recording.mcap: recovered")


def test_wait_for_is_met_by_the_node_not_by_a_recorder(tmp_path, executor, probe, spin_until):
    """--wait-for /joint_states was satisfied by a running recorder: the node then missed the
    first 1.53 s (153 samples) and reported 0 lost."""
    import rclpy
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import JointState

    n = 60
    bag = write_bag(tmp_path / "bag", [("/joint_states", JS, T0 + k * 10 * MS,
                                        joint_state(T0 + k * 10 * MS, (0.1, 0.01 * k, 0.0))) for k in range(n)])
    got = {"recorder": 0, "node": 0, "late": 0}

    def listener(name, key):
        node = rclpy.create_node(name, context=executor.context)
        node.create_subscription(JointState, "/joint_states", lambda _m: got.__setitem__(key, got[key] + 1),
                                 qos_profile_sensor_data)
        executor.add_node(node)
        return node

    listener("shoulder_bag_recorder", "recorder")
    thread, result = _play_in_thread(bag, PlayOptions(wait_for=("/joint_states",), wait_timeout_s=30.0),
                                     executor.context)
    spin_until(executor, lambda: False, 1.5)
    assert thread.is_alive() and got["recorder"] == 0, result  # the recorder alone does not start it
    listener("stability_node", "node")
    assert spin_until(executor, lambda: not thread.is_alive() and got["node"] == n, 30.0), (got, result)
    summary = result["summary"]
    assert summary.published["/joint_states"] == n and not summary.published_before_match
    # --wait-for-node: the named node, with its subscription matched
    thread, result = _play_in_thread(bag, PlayOptions(wait_for_nodes=("late_listener",), wait_timeout_s=30.0),
                                     executor.context)
    spin_until(executor, lambda: False, 1.0)
    assert thread.is_alive()
    listener("late_listener", "late")
    assert spin_until(executor, lambda: not thread.is_alive() and got["late"] == n, 30.0), (got, result)
    assert not result["summary"].published_before_match


def test_messages_published_before_the_subscribers_matched_are_reported(tmp_path, executor, probe, spin_until):
    bag = write_bag(tmp_path / "bag", [("/joint_states", JS, T0 + k * 10 * MS,
                                        joint_state(T0 + k * 10 * MS, (0.1, 0.01 * k, 0.0))) for k in range(20)])
    thread, result = _play_in_thread(bag, PlayOptions(), executor.context)  # nobody listens
    assert spin_until(executor, lambda: not thread.is_alive(), 30.0)
    summary = result["summary"]
    assert summary.published_before_match == {"/joint_states": 20}
    assert "20 messages published before every subscriber listed on it had matched" in "\n".join(summary.lines())
    with pytest.raises(ValueError, match="--wait-for-node"):
        PlayOptions(wait_for_nodes=("not a name",)).validated()
