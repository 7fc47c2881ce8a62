"""The generated CDR writer of ``shoulder_ros.codec`` end to end: node CPU and ``bag process``, with and without.

    .venv/bin/python benchmarks/cdr_writer.py                   # node 1 kHz 10 s, bag 20 000 samples, A B A B
    .venv/bin/python benchmarks/cdr_writer.py --part bag --samples 2000 --repeat 1     # a smoke run
    .venv/bin/python benchmarks/cdr_writer.py --part node --rate 1000 --duration 10 --repeat 3 --json cdr.json

Both settings of the switch ``SHOULDER_ROS_CDR`` (see :mod:`shoulder_ros.codec`) in the same run,
alternating (compiled, rosbags, compiled, rosbags, ...):

- node: for each run a fresh ``stability_node`` process (default parameters) with the variable
  set, a JointState publisher at ``--rate`` for ``--duration`` (the publisher, the receiver and
  the counters of ``benchmarks/live_latency.py``, over DDS in a domain of its own). The figure is
  the node process's CPU time (user + system, /proc) per sample it processed, from just before
  the publisher starts until the last answer arrived. ``compiled``: the node publishes the CDR
  bytes of the generated writer (``Publisher.publish(bytes)``); ``rosbags``: it publishes rclpy
  messages. Then the relay of ``live_latency.py`` (a node that computes nothing) at the same
  rate, once: the floor of rclpy and DDS.
- bag: a bag of ``--samples`` JointState samples (the varied motion at 1 kHz, mcap) written once;
  ``process_bag`` per sample (``ProcessOptions(batch=False)``) and in chunks (the default batch
  path), wall time and the CPU time of this process, the switch changed with
  ``codec.use_compiled`` between runs. ``compiled``: the generated writer; ``rosbags``: rosbags'
  message objects and serialiser for every message. The batch path writes its per-sample
  messages through ``bag/columns.py`` (templates learnt once per run from serialised probes):
  there the writer serialises only the markers, the diagnostics, those probes and the first
  sample of each chunk (the byte-for-byte check of the encoder).

Medians over the repeats of each setting are printed with the CPU's name and the load average.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from _common import finish, load_average, machine, ms
from live_latency import PROGRAM, _child_env, _live_run, _log_tail, _Receiver, _restore_env, _stop, _use_domain

from shoulder_ros.motions import varied_motion

#: the settings of the switch, in the order each repeat runs them
SETTINGS = ("compiled", "rosbags")
#: the paths of ``bag process``: name -> ``ProcessOptions.batch``
BAG_PATHS = {"per_sample": False, "batch": True}


def _median(runs, key):
    vals = [r[key] for r in runs if r.get(key) is not None]
    return float(np.median(vals)) if vals else float("nan")


def _saving(with_, without):
    """What the generated writer saves, as a fraction of the figure without it."""
    return (without - with_) / without if without and np.isfinite(with_) and np.isfinite(without) else float("nan")


# -- the node ---------------------------------------------------------------------------------
def bench_node(rate_hz: float = 1000.0, duration_s: float = 10.0, repeat: int = 2, *, relay: bool = True,
               domain_id: int | None = None) -> dict:
    """Node CPU per sample at ``rate_hz``, each setting ``repeat`` times, alternating (see the module docstring)."""
    import rclpy  # noqa: PLC0415
    from rclpy.context import Context  # noqa: PLC0415

    from shoulder_ros.codec import CDR_ENV  # noqa: PLC0415

    if domain_id is None:
        domain_id = 102 + (os.getpid() + 37) % 100  # away from the test sessions' 1..101
    env = _child_env(domain_id)
    work = Path(tempfile.mkdtemp(prefix="shoulder_bench_cdr_node_"))
    saved = _use_domain(domain_id)
    context = Context()
    rclpy.init(context=context)
    out = {"rate_hz": rate_hz, "duration_s": duration_s, "repeat": repeat, "domain_id": domain_id,
           "load_before": load_average(), "runs": [], "relay": None}

    def serve(args, name, fqn, extra_env, with_diag):
        log = open(work / f"{name}.log", "w")
        proc = subprocess.Popen([sys.executable, *args], env={**env, **extra_env}, stdout=log,
                                stderr=subprocess.STDOUT)
        rx = _Receiver(context, fqn)
        try:
            up = (lambda: rx.sub.get_publisher_count() >= 1 and rx.diagnostics is not None) if with_diag else \
                (lambda: rx.sub.get_publisher_count() >= 1)
            if not rx.spin_until(up, 60.0):
                raise RuntimeError(f"{name} did not come up within 60 s:\n" + _log_tail(work / f"{name}.log"))
            return _live_run(rx, rate_hz, duration_s, env, work, with_diag, seed=1, server_pid=proc.pid)
        finally:
            rx.close()
            _stop(proc)
            log.close()

    try:
        for k in range(repeat):
            for setting in SETTINGS:
                r = serve(["-m", "shoulder_ros.node.stability_node"], f"node_{setting}_{k}", "/stability_node",
                          {CDR_ENV: setting}, True)
                node = r.get("node") or {}
                cpu_total = None if r["server_cpu_per_sample_s"] is None else \
                    r["server_cpu_per_sample_s"] * max(r["published"], 1)
                processed = node.get("processed")
                processed = int(processed) if processed not in (None, "") else None
                out["runs"].append({
                    "setting": setting, "repeat": k, "published": r["published"], "answered": r["answered"],
                    "processed": processed, "dropped": r["dropped"], "kept_up": r["kept_up"],
                    "latency_median_s": r["latency"]["median"], "latency_p99_s": r["latency"]["p99"],
                    "cpu_per_published_s": r["server_cpu_per_sample_s"],
                    "cpu_per_processed_s": None if cpu_total is None or not processed else cpu_total / processed,
                    "output_errors": node.get("output_errors"), "load": load_average()})
        if relay:
            r = serve([PROGRAM, "live-relay"], "relay", "/bench_relay", {}, False)
            out["relay"] = {"published": r["published"], "answered": r["answered"],
                            "cpu_per_published_s": r["server_cpu_per_sample_s"],
                            "latency_median_s": r["latency"]["median"]}
    finally:
        context.try_shutdown()
        _restore_env(saved)
        shutil.rmtree(work, ignore_errors=True)
    out["load_after"] = load_average()
    med = {s: _median([r for r in out["runs"] if r["setting"] == s], "cpu_per_processed_s") for s in SETTINGS}
    out["median_cpu_per_processed_s"] = med
    out["saving"] = _saving(med["compiled"], med["rosbags"])
    if out["relay"] and out["relay"]["cpu_per_published_s"] is not None:
        floor = out["relay"]["cpu_per_published_s"]
        out["saving_above_relay"] = _saving(med["compiled"] - floor, med["rosbags"] - floor)
    return out


# -- bag process --------------------------------------------------------------------------------
def bench_bag(n: int = 20000, repeat: int = 2, *, chunk: int = 1024, paths=tuple(BAG_PATHS), workdir=None) -> dict:
    """``bag process`` of an ``n``-sample bag per path and setting, ``repeat`` times, alternating."""
    from shoulder_ros import codec  # noqa: PLC0415
    from shoulder_ros.bag.motion import write_motion_bag  # noqa: PLC0415
    from shoulder_ros.bag.process import ProcessOptions, process_bag  # noqa: PLC0415

    own = workdir is None
    work = Path(tempfile.mkdtemp(prefix="shoulder_bench_cdr_bag_") if own else workdir)
    before = codec.use_compiled()
    out = {"samples": n, "repeat": repeat, "chunk": chunk, "load_before": load_average(), "runs": []}
    try:
        t, q = varied_motion(n, 1000.0, seed=3)
        write_motion_bag(work / "input.mcap", t, q, overwrite=True)
        m = min(n, 200)
        write_motion_bag(work / "warm.mcap", t[:m], q[:m], overwrite=True)
        del t, q
        for setting in SETTINGS:  # first calls (model files, type store, writers) outside the timing
            codec.use_compiled(setting == "compiled")
            for name in paths:
                process_bag(work / "warm.mcap", work / "warm_out", ProcessOptions(overwrite=True, batch=BAG_PATHS[name],
                                                                                  chunk_samples=chunk))
        shutil.rmtree(work / "warm_out", ignore_errors=True)
        for k in range(repeat):
            for setting in SETTINGS:
                codec.use_compiled(setting == "compiled")
                for name in paths:
                    opts = ProcessOptions(overwrite=True, batch=BAG_PATHS[name], chunk_samples=chunk)
                    dest = work / f"out_{name}_{setting}"
                    w0, c0 = time.perf_counter(), time.process_time()
                    summary = process_bag(work / "input.mcap", dest, opts)
                    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
                    out["runs"].append({"setting": setting, "path": name, "repeat": k, "seconds": wall,
                                        "cpu_s": cpu, "processed": summary.processed,
                                        "messages_written": sum(summary.written.values()),
                                        "samples_per_s": summary.processed / wall,
                                        "cpu_per_sample_s": cpu / max(summary.processed, 1), "load": load_average()})
                    shutil.rmtree(dest, ignore_errors=True)
    finally:
        codec.use_compiled(before)
        if own:
            shutil.rmtree(work, ignore_errors=True)
    out["load_after"] = load_average()
    out["median"] = {}
    for name in paths:
        med = {}
        for setting in SETTINGS:
            runs = [r for r in out["runs"] if r["path"] == name and r["setting"] == setting]
            med[setting] = {"samples_per_s": _median(runs, "samples_per_s"),
                            "cpu_per_sample_s": _median(runs, "cpu_per_sample_s")}
        med["throughput_gain"] = med["compiled"]["samples_per_s"] / med["rosbags"]["samples_per_s"] - 1.0
        med["cpu_saving"] = _saving(med["compiled"]["cpu_per_sample_s"], med["rosbags"]["cpu_per_sample_s"])
        out["median"][name] = med
    return out


# -- the report -----------------------------------------------------------------------------------
def report_lines(results: dict) -> list[str]:
    """The report lines of the figures in ``results``."""
    lines = []
    nd = results.get("node")
    if nd:
        lines.append(f"[node] stability_node at {nd['rate_hz']:g} Hz, {nd['duration_s']:g} s a run, "
                     f"{nd['repeat']} runs a setting, alternating (load {nd['load_before']} -> {nd['load_after']})")
        for r in nd["runs"]:
            cpu = r["cpu_per_processed_s"]
            lines.append(f"  {r['setting']:8s} #{r['repeat']}: CPU {'n/a' if cpu is None else ms(cpu)} per processed "
                         f"sample ({r['processed']} processed of {r['published']} published, {r['answered']} "
                         f"answered, dropped {r['dropped']}; latency median {ms(r['latency_median_s'])}, "
                         f"p99 {ms(r['latency_p99_s'])}; load {r['load']})")
        med = nd["median_cpu_per_processed_s"]
        lines.append(f"  median CPU per sample: compiled {ms(med['compiled'])}, rosbags (rclpy messages) "
                     f"{ms(med['rosbags'])}: the generated writer saves {nd['saving']:.1%}")
        if nd.get("relay"):
            rl = nd["relay"]
            lines.append(f"  relay (computes nothing): CPU {ms(rl['cpu_per_published_s'])} per sample; above it the "
                         f"writer saves {nd.get('saving_above_relay', float('nan')):.1%} of the node's own work")
    bg = results.get("bag")
    if bg:
        lines.append(f"[bag] bag process of {bg['samples']} samples, {bg['repeat']} runs a setting and path, "
                     f"alternating (load {bg['load_before']} -> {bg['load_after']})")
        for r in bg["runs"]:
            lines.append(f"  {r['path']:10s} {r['setting']:8s} #{r['repeat']}: {r['seconds']:6.2f} s, "
                         f"{r['samples_per_s']:6.0f} samples/s, CPU {r['cpu_per_sample_s'] * 1e6:6.1f} us per sample "
                         f"({r['processed']} processed, {r['messages_written']} messages; load {r['load']})")
        for name, med in bg["median"].items():
            lines.append(f"  {name}: median {med['compiled']['samples_per_s']:.0f} samples/s compiled, "
                         f"{med['rosbags']['samples_per_s']:.0f} rosbags ({med['throughput_gain']:+.1%} throughput); "
                         f"CPU {med['compiled']['cpu_per_sample_s'] * 1e6:.1f} against "
                         f"{med['rosbags']['cpu_per_sample_s'] * 1e6:.1f} us per sample "
                         f"(saves {med['cpu_saving']:.1%})")
    return lines


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--part", choices=("node", "bag"), action="append", help="node, bag (repeat; default both)")
    p.add_argument("--rate", type=float, default=1000.0, metavar="HZ", help="the node's input rate (default 1000)")
    p.add_argument("--duration", type=float, default=10.0, metavar="S", help="seconds a node run (default 10)")
    p.add_argument("--samples", type=int, default=20000, help="samples of the bag (default 20000)")
    p.add_argument("--chunk", type=int, default=1024, help="samples per chunk of the batch path (default 1024)")
    p.add_argument("--repeat", type=int, default=2, help="runs of each setting (default 2: A B A B)")
    p.add_argument("--no-relay", action="store_true", help="skip the relay baseline")
    p.add_argument("--json", type=Path, default=None, help="also write the figures as JSON")
    a = p.parse_args(argv)
    if a.rate <= 0 or a.duration <= 0:
        p.error(f"--rate and --duration must be positive, got {a.rate:g} and {a.duration:g}")
    if a.samples < 1 or a.repeat < 1:
        p.error(f"--samples and --repeat must be positive, got {a.samples} and {a.repeat}")
    if not 1 <= a.chunk <= 100_000:
        p.error(f"--chunk must be a number of samples in [1, 100000], got {a.chunk}")
    parts = a.part or ["node", "bag"]
    res = {"machine": machine()}
    started = time.perf_counter()
    if "node" in parts:
        res["node"] = bench_node(a.rate, a.duration, a.repeat, relay=not a.no_relay)
    if "bag" in parts:
        res["bag"] = bench_bag(a.samples, a.repeat, chunk=a.chunk)
    res["elapsed_s"] = time.perf_counter() - started
    return finish(res, a.json, (report_lines,))


if __name__ == "__main__":
    sys.exit(main())
