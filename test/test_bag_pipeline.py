"""``bag process`` with its chunks solved in a second process (``pipeline``) against the same
run in one process: the same bytes on every topic, the same table and counts, whatever lies
between the samples and wherever the diagnostics ticks fall; and a solver process that dies
has the bag redone in one process, leaving nothing of the first try.
"""

from __future__ import annotations

import os
import re
import signal
import time

import pytest

from shoulder_ros import codec
from shoulder_ros.bag import ProcessOptions, process_bag
from shoulder_ros.bag import pipeline as pipeline_mod
from shoulder_ros.bag.process import PIPELINE_MIN_SAMPLES

from test_bag_batch import TIMING, assert_same_summary, faulty_session
from test_bag_process import read_bag, session, table_rows, temp_leftovers, write_bag

DIAG = "diagnostic_msgs/msg/DiagnosticArray"
ESTIMATE = "shoulder_msgs/msg/StabilityEstimate"


def _without_timing(topic, raw):
    """A message's bytes, or for the two topics that carry compute times its fields without them."""
    if topic.endswith("/diagnostics"):
        d = codec.plain(codec.deserialize(raw, DIAG))
        for status in d["status"]:
            status["values"] = [v for v in status["values"] if v["key"] not in TIMING]
        return d
    if topic.endswith("/stability"):
        d = codec.plain(codec.deserialize(raw, ESTIMATE))
        return {k: v for k, v in d.items() if k not in TIMING}
    return raw


def assert_same_bags(a, b):
    ra, rb = read_bag(a), read_bag(b)
    assert set(ra) == set(rb)
    for topic, msgs in ra.items():
        other = rb[topic]
        assert [t for t, _ in msgs] == [t for t, _ in other], topic
        assert [_without_timing(topic, m) for _, m in msgs] == [_without_timing(topic, m) for _, m in other], topic


def _tables_equal(a, b):
    ra = table_rows(a)
    assert ra and ra == table_rows(b)


def _ready_after(flushes: int):
    """A SolverProcess that says it is not ready for the first ``flushes`` asks (so this process
    solves those chunks, as while the process starts), then waits until it is."""

    class Delayed(pipeline_mod.SolverProcess):
        asked = 0

        @property
        def ready(self):
            Delayed.asked += 1
            if Delayed.asked <= flushes:
                return False
            while not pipeline_mod.SolverProcess.ready.fget(self):
                time.sleep(0.01)
            return True

    return Delayed


def _run(tmp_path, records, chunk, parameters=None):
    inp = write_bag(tmp_path / "in", records)
    params = dict(parameters or {})
    one = process_bag(inp, tmp_path / "one", ProcessOptions(parameters=params, chunk_samples=chunk, pipeline=False),
                      csv=tmp_path / "one.csv")
    two = process_bag(inp, tmp_path / "two", ProcessOptions(parameters=params, chunk_samples=chunk, pipeline=True),
                      csv=tmp_path / "two.csv")
    return one, two


@pytest.mark.parametrize("chunk, here", [(7, 0), (256, 0), (7, 5)])
def test_the_solver_process_gives_the_bytes_of_one_process_with_faults_loads_and_ticks(tmp_path, monkeypatch, chunk,
                                                                                        here):
    """Every chunk in the solver process, or the first ``here`` flushes in this one (the solver
    process then starts from the warm start they left)."""
    monkeypatch.setattr("shoulder_ros.bag.process.SolverProcess", _ready_after(here))
    # diagnostics every 50 ms of bag time: ticks inside chunks, between chunks, and with nothing staged
    one, two = _run(tmp_path, faulty_session(), chunk, {"diagnostics_period_s": 0.05})
    assert one.solver_process is None and two.solver_process == "solver process"
    assert two.chunks > 1 and two.processed == one.processed > 500
    assert 0 < two.chunks_elsewhere <= two.chunks - (here > 0) and (here > 0 or two.chunks_elsewhere == two.chunks)
    assert two.joint.rejected == one.joint.rejected and sum(two.joint.rejected.values()) > 20
    a, b = one.as_dict(), two.as_dict()
    for d in (a, b):
        for k in ("elapsed_s", "output", "csv", "solver_process", "chunks_elsewhere"):
            d.pop(k)
    assert a == b
    assert_same_bags(tmp_path / "one", tmp_path / "two")
    assert len(read_bag(tmp_path / "two")["/diagnostics"]) > 100
    _tables_equal(tmp_path / "one.csv", tmp_path / "two.csv")
    assert temp_leftovers(tmp_path) == []


def test_the_solver_process_equals_the_per_sample_run_as_one_process_does(tmp_path):
    """Against the per-sample path, within the chunked path's tolerance (test_bag_batch.py)."""
    records = session(duration=2.0, rate_hz=200.0)
    inp = write_bag(tmp_path / "in", records)
    ref = process_bag(inp, tmp_path / "ref", ProcessOptions(batch=False))
    got = process_bag(inp, tmp_path / "got", ProcessOptions(chunk_samples=64, pipeline=True))
    assert got.solver_process == "solver process"
    got.solver_process, got.chunks_elsewhere = None, 0
    assert_same_summary(ref, got)
    from test_bag_batch import compare_bags

    compare_bags(tmp_path / "ref", tmp_path / "got", set(read_bag(inp)))


def test_auto_uses_the_solver_process_only_for_a_long_bag_on_two_cpus(tmp_path, monkeypatch):
    inp = write_bag(tmp_path / "in", session(duration=1.0, rate_hz=100.0))
    auto = ProcessOptions(pipeline=None)  # the command line's default
    assert process_bag(inp, tmp_path / "auto", auto).solver_process is None  # short: the start costs more
    monkeypatch.setattr("shoulder_ros.bag.process.PIPELINE_MIN_SAMPLES", 10)
    assert PIPELINE_MIN_SAMPLES == 50_000
    assert pipeline_mod.usable_cpus() >= 2, "this test needs two CPUs"
    assert process_bag(inp, tmp_path / "long", auto).solver_process == "solver process"
    # Python's default: one process (a script must guard its main module to spawn one)
    assert process_bag(inp, tmp_path / "default", ProcessOptions()).solver_process is None
    monkeypatch.setattr("shoulder_ros.bag.process.usable_cpus", lambda: 1)
    assert process_bag(inp, tmp_path / "one_cpu", auto).solver_process is None
    # per sample there are no chunks to solve elsewhere
    assert process_bag(inp, tmp_path / "per", ProcessOptions(batch=False, pipeline=True)).solver_process is None
    with pytest.raises(ValueError, match=r"pipeline \(--pipeline\) must be true, false or None"):
        ProcessOptions(pipeline="yes").validated()


def test_a_solver_process_that_dies_has_the_bag_redone_in_one_process(tmp_path, monkeypatch):
    """SIGKILL of the solver process mid-bag: the bag is redone in this process, its outputs
    equal a run in one process, the summary says so, and nothing of the first try is left."""
    inp = write_bag(tmp_path / "in", session(duration=10.0, rate_hz=200.0, extras=False))
    started = []

    class Watched(_ready_after(0)):
        def __init__(self, parameters):
            super().__init__(parameters)
            started.append(self.pid)

        def receive(self, should_stop=None):
            if len(started) == 1 and not getattr(self, "_killed", False):
                self._killed = True  # after the first chunk went in
                os.kill(self.pid, signal.SIGKILL)
            return super().receive(should_stop)

    monkeypatch.setattr("shoulder_ros.bag.process.SolverProcess", Watched)
    got = process_bag(inp, tmp_path / "got", ProcessOptions(chunk_samples=256, pipeline=True), csv=tmp_path / "got.csv")
    assert len(started) == 1
    assert got.solver_process.startswith("redone in one process: the solver process died (exit code -9)"), \
        got.solver_process
    assert any("redone in one process" in line for line in got.lines())
    ref = process_bag(inp, tmp_path / "ref", ProcessOptions(chunk_samples=256, pipeline=False),
                      csv=tmp_path / "ref.csv")
    assert got.processed == ref.processed == 2001
    assert_same_bags(tmp_path / "ref", tmp_path / "got")
    _tables_equal(tmp_path / "ref.csv", tmp_path / "got.csv")
    assert temp_leftovers(tmp_path) == []


def test_a_stop_request_ends_the_solver_process_and_leaves_nothing(tmp_path, monkeypatch):
    """A stop request (Ctrl-C of the command line) while a chunk is in the solver process."""
    inp = write_bag(tmp_path / "in", session(duration=20.0, rate_hz=200.0, extras=False))
    seen = []

    class Watched(_ready_after(0)):
        def receive(self, should_stop=None):
            seen.append(self.pid)
            return super().receive(should_stop)

    monkeypatch.setattr("shoulder_ros.bag.process.SolverProcess", Watched)
    with pytest.raises(KeyboardInterrupt):
        process_bag(inp, tmp_path / "out", ProcessOptions(chunk_samples=256, pipeline=True), csv=tmp_path / "out.csv",
                    should_stop=lambda: bool(seen))
    assert seen
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:
        try:
            os.kill(seen[0], 0)
        except ProcessLookupError:
            break
        time.sleep(0.05)
    else:
        pytest.fail(f"the solver process {seen[0]} still runs")
    assert not (tmp_path / "out").exists() and not (tmp_path / "out.csv").exists()
    assert temp_leftovers(tmp_path) == []


def test_the_command_line_option(tmp_path, capsys):
    from shoulder_ros.cli import main as cli_main

    inp = write_bag(tmp_path / "in", session(duration=1.0, rate_hz=100.0, extras=False))
    assert cli_main(["bag", "process", str(inp), "-o", str(tmp_path / "on"), "--pipeline", "on"]) == 0
    assert re.search(r"\b[0-9]+ of [1-9][0-9]* chunks solved in a second process \(--pipeline\)",
                     capsys.readouterr().out)
    assert cli_main(["bag", "process", str(inp), "-o", str(tmp_path / "auto")]) == 0
    assert "second process" not in capsys.readouterr().out  # auto: a short bag stays in one process
    assert_same_bags(tmp_path / "on", tmp_path / "auto")
    assert cli_main(["bag", "process", str(inp), "-o", str(tmp_path / "x"), "--pipeline", "on", "--per-sample"]) == 2
    assert "--pipeline solves the chunks of the batch path; --per-sample has none" in capsys.readouterr().err
