"""Throughput of ``bag process`` on a bag of JointState samples (samples per second).

    .venv/bin/python benchmarks/bag_throughput.py                   # 100 000 samples (100 s at 1 kHz)
    .venv/bin/python benchmarks/bag_throughput.py --samples 20000 --csv
    .venv/bin/python benchmarks/bag_throughput.py --samples 10000000 --paths batch --batch-reference 100000

The input bag (mcap) is written first, outside the timing; each run reads it, solves every
sample, and writes every output topic (and the table with ``--csv``), end to end: the
per-sample path (the stream, sample by sample, as the node runs it) and the chunked batch path,
on the same bag in the same run, with ``solve_batch`` on the same samples and the cost of each
stage of the chunked path. Same figures as ``shoulder-stability bench --part bag``.
"""

from __future__ import annotations

import argparse
import gc
import shutil
import sys
import tempfile
import threading
import time
from pathlib import Path

from _common import SIZES, finish, machine

from shoulder_ros.motions import varied_motion


def bench_bag(n: int = 100000, rate_hz: float = 1000.0, *, workdir=None, csv: bool = False,
              paths=("per_sample", "batch", "pipeline"), chunk: int = 1024, stages: int = 20000,
              batch_reference: int = 100000, parameters=None) -> dict:
    """Throughput of ``bag process`` on a bag of ``n`` JointState samples of a varied motion.

    The bag (mcap) is written first (``write_s``, not part of the figure); each run reads it,
    solves every sample, writes every per-sample topic, the markers (30 Hz) and the diagnostics
    to a new bag (and the per-sample table with ``csv``), end to end. ``paths``: the per-sample
    path (``batch=False``, the stream as the node runs it), the chunked batch path in this
    process (``batch=True``, ``chunk`` samples per chunk, ``pipeline=False``) and the same with
    the chunks solved in a second process (``pipeline=True``: its CPU time is counted too), each
    timed on the same bag in this run.
    ``batch_reference``: ``solve_batch`` on the first that many samples (the rate the chunked
    path is compared with; 0: not run). ``stages``: the cost of each stage of the chunked path,
    per sample, measured apart on the first that many samples (reading and decoding, the
    chunked solve, the message dictionaries, their CDR bytes, the markers, the bag writer;
    0: not measured). ``parameters``: node parameters (default: the node's defaults).
    """
    from shoulder_ros.bag.motion import write_motion_bag  # noqa: PLC0415
    from shoulder_ros.bag.process import ProcessOptions, process_bag  # noqa: PLC0415

    params = dict(parameters or {})
    own = workdir is None
    work = Path(tempfile.mkdtemp(prefix="shoulder_bench_bag_") if own else workdir)
    out = {"samples": n, "chunk": chunk, "csv": csv, "parameters": params, "runs": {}}
    try:
        t, q = varied_motion(n, rate_hz, seed=3)
        t0 = time.perf_counter()
        write_motion_bag(work / "input.mcap", t, q, overwrite=True)
        out["write_s"] = time.perf_counter() - t0
        m = min(n, batch_reference)
        t, q = t[:m] - t[0], q[:m].copy()  # the motion itself is not kept while the bag is processed
        gc.collect()
        for name in paths:
            if name not in PATHS:
                raise ValueError(f"paths must name {', '.join(PATHS)}, got {name!r}")
            opts = ProcessOptions(parameters=params, overwrite=True, batch=name != "per_sample", chunk_samples=chunk,
                                  pipeline=name == "pipeline")
            out_bag = work / f"output_{name}"
            t0, c0 = time.perf_counter(), _cpu_s()
            with _ResidentPeak() as rss:
                summary = process_bag(work / "input.mcap", out_bag, opts,
                                      csv=(work / f"output_{name}.csv") if csv else None)
            el = time.perf_counter() - t0
            out["runs"][name] = {"seconds": el, "samples_per_s": summary.processed / el,
                                 "cpu_s": _cpu_s() - c0,
                                 "processed": summary.processed, "rejected": summary.rejected,
                                 "messages_written": sum(summary.written.values()),
                                 "output_mb": sum(f.stat().st_size for f in out_bag.rglob("*") if f.is_file()) / 2**20,
                                 "rss_start_mb": rss.start_mb, "rss_peak_mb": rss.peak_mb}
            shutil.rmtree(out_bag, ignore_errors=True)
        if batch_reference:
            from shoulder_ros.runtime import model_from_parameters  # noqa: PLC0415

            model = model_from_parameters(ProcessOptions(parameters=params).validated().parameters)
            t0 = time.perf_counter()
            model.solve_batch(t, q)
            el = time.perf_counter() - t0
            out["solve_batch"] = {"samples": m, "seconds": el, "samples_per_s": m / el}
        del t, q
        if stages:
            out["stages_us"] = _bag_stages(work / "input.mcap", min(n, stages), params, chunk)
        runs = out["runs"]
        if "batch" in runs and "per_sample" in runs:
            out["speedup"] = runs["batch"]["samples_per_s"] / runs["per_sample"]["samples_per_s"]
        if "batch" in runs and "solve_batch" in out:
            out["of_solve_batch"] = runs["batch"]["samples_per_s"] / out["solve_batch"]["samples_per_s"]
        if "pipeline" in runs and "per_sample" in runs:
            out["pipeline_speedup"] = runs["pipeline"]["samples_per_s"] / runs["per_sample"]["samples_per_s"]
        if "pipeline" in runs and "solve_batch" in out:
            out["pipeline_of_solve_batch"] = runs["pipeline"]["samples_per_s"] / out["solve_batch"]["samples_per_s"]
        first = runs.get("batch") or runs.get("per_sample")  # the figures of earlier reports
        if first:
            out.update(seconds=first["seconds"], samples_per_s=first["samples_per_s"], processed=first["processed"],
                       rejected=first["rejected"], messages_written=first["messages_written"])
        return out
    finally:
        if own:
            shutil.rmtree(work, ignore_errors=True)


def _bag_stages(bag, n: int, params: dict, chunk: int) -> dict:
    """Microseconds per sample of each stage of the chunked ``bag process``, on the first ``n`` samples.

    ``read_decode``: reading the bag and decoding the JointState (:mod:`shoulder_ros.bag.jointstate`,
    as ``--batch`` does); ``solve``: the chunked stream
    (checks, rates, the batch solve, hysteresis); ``encode``: the chunk's messages as CDR bytes at
    once (:class:`~shoulder_ros.bag.columns.ChunkEncoder`), against ``message_dicts`` plus ``cdr``,
    the same bytes through the per-sample dictionaries (the per-sample path's way); ``markers``:
    the marker arrays at 30 Hz as ``bag process`` writes them (the dictionaries, their bytes
    through :class:`~shoulder_ros.codec.TemplateWriter`), against ``markers_serialize``, the same
    bytes through :func:`~shoulder_ros.codec.serialize` (the per-sample path's way);
    ``bag_writer``: writing the seven per-sample messages a chunk at a time, as ``bag process``
    does (:meth:`~shoulder_ros.bag.writer.BagWriter.write_many`), against ``bag_writer_each``,
    the same messages one :meth:`~shoulder_ros.bag.writer.BagWriter.write` call each, and
    ``rosbags_writer``, rosbags' own ``Writer.write`` on each.
    """
    from shoulder_ros import outputs  # noqa: PLC0415
    from shoulder_ros.bag.columns import ChunkEncoder  # noqa: PLC0415
    from shoulder_ros.bag.jointstate import decode_joint_state  # noqa: PLC0415
    from shoulder_ros.bag.process import JOINT_STATE_TYPE, ProcessOptions  # noqa: PLC0415
    from shoulder_ros.bag.reader import open_bag, read_messages  # noqa: PLC0415
    from shoulder_ros.bag.writer import BagWriter, reliable_qos  # noqa: PLC0415
    from shoulder_ros.codec import TemplateWriter, deserialize, serialize, typestore  # noqa: PLC0415
    from shoulder_ros.model.chunked import ChunkedStream  # noqa: PLC0415
    from shoulder_ros.runtime import model_from_parameters, stream_from_parameters  # noqa: PLC0415

    store = typestore()
    opts = ProcessOptions(parameters=params).validated()
    model = model_from_parameters(opts.parameters)
    stream = stream_from_parameters(opts.parameters, model)
    frame, mode = opts.parameter("frame_id"), model.settings.load_sharing_mode
    us = {}
    t0 = time.perf_counter()
    reader = open_bag(bag)
    msgs = []
    try:
        for _, log_ns, raw in read_messages(reader, path=bag):
            got = decode_joint_state(raw)  # as bag process --batch: rosbags for anything unusual
            if got is None:
                m = deserialize(raw, JOINT_STATE_TYPE, store)
                got = (m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec, m.name, m.position, m.velocity)
            msgs.append((log_ns, got))
            if len(msgs) >= n:
                break
    finally:
        reader.close()
    n = len(msgs)
    us["read_decode"] = (time.perf_counter() - t0) / n * 1e6
    c = ChunkedStream(stream, chunk)
    chunks = []
    t0 = time.perf_counter()
    for log_ns, m in msgs:
        c.stage(*m, receive_ns=log_ns, monotonic_s=log_ns * 1e-9)
        if c.full:
            chunks.append(c.solve())
    chunks.append(c.solve())
    chunks = [x for x in chunks if x is not None and len(x)]
    us["solve"] = (time.perf_counter() - t0) / n * 1e6
    t0 = time.perf_counter()
    enc = ChunkEncoder(chunks[0].output(0), frame, mode, model, store)
    us["encoder_setup_ms"] = (time.perf_counter() - t0) * 1e3
    t0 = time.perf_counter()
    encoded = [enc.encode(x) for x in chunks]
    raw = []
    for e in encoded:
        if e is None:
            raise RuntimeError("the chunk encoder refused a chunk of the benchmark")
        rows = [(rel, buf.tobytes(), buf.shape[1]) for rel, buf in e]  # as bag process: a slice per message
        raw.extend([[(rel, data[k * size:(k + 1) * size]) for rel, data, size in rows] for k in range(len(e[0][1]))])
    us["encode"] = (time.perf_counter() - t0) / n * 1e6
    del encoded
    m_ = min(n, 2000)  # the per-sample dictionaries, for comparison
    outs = [x.output(k) for x in chunks for k in range(len(x))][:m_]
    t0 = time.perf_counter()
    dicts = [outputs.sample_messages(o, frame, mode, model) for o in outs]
    us["message_dicts"] = (time.perf_counter() - t0) / m_ * 1e6
    t0 = time.perf_counter()
    for d in dicts:
        for _, typ, fields in d:
            serialize(typ, fields, store)
    us["cdr"] = (time.perf_counter() - t0) / m_ * 1e6
    del dicts
    step = max(1, int(round(1000.0 / 30.0)))  # 30 Hz of a 1 kHz bag
    marker_writer = TemplateWriter(outputs.MARKERS_TYPE, outputs.marker_array(outs[0], model.anatomy, frame),
                                   outputs.MARKER_SAMPLE_FIELDS, store)  # laid out once per run, as bag process
    t0 = time.perf_counter()
    for o in outs[::step]:
        marker_writer(outputs.marker_array(o, model.anatomy, frame))
    us["markers"] = (time.perf_counter() - t0) / m_ * 1e6
    t0 = time.perf_counter()
    for o in outs[::step]:
        serialize(outputs.MARKERS_TYPE, outputs.marker_array(o, model.anatomy, frame), store)
    us["markers_serialize"] = (time.perf_counter() - t0) / m_ * 1e6
    work = Path(tempfile.mkdtemp(prefix="shoulder_bench_stage_"))
    try:
        per = [[("/" + rel, log_ns, data) for rel, data in row] for (log_ns, _), row in zip(msgs, raw)]
        for label in ("bag_writer", "bag_writer_each", "rosbags_writer"):
            w = BagWriter(work / label, store=store).open()
            for rel, typ in outputs.TOPICS.items():
                w.add_topic("/" + rel, typ, qos=[reliable_qos(10)])
            t0 = time.perf_counter()
            if label == "bag_writer":
                for k in range(0, n, chunk):
                    w.write_many([m for row in per[k:k + chunk] for m in row])
            elif label == "bag_writer_each":
                for row in per:
                    for m in row:
                        w.write(*m)
            else:
                conns, rw = w._connections, w._writer  # rosbags' Writer under it
                for row in per:
                    for key, log_ns, data in row:
                        rw.write(conns[key], log_ns, data)
            w.close()
            us[label] = (time.perf_counter() - t0) / n * 1e6
    finally:
        shutil.rmtree(work, ignore_errors=True)
    us["samples"] = n
    return us


PATHS = ("per_sample", "batch", "pipeline")


def _cpu_s() -> float:
    """CPU time of this process and of its children that ended (the solver process of ``pipeline``)."""
    import resource  # noqa: PLC0415

    me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


class _ResidentPeak:
    """The largest resident memory of this process [MB] while the block runs, sampled every 0.2 s
    from /proc/self/statm (the process's own high-water mark also holds what came before)."""

    def __init__(self, period_s: float = 0.2):
        self.period_s, self.start_mb, self.peak_mb = period_s, float("nan"), float("nan")
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    @staticmethod
    def now_mb() -> float:
        import os  # noqa: PLC0415

        try:
            with open("/proc/self/statm") as f:
                return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20
        except OSError:  # not Linux: no figure
            return float("nan")

    def _run(self):
        while not self._stop.wait(self.period_s):
            self.peak_mb = max(self.peak_mb, self.now_mb())

    def __enter__(self):
        self.start_mb = self.peak_mb = self.now_mb()
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join()
        self.peak_mb = max(self.peak_mb, self.now_mb())
        return False


def report_lines(results: dict) -> list[str]:
    """The report lines of this part's figures in ``results`` (none when it has none)."""
    out = []
    g = results.get("bag")
    if g:
        for name, r in g.get("runs", {}).items():
            out.append(f"[bag] bag process ({name.replace('_', '-')}) of {g['samples']} samples: {r['seconds']:.2f} s, "
                       f"{r['samples_per_s']:.0f} samples/s ({r['processed']} processed, {r['rejected']} rejected, "
                       f"{r['messages_written']} messages written, {r.get('output_mb', float('nan')):.0f} MB; "
                       f"CPU {r.get('cpu_s', float('nan')):.2f} s; "
                       f"resident memory {r.get('rss_start_mb', float('nan')):.0f} MB at the start, "
                       f"peak {r.get('rss_peak_mb', float('nan')):.0f} MB)")
        if "solve_batch" in g:
            out.append(f"[bag] solve_batch of {g['solve_batch']['samples']} of the same samples: "
                       f"{g['solve_batch']['samples_per_s']:.0f} samples/s"
                       + (f"; chunked bag process at {g['of_solve_batch']:.2f}x of it" if "of_solve_batch" in g else "")
                       + (f", {g['speedup']:.2f}x the per-sample path" if "speedup" in g else "")
                       + (f"; with the solver process at {g['pipeline_of_solve_batch']:.2f}x of it"
                          if "pipeline_of_solve_batch" in g else "")
                       + (f", {g['pipeline_speedup']:.2f}x the per-sample path" if "pipeline_speedup" in g else ""))
        if "stages_us" in g:
            st = g["stages_us"]
            out.append("[bag] chunked stages per sample (first " + str(st["samples"]) + "): " + ", ".join(
                f"{k} {v:.1f} us" for k, v in st.items() if k not in ("samples", "encoder_setup_ms"))
                + f"; encoder set-up {st['encoder_setup_ms']:.1f} ms once per run")
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--samples", type=int, default=SIZES["full"]["bag"])
    p.add_argument("--csv", action="store_true", help="also write the per-sample table")
    p.add_argument("--paths", nargs="+", choices=PATHS, default=list(PATHS),
                   help="the paths timed (default all three)")
    p.add_argument("--chunk", type=int, default=1024, help="samples per chunk of the batch path (default 1024)")
    p.add_argument("--preset", default=None, help="the model preset (default: the node's default)")
    p.add_argument("--batch-reference", type=int, default=100000, metavar="N",
                   help="solve_batch on the first N samples (0: not run; default 100000)")
    p.add_argument("--stages", type=int, default=20000, metavar="N",
                   help="cost of each stage of the chunked path on the first N samples (0: not measured)")
    p.add_argument("--workdir", type=Path, default=None, help="folder of the bags (default: a temporary one)")
    p.add_argument("--json", type=Path, default=None, help="also write the figures as JSON")
    a = p.parse_args(argv)
    if a.samples < 1:
        p.error(f"--samples must be a positive number, got {a.samples}")
    if not 1 <= a.chunk <= 100_000:
        p.error(f"--chunk must be a number of samples in [1, 100000], got {a.chunk}")
    if a.batch_reference < 0 or a.stages < 0:
        p.error("--batch-reference and --stages must be zero or positive")
    params = {} if a.preset is None else {"preset": a.preset}
    res = {"machine": machine(),
           "bag": bench_bag(a.samples, csv=a.csv, paths=tuple(a.paths), chunk=a.chunk, stages=a.stages,
                            batch_reference=a.batch_reference, parameters=params, workdir=a.workdir)}
    return finish(res, a.json, (report_lines,))


if __name__ == "__main__":
    sys.exit(main())
