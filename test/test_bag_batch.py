"""``bag process`` in chunks through the batch path against the per-sample stream, bag for bag.

The reference is ``bag process`` with ``batch=False`` (``--per-sample``): every sample through
:meth:`StabilityStream.process` as the node runs it (itself checked against a direct stream in
test_bag_process.py). The chunked run must give the same messages at the same log times, each
number within 1e-9 of its field's scale over the bag, the same counts and the same table,
whatever the chunk size and whatever lies between the samples (hand loads, wrenches, NaN
samples, gaps, pauses, out-of-order and duplicate stamps, a new timeline, bytes that are not a
JointState).
"""

from __future__ import annotations

import csv
import json
import math
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from shoulder_ros.bag import ProcessOptions, process_bag
from shoulder_ros.bag.columns import _leaves  # the leaves of a decoded message, list indices in the path
from shoulder_ros.model import ShoulderModel
from shoulder_ros.model.chunked import ChunkedStream
from shoulder_ros.model.core import Result
from shoulder_ros.model.stream import DEFAULT_JOINT_NAMES, Rejection, StabilityStream, StreamOutput
from shoulder_ros.motions import builtin_motion

from ros_support import child_env
from test_bag_process import F64, JS, MS, T0, WS, joint_state, read_bag, session, temp_leftovers, wrench, write_bag

from shoulder_ros import codec

ESTIMATE = "shoulder_msgs/msg/StabilityEstimate"
TOL = 1e-9
#: the anterior capacity used: its QP (with the fibres' force-length factors of the default preset)
#: moves by up to about 1e7 times the rounding of the muscle lengths it is given
TOL_FIELD = {"anterior_capacity": 1e-8, "anterior_capacity_used": 1e-8}
#: fields of timing, not of the result
TIMING = {"compute_time", "compute_time_p50_ms", "compute_time_p99_ms", "compute_time_us"}


# -- comparing two bags ---------------------------------------------------------------------
def _field(path):
    """The path without list indices: the field whose scale bounds the tolerance."""
    return tuple(p for p in path if not isinstance(p, int))


def compare_bags(ref_path, got_path, inputs) -> dict:
    """Assert that two processed bags hold the same messages to TOL; returns counts of what was compared.

    ``inputs``: the topics of the input bag (copied byte for byte).
    """
    ref, got = read_bag(ref_path), read_bag(got_path)
    assert set(ref) == set(got)
    from rosbags.rosbag2 import Reader

    with Reader(ref_path) as r:
        types = {c.topic: c.msgtype for c in r.connections}
    stats = {"messages": 0, "numbers": 0}
    for topic, msgs in ref.items():
        other = got[topic]
        assert [t for t, _ in msgs] == [t for t, _ in other], topic
        if topic in inputs or topic.startswith("/recorded"):
            assert msgs == other, f"input {topic} not copied byte for byte"
            continue
        decoded_ref = [codec.plain(codec.deserialize(raw, types[topic])) for _, raw in msgs]
        decoded_got = [codec.plain(codec.deserialize(raw, types[topic])) for _, raw in other]
        scale = {}
        for d in decoded_ref:
            for path, v in _leaves(d):
                if isinstance(v, float):
                    key = _field(path)
                    scale[key] = max(scale.get(key, 1.0), abs(v) if math.isfinite(v) else 1.0)
        for k, (a, b) in enumerate(zip(decoded_ref, decoded_got)):
            la, lb = list(_leaves(a)), list(_leaves(b))
            assert [p for p, _ in la] == [p for p, _ in lb], (topic, k)
            for (path, x), (_, y) in zip(la, lb):
                if path and path[-1] in TIMING:
                    continue
                if topic.endswith("diagnostics") and path[-1] == "value":
                    continue  # compared below, key by key
                if isinstance(x, float) and not isinstance(x, bool):
                    tol = TOL_FIELD.get(path[-1], TOL)
                    assert abs(x - y) <= tol * scale[_field(path)], (topic, k, path, x, y)
                    stats["numbers"] += 1
                else:
                    assert x == y, (topic, k, path, x, y)
            if topic.endswith("diagnostics"):
                va = {v["key"]: v["value"] for v in a["status"][0]["values"]}
                vb = {v["key"]: v["value"] for v in b["status"][0]["values"]}
                assert va.keys() == vb.keys()
                for key in va:
                    if key in TIMING:
                        continue
                    if key == "stability_demand_last_Pa2":
                        assert float(va[key]) == pytest.approx(float(vb[key]), rel=1e-5, abs=1e-6 * scale.get(
                            ("status", "values", "value"), 1.0)), key
                    else:
                        assert va[key] == vb[key], (k, key, va[key], vb[key])
            stats["messages"] += 1
    return stats


def compare_tables(ref_csv, got_csv):
    with open(ref_csv) as f:
        ref = list(csv.DictReader(f))
    with open(got_csv) as f:
        got = list(csv.DictReader(f))
    assert len(ref) == len(got) and ref and list(ref[0]) == list(got[0])
    cols = list(ref[0])
    scale = {c: max([1.0] + [abs(float(r[c])) for r in ref if _number(r[c])]) for c in cols}
    for a, b in zip(ref, got):
        for c in cols:
            if c in TIMING:
                continue
            if _number(a[c]) and _number(b[c]) and any(ch in a[c] + b[c] for ch in ".en"):
                # %.9g: the 9th digit may round either way
                assert abs(float(a[c]) - float(b[c])) <= 1e-8 * scale[c] + 1e-9 * abs(float(a[c])), (c, a[c], b[c])
            else:
                assert a[c] == b[c], (c, a[c], b[c])


def _number(s) -> bool:
    try:
        float(s)
        return True
    except ValueError:
        return False


def both(tmp_path, records, chunk, parameters=None, csv_out=True):
    """Process ``records`` per sample and in chunks; returns (summary per sample, chunked, model)."""
    inp = write_bag(tmp_path / "in", records)
    params = parameters or {}
    ref = process_bag(inp, tmp_path / "ref", ProcessOptions(parameters=params, batch=False),
                      csv=tmp_path / "ref.csv" if csv_out else None)
    got = process_bag(inp, tmp_path / "got", ProcessOptions(parameters=params, batch=True, chunk_samples=chunk),
                      csv=tmp_path / "got.csv" if csv_out else None)
    from shoulder_ros.runtime import model_from_parameters

    return ref, got, model_from_parameters(ProcessOptions(parameters=params).validated().parameters)


def assert_same_summary(ref, got):
    a, b = ref.as_dict(), got.as_dict()
    for d in (a, b):
        d.pop("elapsed_s")
        d.pop("output")
        d.pop("csv")
    assert a.pop("chunks") == 0 and a.pop("chunks_replayed") == 0  # the per-sample run solves no chunk
    assert b.pop("chunks") >= 1 and b.pop("chunks_replayed") == 0
    assert a == b


# -- bags -------------------------------------------------------------------------------------
def faulty_session(rate_hz=200.0, duration=3.0):
    """The paper's motion with everything the stream must judge in order between its samples."""
    t, q = builtin_motion("abduction_external_rotation", duration=duration, rate_hz=rate_hz)
    step = int(round(1e9 / rate_hz))
    recs = []
    k_out = set(range(40, 44))  # out of order: stamped before the last processed sample
    gap = set(range(60, 66))  # never recorded: lost
    for k, (tk, qk) in enumerate(zip(t, q)):
        ns = T0 + int(round(tk * 1e9))
        log = ns + 2 * MS
        if k in gap:
            continue
        if k >= 300:  # a pause longer than the session gap, then the session goes on
            ns += 3_000_000_000
            log += 3_000_000_000
        pos = list(qk)
        if k % 37 == 5:
            pos[1] = float("nan")
        if k in k_out:
            ns -= 30 * step
        recs.append(("/joint_states", JS, log, joint_state(ns, pos)))
        if k == 120:  # a glitch: a rate beyond any motion, the estimator restarts
            recs.append(("/joint_states", JS, log + 1, joint_state(ns + 100_000, pos, velocity=(0.0, 300.0, 0.0))))
        if 200 <= k < 230:  # measured rates for a while
            recs.append(("/joint_states", JS, log + 1, joint_state(ns + 100_000, pos, velocity=(0.1, -0.2, 0.3))))
        if k == 80:  # the same stamp again
            recs.append(("/joint_states", JS, log + 1, joint_state(ns, pos)))
        if k == 90:
            recs.append(("/joint_states", JS, log + 1, joint_state(ns + 1, pos[:2], names=PARTIAL)))
        if k == 100:
            recs.append(("/joint_states", JS, log + 1, b"\x00\x01 not a JointState"))
        if k == 110:  # no stamp: the log time is used
            recs.append(("/joint_states", JS, log + 3, joint_state(0, pos)))
        if k % 7 == 3:
            recs.append(("/hand_load", F64, log + 1, {"data": 0.5 * (k % 5)}))
        if k % 11 == 4:
            recs.append(("/interaction_wrench", WS, log + 2,
                         wrench(ns, (3.0 * math.sin(k / 9), -4.0, 1.0), (0.05, 0.0, -0.02))))
        if k == 150:
            recs.append(("/hand_load", F64, log + 1, {"data": float("nan")}))  # rejected aux input
            recs.append(("/interaction_wrench", WS, log + 2, wrench(ns, (1.0, 0.0, 0.0), frame="world")))
    # a new timeline: the stamps jump back by 10 s and go on from there (a replay that loops)
    last_log = recs[-1][2]
    for j in range(30):
        ns = T0 - 10_000_000_000 + j * step
        recs.append(("/joint_states", JS, last_log + (j + 1) * step, joint_state(ns, q[j])))
    return sorted(recs, key=lambda r: r[2])


PARTIAL = DEFAULT_JOINT_NAMES[:2]


@pytest.mark.parametrize("chunk", [1, 7, 256])
def test_chunked_bag_equals_the_per_sample_bag_with_loads_between_samples(tmp_path, chunk):
    records = session(duration=2.0, rate_hz=200.0)
    ref, got, model = both(tmp_path, records, chunk)
    assert ref.processed == got.processed == 401 and got.hand_load.accepted == 20 and got.wrench.accepted == 40
    assert_same_summary(ref, got)
    stats = compare_bags(tmp_path / "ref", tmp_path / "got", set(read_bag(tmp_path / "in")))
    assert stats["messages"] > 7 * 401 and stats["numbers"] > 100_000
    compare_tables(tmp_path / "ref.csv", tmp_path / "got.csv")
    assert temp_leftovers(tmp_path) == []


@pytest.mark.parametrize("chunk", [5, 64])
def test_chunked_bag_equals_the_per_sample_bag_with_faults_gaps_and_a_new_timeline(tmp_path, chunk):
    records = faulty_session()
    ref, got, model = both(tmp_path, records, chunk)
    r = got.joint.rejected
    # four late samples, then the nine of the new timeline before it is taken as one
    assert r["non_finite"] > 10 and r["out_of_order"] >= 4 + 8 and r["duplicate_stamp"] == 1
    assert r["missing_joint"] == 1 and r["undecodable"] == 1 and r["rate_out_of_range"] >= 1
    assert got.lost_from_stamp_gaps >= 6 and got.pauses >= 1 and got.zero_stamps == 1
    assert got.hand_load.rejected["hand_load_non_finite"] == 1 and got.wrench.rejected["wrench_wrong_frame"] == 1
    assert_same_summary(ref, got)
    compare_bags(tmp_path / "ref", tmp_path / "got", set(read_bag(tmp_path / "in")))
    compare_tables(tmp_path / "ref.csv", tmp_path / "got.csv")
    diag = [codec.plain(codec.deserialize(raw, "diagnostic_msgs/msg/DiagnosticArray"))
            for _, raw in read_bag(tmp_path / "got")["/diagnostics"]]
    final = {v["key"]: v["value"] for v in diag[-1]["status"][0]["values"]}
    assert final["timeline_resyncs"] == "1"


def test_paper_preset_and_an_elbow_joint_with_a_force_sensor(tmp_path):
    t, q = builtin_motion("abduction_external_rotation", duration=2.0, rate_hz=200.0)
    names = DEFAULT_JOINT_NAMES + ("elbow",)
    recs = []
    for k, (tk, qk) in enumerate(zip(t, q)):
        ns = T0 + int(round(tk * 1e9))
        elbow = 0.0 if k < 50 else 0.9 * math.sin(k / 60.0) ** 2  # straight, then flexing
        recs.append(("/joint_states", JS, ns + MS, joint_state(ns, list(qk) + [elbow], names=names)))
        if k % 10 == 0:
            frame = "ft_sensor" if k % 20 == 0 else "humerus"
            recs.append(("/interaction_wrench", WS, ns + MS + 1, wrench(ns, (1.0, -6.0, 2.0), (0.1, 0.0, 0.0),
                                                                        frame=frame)))
    params = {"preset": "paper", "elbow_joint_name": "elbow", "wrench_sensor_frame": "ft_sensor",
              "wrench_sensor_translation": [0.0, -0.25, 0.02], "wrench_sensor_rotation": [0.0, 0.0, 0.0, 1.0]}
    ref, got, model = both(tmp_path, sorted(recs, key=lambda r: r[2]), 32, params)
    assert got.processed == 401 and got.wrench.accepted == 41
    assert_same_summary(ref, got)
    compare_bags(tmp_path / "ref", tmp_path / "got", set(read_bag(tmp_path / "in")))
    compare_tables(tmp_path / "ref.csv", tmp_path / "got.csv")


# -- the chunked stream itself ----------------------------------------------------------------
def _feed(stream_like, samples, chunked: bool):
    out = []
    pending = []
    for kind, args in samples:
        if kind == "hand":
            stream_like.add_hand_load(*args)
        elif not chunked:
            out.append(stream_like.process(*args))
        else:
            pending.append(stream_like.stage(*args))
            if stream_like.full:
                out += _resolve(stream_like, pending)
                pending = []
    if chunked:
        out += _resolve(stream_like, pending)
    return out


def _resolve(c, pending):
    res = c.solve()
    if c.replayed is not None:
        return c.replayed
    return [p if isinstance(p, Rejection) else res[p] for p in pending]


class _Fragile(ShoulderModel):
    """A model whose results turn NaN when the hand holds more than 3 kg."""

    def _mass_properties(self, st, m, hl, ef=None):
        mp = super()._mass_properties(st, m, hl, ef)
        bad = np.asarray(hl) > 3.0
        if np.any(bad):
            return type(mp)(np.where(bad, np.nan, mp.mass) if m.batch else float("nan"), mp.com, mp.inertia)
        return mp


def _fragile_model():
    base = ShoulderModel.from_config()
    return _Fragile(base.anatomy, base.settings)


def test_a_sample_rejected_after_its_solve_replays_the_chunk_through_the_stream():
    # Samples with more than 3 kg in the hand are rejected after their solve and do not become
    # the stream's last stamp, so a repeat of their stamp is solved (not a duplicate). The
    # chunk with them is replayed sample by sample.
    J = list(DEFAULT_JOINT_NAMES)
    samples = []
    for k in range(60):
        ns = (k + 1) * 5 * MS
        if k in (20, 40):
            samples.append(("hand", (ns - 1, 5.0 if k == 20 else 1.0)))
        pose = [0.1, 0.5 + 0.01 * k, -0.2]
        samples.append(("sample", (ns, J, pose, (), None, 0.0)))
        if 20 <= k < 40 and k % 5 == 0:
            samples.append(("sample", (ns, J, pose, (), None, 0.0)))  # the same stamp again
    a = StabilityStream(_fragile_model())
    ref = _feed(a, samples, False)
    c = ChunkedStream(StabilityStream(_fragile_model()), 16)
    got = _feed(c, samples, True)
    assert c.fallbacks >= 1
    assert [type(x) for x in ref] == [type(x) for x in got]
    assert sum(isinstance(x, Rejection) and x.reason == "non_finite_output" for x in ref) >= 20
    assert a.stats.rejected == c.stream.stats.rejected and a.stats.processed == c.stream.stats.processed
    for x, y in zip(ref, got):
        if isinstance(x, StreamOutput):
            np.testing.assert_allclose(y.result.muscle_forces, x.result.muscle_forces, rtol=0, atol=1e-9)
            assert int(x.result.state) == int(y.result.state) and x.stamp_ns == y.stamp_ns
        else:
            assert x.reason == y.reason


def test_a_replayed_chunk_is_counted_in_the_bag_summary(tmp_path):
    # a hand load of 5 kg for part of the session: its chunks replay through the stream, the
    # summary says how many, and the bag equals the per-sample run's
    records = [r for r in session(duration=1.0, extras=False)]
    records += [("/hand_load", F64, T0 + 400 * MS, {"data": 5.0}), ("/hand_load", F64, T0 + 600 * MS, {"data": 1.0})]
    bag = write_bag(tmp_path / "in", records)
    got = process_bag(bag, tmp_path / "chunked", ProcessOptions(chunk_samples=16), model=_fragile_model())
    ref = process_bag(bag, tmp_path / "per_sample", ProcessOptions(batch=False), model=_fragile_model())
    assert 1 <= got.chunks_replayed < got.chunks and ref.chunks == ref.chunks_replayed == 0, got.lines()
    assert f"{got.chunks_replayed} of {got.chunks} chunks replayed sample by sample" in "\n".join(got.lines())
    assert got.joint.rejected["non_finite_output"] == ref.joint.rejected["non_finite_output"] >= 15
    compare_bags(tmp_path / "per_sample", tmp_path / "chunked", set(read_bag(bag)))


def test_chunked_stream_equals_the_stream_field_by_field_and_its_counters():
    t, q = builtin_motion("abduction_external_rotation", duration=3.0, rate_hz=250.0)
    J = list(DEFAULT_JOINT_NAMES)
    samples = []
    for k, (tk, qk) in enumerate(zip(t, q)):
        if k % 50 == 10:
            samples.append(("hand", (T0 + int(round(tk * 1e9)) - 1, 0.3 * (k // 50))))
        samples.append(("sample", (T0 + int(round(tk * 1e9)), J, list(qk), (), None, 0.0)))
    a = StabilityStream(ShoulderModel.from_config())
    ref = _feed(a, samples, False)
    c = ChunkedStream(StabilityStream(ShoulderModel.from_config()), 100)
    got = _feed(c, samples, True)
    assert c.fallbacks == 0 and len(ref) == len(got) == len(t)
    A = Result.stack([o.result for o in ref])
    B = Result.stack([o.result for o in got])
    for name, x in A.as_dict().items():
        y = getattr(B, name)
        if name == "compute_time":
            continue
        if np.asarray(x).dtype.kind in "biu":
            np.testing.assert_array_equal(x, y, err_msg=name)
        else:
            scale = max(1.0, float(np.abs(x).max()))
            np.testing.assert_allclose(y, x, rtol=0, atol=TOL_FIELD.get(name, TOL) * scale, err_msg=name)
    for o, p in zip(ref, got):
        assert (o.stamp_ns, o.settling, o.hand_load_kg, o.wrench_applied) == \
            (p.stamp_ns, p.settling, p.hand_load_kg, p.wrench_applied)
    sa, sb = vars(a.stats), vars(c.stream.stats)
    for key in sa:
        if key not in ("compute_times", "receive_times", "last_demand"):
            assert sa[key] == sb[key], key
    assert list(sa["receive_times"]) == list(sb["receive_times"])


def test_chunk_options_are_validated(tmp_path):
    with pytest.raises(ValueError, match=r"chunk_samples \(--chunk\).*got 0"):
        ProcessOptions(batch=True, chunk_samples=0).validated()
    with pytest.raises(ValueError, match=r"chunk_samples.*got 2\.5"):
        ProcessOptions(batch=True, chunk_samples=2.5).validated()
    with pytest.raises(ValueError, match="batch must be true or false, got 'yes'"):
        ProcessOptions(batch="yes").validated()
    with pytest.raises(ValueError, match="chunk must be a whole number"):
        ChunkedStream(StabilityStream(ShoulderModel.from_config()), 0)


# -- memory bounded by the chunk --------------------------------------------------------------
_RSS_CHILD = textwrap.dedent("""
    import json, resource, sys
    from pathlib import Path
    from shoulder_ros.bag import ProcessOptions, process_bag

    work = Path(sys.argv[1])
    opts = ProcessOptions(parameters={"preset": "paper", "stability_demand": False}, batch=True,
                          chunk_samples=512)
    process_bag(work / "tiny.mcap", work / "tiny", opts)  # imports, the model, one chunk
    base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    s = process_bag(work / "in.mcap", work / "out", opts, csv=work / "out.csv")
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    print(json.dumps({"processed": s.processed, "base_kb": base, "peak_kb": peak}))
""")


@pytest.mark.slow
def test_memory_is_bounded_by_the_chunk_not_the_bag(tmp_path):
    from shoulder_ros.bag.motion import write_motion_bag
    from shoulder_ros.motions import varied_motion

    def start(n):
        work = tmp_path / str(n)
        work.mkdir()
        write_motion_bag(work / "tiny.mcap", *varied_motion(600, 1000.0, seed=3))
        write_motion_bag(work / "in.mcap", *varied_motion(n, 1000.0, seed=3))
        return subprocess.Popen([sys.executable, "-c", _RSS_CHILD, str(work)], stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True, env=child_env())

    def result(p):
        out, err = p.communicate(timeout=1200)
        assert p.returncode == 0, err[-3000:]
        return json.loads(out.strip().splitlines()[-1])

    # each size in its own process (its own high-water mark), both at once
    procs = [start(20_000), start(200_000)]
    small, large = (result(p) for p in procs)
    assert small["processed"] == 20_000 and large["processed"] == 200_000
    grown_small = small["peak_kb"] - small["base_kb"]
    grown_large = large["peak_kb"] - large["base_kb"]
    # ten times the samples: memory that followed the bag would grow ten times (a run that
    # kept every sample's seven messages, about 3 kB, would take 600 MB more at 2e5 samples)
    assert grown_large < max(2.0 * grown_small, 16_000), (small, large)


# -- the chunk's messages at once --------------------------------------------------------------
@pytest.mark.parametrize("preset", [None, "paper"])
def test_chunk_encoder_writes_the_bytes_of_the_per_sample_messages(preset):
    from shoulder_ros import outputs
    from shoulder_ros.bag.columns import ChunkEncoder

    model = ShoulderModel.from_config(preset=preset) if preset else ShoulderModel.from_config()
    t, q = builtin_motion("abduction_external_rotation", duration=1.0, rate_hz=300.0)
    c = ChunkedStream(StabilityStream(model), 400)
    for k, (tk, qk) in enumerate(zip(t, q)):
        if k == 150:
            c.add_hand_load(T0 + int(round(tk * 1e9)), 2.5)
        c.stage(T0 + int(round(tk * 1e9)), DEFAULT_JOINT_NAMES, list(qk), (), monotonic_s=0.0)
    chunk = c.solve()
    assert len(chunk) == len(t)
    store = codec.typestore()
    mode = model.settings.load_sharing_mode
    enc = ChunkEncoder(chunk.output(0), "glenoid", mode, model, store)
    assert enc.ok
    encoded = enc.encode(chunk)
    assert encoded is not None and enc.mismatches == 0
    assert [rel for rel, _ in encoded] == list(outputs.TOPICS)
    for k in range(len(chunk)):
        ref = outputs.sample_messages(chunk.output(k), "glenoid", mode, model)
        for (rel, buf), (_, typ, fields) in zip(encoded, ref):
            assert buf[k].tobytes() == codec.serialize(typ, fields, store), (k, rel)
    # only the chosen topics (the node's output_topics) are laid out and encoded
    chosen = [outputs.STABILITY_TOPIC, outputs.CONTACT_TOPIC]
    few = ChunkEncoder(chunk.output(0), "glenoid", mode, model, store, chosen)
    got = few.encode(chunk)
    assert [rel for rel, _ in got] == [rel for rel in outputs.TOPICS if rel in chosen] and few.mismatches == 0
    for rel, buf in got:
        assert np.array_equal(buf, dict(encoded)[rel])
    # a chunk whose first sample differs from its per-sample bytes (here: a result field
    # changed behind the table's back) turns the encoder off instead of writing wrong bytes
    chunk.result.anterior_margin = chunk.result.anterior_margin.copy()
    chunk.result.anterior_margin[0] += 1.0
    monkey = chunk.output
    chunk.output = lambda k: (lambda o: (setattr(o.result, "anterior_margin", np.float64(-5.0)), o)[1])(monkey(k))
    assert enc.encode(chunk) is None and enc.mismatches == 1 and not enc.ok


def test_the_command_line_batch_option(tmp_path, capsys):
    from test_bag_process import run_cli

    inp = write_bag(tmp_path / "in", session(duration=1.0, rate_hz=100.0))
    code, _, err = run_cli(capsys, "process", inp, "-o", tmp_path / "ref", "--csv", tmp_path / "ref.csv",
                           "--per-sample")
    assert code == 0, err
    code, text, err = run_cli(capsys, "process", inp, "-o", tmp_path / "got", "--csv", tmp_path / "got.csv",
                              "--chunk", "16")  # the batch path is the default
    assert code == 0, err
    assert "/joint_states: 101 read = 101 processed" in text
    compare_bags(tmp_path / "ref", tmp_path / "got", set(read_bag(inp)))
    compare_tables(tmp_path / "ref.csv", tmp_path / "got.csv")
    code, _, err = run_cli(capsys, "process", inp, "-o", tmp_path / "again", "--batch")  # explicit, the same
    assert code == 0, err
    compare_bags(tmp_path / "got", tmp_path / "again", set(read_bag(inp)))
    code, _, err = run_cli(capsys, "process", inp, "-o", tmp_path / "bad", "--chunk", "0")
    assert code == 2 and "chunk_samples (--chunk) must be a whole number of samples in [1, 100000], got 0" in err
    code, _, err = run_cli(capsys, "process", inp, "-o", tmp_path / "bad", "--per-sample", "--chunk", "16")
    assert code == 2 and "--per-sample has none" in err
    with pytest.raises(SystemExit) as exc:  # argparse's usage error
        run_cli(capsys, "process", inp, "-o", tmp_path / "bad", "--per-sample", "--batch")
    assert exc.value.code == 2 and "not allowed with argument" in capsys.readouterr().err
    assert not (tmp_path / "bad").exists()


def test_a_sample_whose_marker_cannot_be_built_is_counted_alike(tmp_path, monkeypatch):
    # a message that cannot be built (never seen: the results are finite) rejects its sample as
    # output_error on both paths: none of its messages written, no table row
    from shoulder_ros import outputs
    from shoulder_ros.codec import MessageBuildError

    real = outputs.marker_array

    def flaky(out, anatomy, frame_id="glenoid"):
        if (out.stamp_ns // 10_000_000) % 3 == 0:
            raise MessageBuildError(f"marker of {out.stamp_ns} refused for the test")
        return real(out, anatomy, frame_id)

    monkeypatch.setattr(outputs, "marker_array", flaky)
    records = session(duration=1.0, rate_hz=100.0, extras=False)
    ref, got, model = both(tmp_path, records, 16)
    assert got.joint.rejected["output_error"] == ref.joint.rejected["output_error"] > 3
    assert_same_summary(ref, got)
    compare_bags(tmp_path / "ref", tmp_path / "got", set(read_bag(tmp_path / "in")))
    compare_tables(tmp_path / "ref.csv", tmp_path / "got.csv")


# -- JointState from its bytes -------------------------------------------------------------------
def test_joint_state_decoder_gives_rosbags_values_or_leaves_the_bytes_to_rosbags():
    from shoulder_ros.bag.jointstate import decode_joint_state

    rng = np.random.default_rng(5)
    store = codec.typestore()
    checked = 0
    for k in range(300):
        n = int(rng.integers(0, 6))
        names = ["".join(rng.choice(list("abcdéü_xyz"), size=int(rng.integers(0, 12)))) for _ in range(n)]
        fields = {"header": {"stamp": {"sec": int(rng.integers(-5, 2**31 - 1)), "nanosec": int(rng.integers(0, 10**9))},
                             "frame_id": "f" * int(rng.integers(0, 7))},
                  "name": names, "position": rng.normal(size=int(rng.integers(0, 6))).tolist(),
                  "velocity": rng.normal(size=int(rng.integers(0, 6))).tolist(),
                  "effort": rng.normal(size=int(rng.integers(0, 4))).tolist()}
        if k % 7 == 0:
            fields["position"][:1] = [float("nan")]
        raw = codec.serialize(JS, fields, store, finite=False)
        ref = codec.deserialize(raw, JS, store)
        got = decode_joint_state(raw)
        assert got is not None
        stamp, nm, pos, vel = got
        assert stamp == ref.header.stamp.sec * 1_000_000_000 + ref.header.stamp.nanosec
        assert nm == list(ref.name)
        np.testing.assert_array_equal(pos, ref.position)
        np.testing.assert_array_equal(vel, ref.velocity)
        checked += 1
        # damaged: cut short, a length running past the end, a byte of text changed, big-endian
        # marked: rosbags' values or None (rosbags then decodes them or refuses them)
        for bad in (raw[:len(raw) // 2], raw[:-9], raw[:12] + b"\xff\xff\xff\x7f" + raw[16:],
                    raw[:16] + b"\xff" + raw[17:], raw[:24] + b"\xfe" + raw[25:], b"\x00\x00" + raw[2:]):
            got = decode_joint_state(bad)
            try:
                ref = codec.deserialize(bad, JS, store)
            except Exception:  # noqa: BLE001 - undecodable for rosbags: must be for the fast path too
                assert got is None
                continue
            if got is not None:
                assert got[0] == ref.header.stamp.sec * 1_000_000_000 + ref.header.stamp.nanosec
                assert got[1] == list(ref.name)
                np.testing.assert_array_equal(got[2], ref.position)
                np.testing.assert_array_equal(got[3], ref.velocity)
    assert checked == 300
