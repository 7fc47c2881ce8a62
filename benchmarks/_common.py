"""What the benchmarks of this folder share: the machine and its load, percentiles, stamps, the report, JSON.

The scripts of this folder import it as ``_common`` (running ``python benchmarks/<script>.py``
puts the folder first on ``sys.path``; ``shoulder-stability bench`` runs ``benchmarks/suite.py``
the same way). Nothing in the ``shoulder_ros`` package imports this folder.

Each part's module (``core``, ``batch``, ``bag_throughput``, ``live_latency``, ``baselines``)
has a ``report_lines(results)`` giving the lines of its figures; :func:`report` puts the machine
before them and the failed parts and the elapsed time after them.
"""

from __future__ import annotations

import json
import math
import os
import platform
from pathlib import Path

import numpy as np

#: sizes of each part: full (the figures of docs/performance.md) and quick (a smoke run)
SIZES = {
    "full": {"core": 30000, "batch": 100000, "bag": 100000, "live_duration_s": 10.0, "live_rates": (250, 500, 1000),
             "live_search": (1500, 2000, 2500, 3000, 4000), "slsqp": 2000, "opensim_frames": 101, "outputs": 300},
    "quick": {"core": 600, "batch": 2000, "bag": 1000, "live_duration_s": 1.0, "live_rates": (250,),
              "live_search": (), "slsqp": 40, "opensim_frames": 6, "outputs": 60},
}


def machine() -> dict:
    """What the figures were measured on: CPU, cores, Python, and the load average at the time."""
    info = {"python": platform.python_version(), "machine": platform.machine(), "cpus": os.cpu_count()}
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    info["cpu"] = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    info["load_average"] = load_average()
    info["numpy"] = np.__version__
    return info


def load_average():
    """(1, 5, 15)-minute load averages, rounded, or None where the platform has none."""
    try:
        return tuple(round(x, 2) for x in os.getloadavg())
    except OSError:
        return None


def percentiles(x) -> dict:
    """median, p99, mean, max and count of ``x`` (NaN figures for an empty sequence)."""
    a = np.asarray(x, dtype=float)
    if a.size == 0:
        nan = float("nan")
        return {"median": nan, "p99": nan, "mean": nan, "max": nan, "n": 0}
    return {"median": float(np.median(a)), "p99": float(np.percentile(a, 99)), "mean": float(a.mean()),
            "max": float(a.max()), "n": int(a.size)}


def stamps_ns(t, start_ns: int = 1_704_067_200 * 1_000_000_000):
    """Integer nanosecond stamps of the times ``t`` [s] from ``start_ns`` (2024-01-01 by default)."""
    return [start_ns + round(tk * 1e9) for tk in t]


def to_json(results: dict) -> str:
    """The figures as JSON (numpy values and tuples as plain numbers and lists; NaN as null)."""
    def plain(x):
        if isinstance(x, dict):
            return {str(k): plain(v) for k, v in x.items()}
        if isinstance(x, (list, tuple)):
            return [plain(v) for v in x]
        if isinstance(x, np.ndarray):
            return plain(x.tolist())
        if isinstance(x, np.generic):
            x = x.item()
        if isinstance(x, float) and not math.isfinite(x):
            return None
        return x
    return json.dumps(plain(results), indent=1)


def us(x: float) -> str:
    return f"{x * 1e6:7.1f} us"


def ms(x: float) -> str:
    return f"{x * 1e3:6.2f} ms"


def report(results: dict, sections=()) -> str:
    """Human-readable lines for ``results``: the machine, each of ``sections(results)``, the failures, the time.

    ``sections``: the ``report_lines`` functions of the parts, in the order their lines are wanted.
    """
    out = []
    m = results.get("machine")
    if m:
        out.append("machine: " + ", ".join(f"{k} {v}" for k, v in m.items()))
    for lines in sections:
        out.extend(lines(results))
    for key, err in (results.get("errors") or {}).items():
        out.append(f"[{key}] FAILED: {err}")
    if "elapsed_s" in results:
        out.append(f"took {results['elapsed_s']:.0f} s")
    return "\n".join(out)


def write_json(results: dict, path) -> None:
    """Write the figures of ``results`` as JSON to ``path`` (:func:`to_json`)."""
    Path(path).write_text(to_json(results) + "\n", encoding="utf-8")


def finish(results: dict, json_path=None, sections=()) -> int:
    """End of a benchmark script: note the load after the run, print the report, write the JSON."""
    results.setdefault("machine", machine())["load_average_after"] = load_average()
    print(report(results, sections))
    if json_path:
        write_json(results, json_path)
    return 0
