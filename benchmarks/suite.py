"""Every benchmark part in one run: what ``shoulder-stability bench`` runs.

    .venv/bin/python benchmarks/suite.py                          # every part (several minutes)
    .venv/bin/python benchmarks/suite.py --quick --part core --json bench.json

:func:`run` runs a selection of the parts in one process (the functions of ``core.py``,
``batch.py``, ``bag_throughput.py``, ``live_latency.py``, ``baselines.py``) and adds the ratios
to the baselines measured in the same run; :func:`report` formats every figure as text.
``shoulder-stability bench`` (see its ``--help``) finds this folder, in the source checkout
beside the package or installed under ``share/shoulder_ros/benchmarks``, and runs this file
with its options. Nothing here is a test: the figures depend on the machine and its load
(``machine()`` records both) and are recorded in ``docs/performance.md``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import _common
import bag_throughput
import baselines
import batch
import core
import live_latency
from _common import SIZES, load_average, machine, write_json
from bag_throughput import bench_bag
from baselines import OPENSIM_VARIANTS, bench_opensim, bench_slsqp, ratios
from batch import bench_batch
from core import bench_modes, bench_outputs
from live_latency import bench_live

#: parts of :func:`run`, in the order they run
PARTS = ("core", "batch", "bag", "live", "baselines")
#: the report lines of the parts, in the order of :data:`PARTS`
SECTIONS = (core.report_lines, batch.report_lines, bag_throughput.report_lines, live_latency.report_lines,
            baselines.report_lines)


def run(parts=PARTS, quick: bool = False, progress=None) -> dict:
    """Run the benchmark ``parts`` (of :data:`PARTS`); ``quick``: small sizes, to check they run.

    ``progress(text)`` is told what starts. Returns every figure, the machine and its load, and
    the ratios to the baselines (measured in this run).
    """
    parts = tuple(parts)
    unknown = sorted(set(parts) - set(PARTS))
    if unknown:
        raise ValueError(f"unknown benchmark part(s) {', '.join(unknown)}; known: {', '.join(PARTS)}")
    size = SIZES["quick" if quick else "full"]
    say = progress or (lambda text: None)
    res: dict = {"machine": machine(), "quick": quick, "parts": list(parts), "errors": {}}
    started = time.perf_counter()

    def part(name, key, fn):
        try:
            res[key] = fn()
        except Exception as err:  # noqa: BLE001 - one failing part must not lose the others' figures
            res["errors"][key] = f"{type(err).__name__}: {err}"

    if "core" in parts:
        say(f"core: {size['core']} samples per load-sharing setting")
        part("core", "core", lambda: bench_modes(size["core"]))
        say("core: output messages")
        part("core", "outputs", lambda: bench_outputs(size["outputs"]))
    if "batch" in parts:
        say(f"batch: solve_batch of {size['batch']} samples")
        part("batch", "batch", lambda: bench_batch(size["batch"]))
    if "bag" in parts:
        say(f"bag: bag process of {size['bag']} samples")
        part("bag", "bag", lambda: bench_bag(size["bag"]))
    if "live" in parts:
        say(f"live: stability_node at {', '.join(map(str, size['live_rates']))} Hz, "
            f"{size['live_duration_s']:g} s each" + ("" if quick else ", then higher rates, then the relay"))
        part("live", "live", lambda: bench_live(size["live_rates"], size["live_duration_s"],
                                                search=size["live_search"]))
    if "baselines" in parts:
        say(f"baselines: SLSQP on {size['slsqp']} samples")
        part("baselines", "slsqp", lambda: bench_slsqp(size["slsqp"]))
        say(f"baselines: OpenSim on {size['opensim_frames']} frames")
        part("baselines", "opensim", lambda: bench_opensim(
            size["opensim_frames"], variants=("glenohumeral",) if quick else tuple(OPENSIM_VARIANTS)))
        res["ratios"] = ratios(res)
    res["elapsed_s"] = time.perf_counter() - started
    res["machine"]["load_average_after"] = load_average()
    return res


def report(results: dict) -> str:
    """Human-readable lines for the figures of :func:`run` (any subset of its keys)."""
    return _common.report(results, SECTIONS)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--part", action="append", choices=(*PARTS, "all"), default=None,
                   help="part to run (repeatable; default all)")
    p.add_argument("--quick", action="store_true", help="small sizes: check that every part runs")
    p.add_argument("--json", type=Path, default=None, help="also write every figure as JSON")
    a = p.parse_args(argv)
    parts = a.part or ["all"]
    selected = PARTS if "all" in parts else tuple(dict.fromkeys(parts))
    print(f"benchmarks: {', '.join(selected)}{' (quick)' if a.quick else ''}", file=sys.stderr, flush=True)
    results = run(selected, quick=a.quick, progress=lambda text: print(f"  {text}", file=sys.stderr, flush=True))
    print(report(results), flush=True)
    if a.json is not None:
        try:
            write_json(results, a.json)
        except OSError as err:
            print(f"benchmarks: error: cannot write --json {a.json}: {err.strerror or err}", file=sys.stderr)
            return 1
    return 1 if results["errors"] else 0


if __name__ == "__main__":
    sys.exit(main())
