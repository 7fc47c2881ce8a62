"""Per-sample cost of the core, for each load-sharing setting, and of the output messages.

    .venv/bin/python benchmarks/core.py                  # 30 000 samples per setting
    .venv/bin/python benchmarks/core.py --samples 100000 --json core.json

Prints, per setting (paper without and with the stability demand, constrained, penalty), the
median and p99 of the core's compute time per sample through StabilityStream.process over a
long varied motion at 1 kHz, the load-sharing solves alone, the extra cost of the mode and the
stability demand, and how each sample's load sharing was found (closed form, exact active set,
QP solver). Same figures as ``shoulder-stability bench --part core``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from shoulder_ros import benchmarks


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--samples", type=int, default=benchmarks.SIZES["full"]["core"], help="samples per setting")
    p.add_argument("--json", type=Path, default=None, help="also write the figures as JSON")
    a = p.parse_args(argv)
    if a.samples < 1:
        p.error(f"--samples must be a positive number, got {a.samples}")
    res = {"machine": benchmarks.machine(), "core": benchmarks.bench_modes(a.samples),
           "outputs": benchmarks.bench_outputs()}
    return benchmarks.finish(res, a.json)


if __name__ == "__main__":
    sys.exit(main())
