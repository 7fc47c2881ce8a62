"""The switch of the generated CDR writer (``SHOULDER_ROS_CDR``, ``codec.use_compiled``): same bytes both ways.

``bag process`` of a short bag with the generated writer and with rosbags' serialiser alone must
write the same messages at the same log times, byte for byte, but for the values of the timing
fields (the compute times, which differ from run to run); the chunk encoder of the batch path
must learn the same layout both ways; the environment variable sets the switch when the codec
is imported (and the node then keeps rclpy messages), and a wrong value is a clear error.
"""

from __future__ import annotations

import subprocess
import sys

import pytest

from shoulder_ros import codec, outputs
from shoulder_ros.bag import ProcessOptions, process_bag
from shoulder_ros.bag.motion import write_motion_bag
from shoulder_ros.motions import builtin_motion

from ros_support import child_env
from test_bag_process import read_bag

#: fields of timing, not of the result (as in test_bag_batch.py)
TIMING = {"compute_time", "compute_time_p50_ms", "compute_time_p99_ms", "compute_time_us"}


@pytest.fixture
def switch():
    """``codec.use_compiled``, restored after the test."""
    before = codec.use_compiled()
    yield codec.use_compiled
    codec.use_compiled(before)


def _types(path) -> dict:
    from rosbags.rosbag2 import Reader

    with Reader(path) as r:
        return {c.topic: c.msgtype for c in r.connections}


def _timing_of(ref, got):
    """Copy the timing values of the rosbags message ``ref`` into ``got``; returns how many."""
    n = 0
    if hasattr(ref, "compute_time"):
        got.compute_time = ref.compute_time
        n += 1
    for sa, sb in zip(getattr(ref, "status", ()), getattr(got, "status", ())):
        for va, vb in zip(sa.values, sb.values):
            if va.key in TIMING and vb.key == va.key:
                vb.value = va.value
                n += 1
    return n


@pytest.mark.parametrize("batch", [False, True], ids=["per_sample", "batch"])
def test_the_switch_gives_the_same_bag_bytes(tmp_path, switch, batch):
    t, q = builtin_motion("abduction_external_rotation", duration=1.0, rate_hz=200.0)
    inp = tmp_path / "in.mcap"
    write_motion_bag(inp, t, q)
    out = {}
    for compiled in (True, False):
        assert switch(compiled) is compiled
        dest = tmp_path / f"out_{compiled}"
        summary = process_bag(inp, dest, ProcessOptions(batch=batch, chunk_samples=64))
        assert summary.processed == len(t)
        out[compiled] = dest
    ref, got = read_bag(out[False]), read_bag(out[True])  # rosbags' serialiser, the generated writer
    types = _types(out[False])
    assert set(ref) == set(got) == set(types)
    store = codec.typestore()
    exact = patched = 0
    for topic, msgs in ref.items():
        other = got[topic]
        assert [ts for ts, _ in msgs] == [ts for ts, _ in other], topic
        for k, ((_, a), (_, b)) in enumerate(zip(msgs, other)):
            if a == b:
                exact += 1
                continue
            # only the timing values may differ: with those of the reference, the bytes are the reference's
            ma, mb = codec.deserialize(a, types[topic], store), codec.deserialize(b, types[topic], store)
            assert bytes(store.serialize_cdr(mb, types[topic])) == b, (topic, k, "not rosbags' own bytes")
            assert _timing_of(ma, mb) > 0, (topic, k, "bytes differ in a message without timing fields")
            assert bytes(store.serialize_cdr(mb, types[topic])) == a, (topic, k)
            patched += 1
    assert exact > 7 * len(t) / 2  # most messages have no timing field at all
    per_topic = {topic: len(msgs) for topic, msgs in got.items()}
    assert per_topic["/" + outputs.MARKERS_TOPIC] > 0 and per_topic["/" + outputs.STABILITY_TOPIC] == len(t)
    assert exact + patched == sum(per_topic.values())


def test_the_chunk_encoder_learns_the_same_layout_both_ways(switch):
    from shoulder_ros.bag.columns import ChunkEncoder
    from shoulder_ros.model import ShoulderModel
    from shoulder_ros.model.chunked import ChunkedStream
    from shoulder_ros.model.stream import DEFAULT_JOINT_NAMES, StabilityStream

    model = ShoulderModel.from_config()
    t, q = builtin_motion("abduction_external_rotation", duration=0.5, rate_hz=200.0)
    c = ChunkedStream(StabilityStream(model), 200)
    for tk, qk in zip(t, q):
        c.stage(1_704_067_200_000_000_000 + int(round(tk * 1e9)), DEFAULT_JOINT_NAMES, list(qk), (), monotonic_s=0.0)
    chunk = c.solve()
    store = codec.typestore()
    mode = model.settings.load_sharing_mode
    learnt = {}
    for compiled in (True, False):
        switch(compiled)
        enc = ChunkEncoder(chunk.output(0), "glenoid", mode, model, store)
        assert enc.ok, compiled
        encoded = enc.encode(chunk)
        assert encoded is not None and enc.mismatches == 0
        learnt[compiled] = ([(rel, lay.template, lay.fields) for rel, lay in enc.layouts],
                            [(rel, buf.tobytes()) for rel, buf in encoded])
    assert learnt[True] == learnt[False]


def test_use_compiled_takes_a_bool_only(switch):
    for bad in (1, "rosbags", 0.0):
        with pytest.raises(ValueError, match="use_compiled takes True, False or None"):
            switch(bad)
    assert switch() is switch(None)


def _probe(value: str):
    code = ("from shoulder_ros import codec\n"
            "from shoulder_ros.node.messages import cdr_serializer\n"
            "print(codec.use_compiled(), cdr_serializer('geometry_msgs/msg/WrenchStamped') is not None)\n")
    return subprocess.run([sys.executable, "-c", code], env=child_env(SHOULDER_ROS_CDR=value), capture_output=True,
                          text=True, timeout=120)


def test_the_environment_variable_sets_the_switch_at_import():
    for value, expected in (("compiled", "True True"), ("", "True True"), ("rosbags", "False False")):
        run = _probe(value)
        assert run.returncode == 0, run.stderr
        assert run.stdout.split() == expected.split(), (value, run.stdout)
    run = _probe("fast")
    assert run.returncode != 0
    assert "SHOULDER_ROS_CDR must be one of compiled, rosbags (or unset: compiled), got 'fast'" in run.stderr
