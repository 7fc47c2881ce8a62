"""Throughput of ``bag process`` over an archive: serial, and on Dask with 1 and 2 local workers.

    .venv/bin/python benchmarks/archive_dask.py                       # 8 bags of 30 s at 100 Hz
    .venv/bin/python benchmarks/archive_dask.py --bags 4 --seconds 10 --workers 1 2 --json archive.json

The archive (mcap bag folders of JointState samples, the paper's end-range motion) is written
first, outside the timing. Then, on the same archive in one run:

* serial: :func:`~shoulder_ros.bag.process.process_bag` of each bag in turn, in this process
  (what ``bag process`` of one bag does), samples per second over the whole archive;
* dask, N workers: a LocalCluster of N worker processes (one thread each), started outside the
  timing (its start-up is reported apart), then :func:`~shoulder_ros.bag.archive.run_archive`
  over the archive through its scheduler address, as ``--scheduler`` runs it: wall time from
  connecting to the last result, samples per second, speed-up over serial;
* CPU time: of this process for the serial run, of the tasks' threads on Dask (what a core of
  one's own would do, whatever the others' load);
* overhead per bag: the same on an archive of tiny bags (``--tiny-samples`` each), where the
  time is almost all per-bag cost; serial and on 1 Dask worker, per bag.

Plus the bytes per sample of the input and output bags (for the storage bandwidth an archive
needs). Rates depend on the machine and its load: the machine and the load average are printed.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import sys
import tempfile
import time
from pathlib import Path


def cpu_name() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def write_archive(folder: Path, bags: int, seconds: float, rate_hz: float) -> int:
    from shoulder_ros.bag.motion import write_motion_bag
    from shoulder_ros.motions import builtin_motion

    folder.mkdir(parents=True)
    t, q = builtin_motion("abduction_external_rotation", duration=seconds, rate_hz=rate_hz)
    for k in range(bags):
        write_motion_bag(folder / f"session_{k:03d}", t, q)
    return bags * len(t)


def folder_bytes(folder: Path) -> int:
    return sum(p.stat().st_size for p in folder.rglob("*") if p.is_file())


def run_serial(archive: Path, out: Path, options) -> float:
    from shoulder_ros.bag.process import process_bag
    from shoulder_ros.bag.reader import find_bags

    out.mkdir(parents=True)
    started, cpu = time.perf_counter(), time.process_time()
    for bag in find_bags(archive):
        process_bag(bag, out / bag.name, options)
    return time.perf_counter() - started, time.process_time() - cpu


def run_dask(archive: Path, out: Path, options, workers: int) -> tuple[float, float, list]:
    from distributed import Client

    from shoulder_ros.bag.archive import local_cluster, run_archive
    from shoulder_ros.bag.process import plan_jobs

    jobs, _ = plan_jobs([archive], out)
    t0 = time.perf_counter()
    with local_cluster(workers) as cluster, Client(cluster, set_as_default=False) as c:
        c.wait_for_workers(workers)
        startup = time.perf_counter() - t0
        started = time.perf_counter()
        results = run_archive(jobs, options, engine="dask", scheduler=cluster.scheduler_address)
        wall = time.perf_counter() - started
    failed = [r.error for r in results if r.status != "ok"]
    if failed:
        raise SystemExit(f"archive_dask: {len(failed)} bags failed: {failed[0]}")
    return wall, startup, results


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--bags", type=int, default=8, help="bags in the archive (default 8)")
    p.add_argument("--seconds", type=float, default=30.0, help="length of each bag [s] (default 30)")
    p.add_argument("--rate", type=float, default=100.0, help="sample rate of the bags [Hz] (default 100)")
    p.add_argument("--workers", type=int, nargs="+", default=[1, 2], help="Dask worker counts (default 1 2)")
    p.add_argument("--tiny-bags", type=int, default=24, help="bags of the per-bag overhead archive (default 24)")
    p.add_argument("--tiny-samples", type=int, default=10, help="samples per tiny bag (default 10)")
    p.add_argument("--repeat", type=int, default=3, help="interleaved rounds, the fastest kept (default 3)")
    p.add_argument("--per-sample", action="store_true",
                   help="process sample by sample (ProcessOptions(batch=False)); default: in chunks, as bag process")
    p.add_argument("--workdir", type=Path, default=None, help="folder of the bags (default: a temporary one)")
    p.add_argument("--json", type=Path, default=None, help="also write the figures as JSON")
    a = p.parse_args(argv)
    if a.bags < 1 or a.seconds <= 0 or a.rate <= 0 or a.tiny_bags < 1 or a.tiny_samples < 2 or \
            a.repeat < 1 or any(w < 1 for w in a.workers):
        p.error("--bags, --seconds, --rate, --tiny-bags, --repeat, --workers must be positive, "
                "--tiny-samples at least 2")
    from shoulder_ros.bag.process import ProcessOptions

    options = ProcessOptions(batch=not a.per_sample)
    work = Path(tempfile.mkdtemp(prefix="archive-bench-")) if a.workdir is None else a.workdir
    work.mkdir(parents=True, exist_ok=True)
    res = {"machine": {"cpu": cpu_name(), "cpus": os.cpu_count(), "python": platform.python_version(),
                       "load_average_start": list(os.getloadavg())},
           "archive": {"bags": a.bags, "seconds": a.seconds, "rate_hz": a.rate, "batch": not a.per_sample}}
    try:
        archive = work / "archive"
        n = write_archive(archive, a.bags, a.seconds, a.rate)
        res["archive"]["samples"] = n
        res["archive"]["input_bytes_per_sample"] = folder_bytes(archive) / n
        # interleaved rounds, the fastest of each kept: on a shared machine the others' load comes
        # and goes, and the minimum is the run least disturbed by it
        serial, dask_runs, tiny_serial, tiny_dask = [], {w: [] for w in a.workers}, [], []
        tiny = work / "tiny"
        m = write_archive(tiny, a.tiny_bags, (a.tiny_samples - 1) / a.rate, a.rate)
        serial_cpu = []
        for r in range(a.repeat):
            wall, cpu = run_serial(archive, work / f"serial_{r}", options)
            serial.append(wall)
            serial_cpu.append(cpu)
            if r == 0:
                res["archive"]["output_bytes_per_sample"] = folder_bytes(work / "serial_0") / n
            for w in a.workers:
                dask_runs[w].append(run_dask(archive, work / f"dask_{w}_{r}", options, w))
            tiny_serial.append(run_serial(tiny, work / f"tiny_serial_{r}", options)[0])
            tiny_dask.append(run_dask(tiny, work / f"tiny_dask_{r}", options, 1)[0])
            for d in list(work.iterdir()):  # keep the disk use of one round
                if d.name not in ("archive", "tiny"):
                    shutil.rmtree(d, ignore_errors=True)
        best = min(serial)
        res["serial"] = {"seconds": best, "samples_per_s": n / best, "all_seconds": serial,
                         "cpu_seconds": min(serial_cpu), "samples_per_cpu_s": n / min(serial_cpu)}
        res["dask"] = {}
        for w, runs in dask_runs.items():
            wall, startup, results = min(runs, key=lambda x: x[0])
            res["dask"][str(w)] = {"seconds": wall, "cluster_startup_s": startup, "samples_per_s": n / wall,
                                   "speed_up": best / wall, "all_seconds": [x[0] for x in runs],
                                   "workers_used": len({x.worker for x in results}),
                                   "task_cpu_seconds": sum(x.cpu_seconds for x in results),
                                   "samples_per_task_cpu_s": n / sum(x.cpu_seconds for x in results)}
        per_sample = best / n
        res["per_bag"] = {"bags": a.tiny_bags, "samples_each": m // a.tiny_bags,
                          "serial_s": (min(tiny_serial) - m * per_sample) / a.tiny_bags,
                          "dask_1_worker_s": (min(tiny_dask) - m * per_sample) / a.tiny_bags}
        res["machine"]["load_average_end"] = list(os.getloadavg())
    finally:
        if a.workdir is None:
            shutil.rmtree(work, ignore_errors=True)
    s = res["serial"]
    print(f"machine: {res['machine']['cpu']}, {res['machine']['cpus']} CPUs, Python {res['machine']['python']}, "
          f"load average {res['machine']['load_average_start'][0]:.2f} -> {res['machine']['load_average_end'][0]:.2f}")
    print(f"archive: {a.bags} bags x {a.seconds:g} s at {a.rate:g} Hz = {n} samples"
          f"{' (per sample)' if a.per_sample else ' (in chunks)'}; {res['archive']['input_bytes_per_sample']:.0f} B/sample in, "
          f"{res['archive']['output_bytes_per_sample']:.0f} B/sample out")
    print(f"fastest of {a.repeat} interleaved rounds")
    print(f"serial            {s['seconds']:8.2f} s  {s['samples_per_s']:8.0f} samples/s")
    print(f"                  {s['cpu_seconds']:8.2f} s of CPU: {s['samples_per_cpu_s']:.0f} samples per CPU second")
    for w, d in res["dask"].items():
        print(f"dask, {w} worker{'s' if w != '1' else ' '}   {d['seconds']:8.2f} s  {d['samples_per_s']:8.0f} samples/s"
              f"  speed-up {d['speed_up']:.2f}x  (cluster start-up {d['cluster_startup_s']:.2f} s, apart)")
        print(f"                  {d['task_cpu_seconds']:8.2f} s of CPU in the tasks: "
              f"{d['samples_per_task_cpu_s']:.0f} samples per CPU second")
    pb = res["per_bag"]
    print(f"per-bag overhead ({pb['bags']} bags of {pb['samples_each']} samples): serial {pb['serial_s'] * 1e3:.0f} ms, "
          f"dask 1 worker {pb['dask_1_worker_s'] * 1e3:.0f} ms")
    if a.json is not None:
        a.json.write_text(json.dumps(res, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
