"""The core against two baselines in the same run: per-sample SLSQP, and OpenSim 4.6.

    .venv/bin/python benchmarks/baselines.py
    .venv/bin/python benchmarks/baselines.py --slsqp-samples 5000 --opensim-frames 201

(a) the same optimisation solved per sample with scipy.optimize.minimize(method="SLSQP"), the
first implementation a researcher would write; (b) OpenSim static optimisation plus joint
reaction analysis on the reference model (data/reference/thoracoscapular_shoulder.osim) for the
paper's abduction, time per frame (skipped with a message when opensim is not installed).
Prints both and their ratios to the core's time per sample on the same motion. Same figures
as ``shoulder-stability bench --part baselines``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from shoulder_ros import benchmarks


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--slsqp-samples", type=int, default=benchmarks.SIZES["full"]["slsqp"])
    p.add_argument("--opensim-frames", type=int, default=benchmarks.SIZES["full"]["opensim_frames"])
    p.add_argument("--variant", action="append", choices=list(benchmarks.OPENSIM_VARIANTS), default=None,
                   help="OpenSim set-up (repeat; default: all)")
    p.add_argument("--json", type=Path, default=None, help="also write the figures as JSON")
    a = p.parse_args(argv)
    if a.slsqp_samples < 2 or a.opensim_frames < 6:
        p.error("--slsqp-samples must be at least 2 and --opensim-frames at least 6")
    res = {"machine": benchmarks.machine(), "slsqp": benchmarks.bench_slsqp(a.slsqp_samples),
           "opensim": benchmarks.bench_opensim(a.opensim_frames,
                                               tuple(a.variant or benchmarks.OPENSIM_VARIANTS))}
    res["ratios"] = benchmarks.ratios(res)
    return benchmarks.finish(res, a.json)


if __name__ == "__main__":
    sys.exit(main())
