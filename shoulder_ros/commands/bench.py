"""``shoulder-stability bench``: measure the speed of the core, the offline tools and the live node.

Runs the benchmarks of :mod:`shoulder_ros.benchmarks` and prints their figures; ``--json``
keeps them. The live part starts ``stability_node`` and a publisher as child processes over
DDS (in a ROS domain of its own, discovering only this machine).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

DESCRIPTION = """\
Measure how fast the estimator is on this machine and print the figures.

parts (--part, repeatable; default all):
  core       per-sample cost of the core through the stream engine (median, p99) over a long
             varied motion, for each load-sharing setting (paper without and with the stability
             demand, constrained, penalty); the load-sharing solves alone; how the load sharing
             was found (closed form, exact active set, QP solver); the output messages' cost
  batch      offline throughput of ShoulderModel.solve_batch on 100 000 samples
  bag        throughput of bag process on a bag of 100 000 JointState samples
  live       stability_node in its own process: end-to-end latency from a JointState published
             by another process to the contact_force message received back, at 250, 500 and
             1000 Hz, dropped samples, the highest rate kept up with, and the floor of a relay
             node that computes nothing
  baselines  the same optimisation per sample with scipy's SLSQP, and OpenSim 4.6 static
             optimisation plus joint reaction analysis on the reference model for the paper's
             abduction (skipped with a message when opensim is not installed), as ratios to the
             core measured in the same run

The full run takes several minutes (the live part about two, the baselines about one); --quick
runs every part at small sizes in well under a minute, to check that it works (its figures
are not meaningful). Figures depend on the machine and its load, printed with them: measure
on a quiet machine and repeat. docs/performance.md records a full run.
"""

EPILOG = """\
examples:
  shoulder-stability bench                        # everything (several minutes)
  shoulder-stability bench --part core --part batch
  shoulder-stability bench --quick --json bench.json

exit status: 0 when every part ran, 1 when a part failed (its error is printed, the other parts'
figures too), 2 on a usage error.
"""


#: the parts of :data:`shoulder_ros.benchmarks.PARTS` (not imported here: the dispatcher stays light)
PARTS = ("core", "batch", "bag", "live", "baselines")


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser("bench", help="measure the speed of the core, the bag tools and the live node",
                              description=DESCRIPTION, epilog=EPILOG,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--part", action="append", choices=(*PARTS, "all"), default=None, metavar="PART",
                   help=f"part to run: {', '.join(PARTS)} or all (default); repeat for several")
    p.add_argument("--quick", action="store_true", help="small sizes: check that every part runs (seconds)")
    p.add_argument("--json", metavar="FILE", type=Path, default=None, help="also write every figure as JSON")
    p.set_defaults(func=run_bench)
    return p


def run_bench(args) -> int:
    from .. import benchmarks  # noqa: PLC0415

    parts = args.part or ["all"]
    selected = PARTS if "all" in parts else tuple(dict.fromkeys(parts))
    if args.json is not None and args.json.parent and not args.json.parent.is_dir():
        print(f"shoulder-stability bench: error: --json {args.json}: folder {args.json.parent} does not exist",
              file=sys.stderr)
        return 2
    print(f"benchmarks: {', '.join(selected)}{' (quick)' if args.quick else ''}", file=sys.stderr, flush=True)
    results = benchmarks.run(selected, quick=args.quick,
                             progress=lambda text: print(f"  {text}", file=sys.stderr, flush=True))
    print(benchmarks.report(results), flush=True)
    if args.json is not None:
        try:
            args.json.write_text(benchmarks.to_json(results) + "\n", encoding="utf-8")
        except OSError as err:
            print(f"shoulder-stability bench: error: cannot write --json {args.json}: {err.strerror or err}",
                  file=sys.stderr)
            return 1
    return 1 if results["errors"] else 0
