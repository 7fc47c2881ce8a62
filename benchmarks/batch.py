"""Offline throughput of ShoulderModel.solve_batch (samples per second).

    .venv/bin/python benchmarks/batch.py                  # 100 000 samples
    .venv/bin/python benchmarks/batch.py --samples 1000000 --repeat 3

Same figure as ``shoulder-stability bench --part batch``; ``--repeat`` runs it several times
and prints each (the spread shows the machine's load).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from _common import SIZES, load_average, machine, report, write_json

from shoulder_ros.model import ShoulderModel, SolveStatus
from shoulder_ros.motions import varied_motion


def bench_batch(n: int = 100000, rate_hz: float = 1000.0, **settings) -> dict:
    """Throughput of ``solve_batch`` (the offline path) on a varied motion of ``n`` samples."""
    model = ShoulderModel.from_config(**settings)
    t, q = varied_motion(n, rate_hz, seed=1)
    t0 = time.perf_counter()
    res = model.solve_batch(t, q)
    el = time.perf_counter() - t0
    return {"samples": n, "seconds": el, "samples_per_s": n / el, "settings": settings,
            "statuses": {s.name.lower(): int(np.sum(res.status == s)) for s in SolveStatus}}


def report_lines(results: dict) -> list[str]:
    """The report lines of this part's figures in ``results`` (none when it has none)."""
    out = []
    b = results.get("batch")
    if b:
        out.append(f"[batch] solve_batch of {b['samples']} samples: {b['seconds']:.2f} s, "
                   f"{b['samples_per_s']:.0f} samples/s ({b['statuses']})")
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--samples", type=int, default=SIZES["full"]["batch"])
    p.add_argument("--repeat", type=int, default=1)
    p.add_argument("--json", type=Path, default=None, help="also write the figures as JSON")
    a = p.parse_args(argv)
    if a.samples < 2 or a.repeat < 1:
        p.error("--samples must be at least 2 and --repeat at least 1")
    res = {"machine": machine()}
    runs = []
    for _ in range(a.repeat):
        runs.append(bench_batch(a.samples))
        print(report({"batch": runs[-1]}, (report_lines,)), flush=True)
    res["batch_runs"] = runs
    res["machine"]["load_average_after"] = load_average()
    print(report({"machine": res["machine"]}))
    if a.json:
        write_json(res, a.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
