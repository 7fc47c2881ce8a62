"""The JointState decoder's shortcut for a message laid out like the one before it gives rosbags' values.

``decode_joint_state`` keeps the layout of the last message (frame, names, array lengths, size)
and reads a message of the same layout with one struct call. Here runs of messages share a
layout and change it in every way that keeps the size (array lengths traded between position,
velocity and effort, a name changed in place, another frame of the same length), and every
decode is compared with rosbags' deserialiser.
"""

from __future__ import annotations

import numpy as np

from shoulder_ros import codec
from shoulder_ros.bag import jointstate
from shoulder_ros.bag.jointstate import decode_joint_state

JS = "sensor_msgs/msg/JointState"


def message(rng, names, n_pos, n_vel, n_eff, frame="base", sec=None):
    return {"header": {"stamp": {"sec": int(rng.integers(0, 2**31 - 1)) if sec is None else sec,
                                 "nanosec": int(rng.integers(0, 10**9))}, "frame_id": frame},
            "name": list(names), "position": rng.normal(size=n_pos).tolist(),
            "velocity": rng.normal(size=n_vel).tolist(), "effort": rng.normal(size=n_eff).tolist()}


def check(raw, store):
    ref = codec.deserialize(raw, JS, store)
    got = decode_joint_state(raw)
    assert got is not None
    stamp, names, pos, vel = got
    assert stamp == ref.header.stamp.sec * 1_000_000_000 + ref.header.stamp.nanosec
    assert names == list(ref.name) and isinstance(names, list)
    np.testing.assert_array_equal(pos, ref.position)
    np.testing.assert_array_equal(vel, ref.velocity)
    assert len(pos) == len(ref.position) and len(vel) == len(ref.velocity)
    return got


def test_messages_of_one_layout_and_every_change_that_keeps_the_size(monkeypatch):
    walks = []
    full = jointstate._decode
    monkeypatch.setattr(jointstate, "_decode", lambda raw: walks.append(1) or full(raw))
    rng = np.random.default_rng(11)
    store = codec.typestore()
    names = ["shoulder_elevation", "plane", "rotation"]
    layouts = [
        (names, 3, 3, 0, "base"),
        (names, 3, 0, 3, "base"),  # the same size: velocity and effort lengths traded
        (names, 0, 3, 3, "base"),
        (names, 2, 4, 0, "base"),
        (["shoulder_elevatioN", "plane", "rotation"], 3, 3, 0, "base"),  # a name changed in place
        (names, 3, 3, 0, "bASe"),  # another frame of the same length
        (names, 3, 3, 0, "base"),
        (["a"], 1, 0, 0, "f"),
        ([], 0, 0, 0, "f"),
        (names + ["elbow"], 4, 4, 4, "base"),
    ]
    for layout in layouts * 2:
        for k in range(6):
            raw = codec.serialize(JS, message(rng, *layout, sec=k if k == 3 else None), store)
            check(raw, store)
            check(memoryview(raw), store)  # as rosbags may hand it out
    assert len(walks) == len(layouts) * 2  # the first message of each run walked in full, the others not


def test_bytes_that_differ_from_the_layout_only_where_it_is_not_checked_are_left_to_the_full_walk():
    rng = np.random.default_rng(12)
    store = codec.typestore()
    raw = codec.serialize(JS, message(rng, ["a", "b"], 2, 2, 0), store)
    check(raw, store)
    big = b"\x01\x00" + raw[2:]  # big-endian marker: not ours
    assert decode_joint_state(big) is None
    cut = raw[:-8]  # shorter: walked (and refused)
    assert decode_joint_state(cut) is None
    again = codec.serialize(JS, message(rng, ["a", "b"], 2, 2, 0), store)
    check(again, store)
