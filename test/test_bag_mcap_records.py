"""BagWriter's mcap records written many at a time (shoulder_ros.bag.mcap_records) are the bytes
rosbags' own Writer writes message by message: same file, same metadata, across chunk
boundaries, for messages of any size, in any time order, with topics added between messages."""

from __future__ import annotations

import random

import pytest
from rosbags.rosbag2 import CompressionFormat, CompressionMode, Reader, StoragePlugin, Writer

from shoulder_ros.bag.mcap_records import takes_messages
from shoulder_ros.bag.writer import BagWriter

TYPE, DEF, DIGEST = "std_msgs/msg/Float64", "float64 data", "RIHS01_" + "0" * 64


def _messages(seed: int, n: int):
    """(topic, log time, data) of ``n`` messages: sizes 0-3000 bytes, times partly out of order."""
    rng = random.Random(seed)
    return [(f"/t{rng.randrange(3)}", 10_000 + 1000 * k + rng.randrange(-2500, 2500),
             bytes(rng.randrange(256) for _ in range(rng.randrange(0, 3000)))) for k in range(n)]


def _rosbags_file(path, msgs, version, late_topic_at):
    w = Writer(path, version=version, storage_plugin=StoragePlugin.MCAP)
    w.open()
    conns = {}
    for k, (topic, ts, data) in enumerate(msgs):
        if k == late_topic_at:
            conns["/late"] = w.add_connection("/late", TYPE, msgdef=DEF, rihs01=DIGEST)
        if topic not in conns:
            conns[topic] = w.add_connection(topic, TYPE, msgdef=DEF, rihs01=DIGEST)
        w.write(conns[topic], ts, data)
    w.close()


def _bagwriter_file(path, msgs, version, late_topic_at, runs):
    w = BagWriter(path, version=version).open()
    assert w._fast  # the records path, not rosbags' message by message
    seen = set()
    todo = []

    def flush():
        if len(todo) == 1 and runs % 2:  # some single messages through write()
            w.write(*todo[0])
        else:
            w.write_many(todo)
        todo.clear()

    for k, (topic, ts, data) in enumerate(msgs):
        for new in (["/late"] if k == late_topic_at else []) + ([topic] if topic not in seen else []):
            flush()  # a topic added between messages: the records before it are written first
            w.add_topic(new, TYPE, msgdef=DEF, digest=DIGEST)
            seen.add(new)
        kind = k % 3  # bytes, memoryview and bytearray all taken
        todo.append((topic, ts, data if kind == 0 else memoryview(data) if kind == 1 else bytearray(data)))
        if len(todo) >= runs:
            flush()
    flush()
    w.close()
    return w


@pytest.mark.parametrize("version,runs", [(8, 1), (8, 700), (9, 257)])
def test_the_file_is_rosbags_own_byte_for_byte(tmp_path, version, runs):
    msgs = _messages(version + runs, 2600)  # about 3.9 MB: three chunks closed on the way, one at close
    late = 1900
    (tmp_path / "ref").mkdir()
    (tmp_path / "got").mkdir()
    _rosbags_file(tmp_path / "ref" / "bag", msgs, version, late)
    w = _bagwriter_file(tmp_path / "got" / "bag", msgs, version, late, runs)
    ref, got = (tmp_path / "ref" / "bag"), (tmp_path / "got" / "bag")
    assert (got / "bag.mcap").read_bytes() == (ref / "bag.mcap").read_bytes()
    assert (got / "metadata.yaml").read_text() == (ref / "metadata.yaml").read_text()
    assert w.counts == {t: sum(1 for m in msgs if m[0] == t) for t in ("/t0", "/t1", "/t2")} | {"/late": 0}
    with Reader(got) as r:  # and it reads back, in log-time order
        back = [(c.topic, ts, bytes(raw)) for c, ts, raw in r.messages()]
    assert sorted(back, key=lambda m: m[1]) == back
    assert sorted(back) == sorted(msgs)


def test_sqlite3_compressed_bags_and_another_rosbags_release_go_through_rosbags(tmp_path, monkeypatch):
    msgs = _messages(3, 200)
    w = BagWriter(tmp_path / "db", storage="sqlite3").open()
    assert not w._fast
    for t in ("/t0", "/t1", "/t2"):
        w.add_topic(t, TYPE, msgdef=DEF, digest=DIGEST)
    w.write_many(msgs[:150])
    for m in msgs[150:]:
        w.write(*m)
    w.close()
    with Reader(tmp_path / "db") as r:
        back = [(c.topic, ts, bytes(raw)) for c, ts, raw in r.messages()]
    assert sorted(back) == sorted(msgs)

    rw = Writer(tmp_path / "zstd", version=8, storage_plugin=StoragePlugin.MCAP)
    rw.set_compression(CompressionMode.MESSAGE, CompressionFormat.ZSTD)
    rw.open()
    try:
        assert not takes_messages(rw)  # compressed messages: rosbags writes them
    finally:
        rw.close()
    assert not takes_messages(object())
    # another rosbags release may lay the records out otherwise: its own writer writes them
    from shoulder_ros.bag import mcap_records

    monkeypatch.setattr(mcap_records, "_rosbags_release", lambda: "0.12.0")
    other = BagWriter(tmp_path / "other").open()
    assert not other._fast
    for t in ("/t0", "/t1", "/t2"):
        other.add_topic(t, TYPE, msgdef=DEF, digest=DIGEST)
    other.write_many(msgs)
    other.close()
    with Reader(tmp_path / "other") as r:
        assert sorted((c.topic, ts, bytes(raw)) for c, ts, raw in r.messages()) == sorted(msgs)
