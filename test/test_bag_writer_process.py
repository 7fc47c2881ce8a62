"""The output bag written by a second process (ProcessBagWriter) is the file BagWriter writes.

``bag process`` hands its messages to a writer process for long bags (``writer_process``). The
file must be the very one written in the process itself: the same bytes of the mcap file and
metadata (the same rosbags calls in the same order), the same messages for sqlite3; a failure of
the writer process is an error of the run naming the output, and an aborted run ends the writer
process.
"""

from __future__ import annotations

import os
import signal

import pytest

from shoulder_ros import outputs
from shoulder_ros.bag import OutputError, ProcessOptions, process_bag
from shoulder_ros.bag.writer import BagWriter, ProcessBagWriter, reliable_qos

from test_bag_batch import assert_same_summary, compare_bags, faulty_session
from test_bag_process import read_bag, temp_leftovers, write_bag


def files(bag):
    return {p.name: p.read_bytes() for p in sorted(bag.iterdir())}


def replay(bag, writer):
    """Every message of ``bag`` through ``writer``, in log-time order, on connections like the bag's."""
    from rosbags.rosbag2 import Reader

    with Reader(bag) as r:
        for c in r.connections:
            writer.add_topic(c.topic, c.msgtype, msgdef=c.msgdef.data, digest=c.digest,
                             qos=c.ext.offered_qos_profiles, key=c.id)
        for c, log_ns, raw in r.messages():
            writer.write(c.id, log_ns, raw)
    writer.close()
    return writer


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_the_writer_process_writes_the_same_file(tmp_path, storage):
    inp = write_bag(tmp_path / "in", faulty_session(duration=2.0))
    process_bag(inp, tmp_path / "out", ProcessOptions(chunk_samples=64, writer_process=False))
    a = replay(tmp_path / "out", BagWriter(tmp_path / "a", storage=storage).open())
    b = replay(tmp_path / "out", ProcessBagWriter(tmp_path / "b", storage=storage, batch=100).open())
    assert a.counts == b.counts and a.types == b.types and a.total == b.total > 3000
    fa, fb = files(tmp_path / "a"), files(tmp_path / "b")
    suffix = ".mcap" if storage == "mcap" else ".db3"
    assert sorted(fa) == ["a" + suffix, "metadata.yaml"] and sorted(fb) == ["b" + suffix, "metadata.yaml"]
    if storage == "mcap":  # the file holds the metadata too, which names it
        assert fa["a.mcap"].replace(b"a.mcap", b"b.mcap") == fb["b.mcap"]
    assert fa["metadata.yaml"].replace(b"a" + suffix.encode(), b"b" + suffix.encode()) == fb["metadata.yaml"]
    assert read_bag(tmp_path / "a") == read_bag(tmp_path / "b") == read_bag(tmp_path / "out")


@pytest.mark.parametrize("batch", [True, False])
def test_bag_process_with_the_writer_process(tmp_path, batch):
    inp = write_bag(tmp_path / "in", faulty_session(duration=2.0))
    ref = process_bag(inp, tmp_path / "ref", ProcessOptions(batch=batch, chunk_samples=64, writer_process=False),
                      csv=tmp_path / "ref.csv")
    got = process_bag(inp, tmp_path / "got", ProcessOptions(batch=batch, chunk_samples=64, writer_process=True),
                      csv=tmp_path / "got.csv")
    assert got.writer_process and not ref.writer_process
    assert got.lines()[-1].endswith("the bag written by a second process")
    ref.writer_process = True  # the one difference
    assert_same_summary(ref, got)
    assert ref.written == got.written and sum(got.written.values()) > 3000
    stats = compare_bags(tmp_path / "ref", tmp_path / "got", set(read_bag(inp)))  # compute times differ
    assert stats["messages"] > 2000
    assert not temp_leftovers(tmp_path)


def test_small_batches_and_several_types_on_a_topic(tmp_path):
    got = tmp_path / "got"
    w = ProcessBagWriter(got, storage="sqlite3", batch=3).open()
    try:
        w.add_topic("/a", outputs.TOPICS[outputs.FLAG_TOPIC], qos=[reliable_qos(10)])
        w.add_topic("/a", "std_msgs/msg/Float64", key=("input", "/a", "f"))
        for k in range(10):
            w.write("/a", 1000 + k, b"\x00\x01\x00\x00" + bytes([k % 2]))
            w.write(("input", "/a", "f"), 1000 + k, memoryview(b"\x00\x01\x00\x00" + bytes(4) + bytes([k, 0, 0, 0])))
    except BaseException:
        w.abort()
        raise
    w.close()
    assert w.counts == {"/a": 20} and w.types == {"/a": outputs.TOPICS[outputs.FLAG_TOPIC]}
    msgs = read_bag(got)["/a"]
    assert sorted(t for t, _ in msgs) == sorted([1000 + k for k in range(10)] * 2)


def test_a_failure_of_the_writer_process_is_an_error_of_the_run(tmp_path):
    from rosbags.rosbag2 import WriterError

    (tmp_path / "taken").mkdir()  # rosbags writes only new bags: its error comes back from the writer process
    w = ProcessBagWriter(tmp_path / "taken", shown_as=tmp_path / "final").open()
    w.add_topic("/a", "std_msgs/msg/Bool")
    w.write("/a", 1, b"\x00\x01\x00\x00\x01")
    with pytest.raises(WriterError, match="exists already"):
        w.close()
    assert not w.running
    w = ProcessBagWriter(tmp_path / "killed", shown_as=tmp_path / "final", batch=1).open()
    w.add_topic("/a", "std_msgs/msg/Bool")
    w.write("/a", 1, b"\x00\x01\x00\x00\x01")
    os.kill(w._proc.pid, signal.SIGKILL)
    w._proc.wait(timeout=30)
    with pytest.raises(OutputError, match=f"the process writing {tmp_path / 'final'} ended"):
        for k in range(1000):  # the pipe takes a few before it breaks
            w.write("/a", 2 + k, b"\x00\x01\x00\x00\x01")
        w.close()
    w.abort()


def test_abort_ends_the_writer_process_and_options_are_checked(tmp_path, monkeypatch):
    w = ProcessBagWriter(tmp_path / "out").open()
    w.add_topic("/a", "std_msgs/msg/Bool")
    w.write("/a", 1, b"\x00\x01\x00\x00\x01")
    w.abort()
    assert not w.running
    w.abort()  # twice: nothing more
    from shoulder_ros.bag.writer import writer_process_useful

    monkeypatch.setattr(os, "cpu_count", lambda: 4)  # a second process pays when it has a core to itself
    monkeypatch.setattr(os, "getloadavg", lambda: (2.5, 2.0, 2.0))
    assert writer_process_useful()
    monkeypatch.setattr(os, "getloadavg", lambda: (3.5, 2.0, 2.0))
    assert not writer_process_useful()
    monkeypatch.setattr(os, "cpu_count", lambda: 1)
    monkeypatch.setattr(os, "getloadavg", lambda: (0.0, 0.0, 0.0))
    assert not writer_process_useful()
    monkeypatch.undo()
    with pytest.raises(ValueError, match="writer_process must be true, false or none"):
        ProcessOptions(writer_process="yes").validated()
    with pytest.raises(ValueError, match="batch must be a positive number"):
        ProcessBagWriter(tmp_path / "x", batch=0)
    with pytest.raises(ValueError, match="storage must be one of"):
        ProcessBagWriter(tmp_path / "x", storage="rosbag1")
    with pytest.raises(ValueError, match="topic /a added twice"):
        with ProcessBagWriter(tmp_path / "y") as w2:
            w2.add_topic("/a", "std_msgs/msg/Bool")
            w2.add_topic("/a", "std_msgs/msg/Bool")
    assert not w2.running
    b = BagWriter(tmp_path / "z").open()  # the in-process writer takes the same calls
    b.add_topic("/a", "std_msgs/msg/Bool")
    b.write("/a", 1, b"\x00\x01\x00\x00\x01")
    b.close()


def test_a_script_without_a_main_guard_can_use_it(tmp_path):
    # the writer process is a new interpreter running the writer only, not the caller's script again
    import subprocess
    import sys

    from ros_support import child_env

    inp = write_bag(tmp_path / "in", faulty_session(duration=0.5))
    script = tmp_path / "script.py"
    script.write_text("import sys\n"
                      "from shoulder_ros.bag import ProcessOptions, process_bag\n"
                      "s = process_bag(sys.argv[1], sys.argv[2], ProcessOptions(writer_process=True))\n"
                      "print('written', sum(s.written.values()))\n", encoding="utf-8")
    p = subprocess.run([sys.executable, str(script), str(inp), str(tmp_path / "out")], capture_output=True, text=True,
                       env=child_env(), timeout=300)
    assert p.returncode == 0, p.stderr[-3000:]
    assert p.stdout.count("written") == 1 and int(p.stdout.split()[-1]) > 500
    assert sum(len(v) for v in read_bag(tmp_path / "out").values()) == int(p.stdout.split()[-1])  # inputs too
