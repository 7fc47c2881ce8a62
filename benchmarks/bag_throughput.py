"""Throughput of ``bag process`` on a bag of JointState samples (samples per second).

    .venv/bin/python benchmarks/bag_throughput.py                   # 100 000 samples (100 s at 1 kHz)
    .venv/bin/python benchmarks/bag_throughput.py --samples 20000 --csv

The input bag (mcap) is written first, outside the timing; the processing reads it, runs every
sample through the stream, and writes every output topic (and the table with ``--csv``).
Same figure as ``shoulder-stability bench --part bag``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from shoulder_ros import benchmarks


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--samples", type=int, default=benchmarks.SIZES["full"]["bag"])
    p.add_argument("--csv", action="store_true", help="also write the per-sample table")
    p.add_argument("--json", type=Path, default=None, help="also write the figures as JSON")
    a = p.parse_args(argv)
    if a.samples < 1:
        p.error(f"--samples must be a positive number, got {a.samples}")
    res = {"machine": benchmarks.machine(), "bag": benchmarks.bench_bag(a.samples, csv=a.csv)}
    return benchmarks.finish(res, a.json)


if __name__ == "__main__":
    sys.exit(main())
