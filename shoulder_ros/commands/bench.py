"""``shoulder-stability bench``: measure the speed of the core, the offline tools and the live node.

The benchmarks are not part of the package: they live in the ``benchmarks/`` folder of the
source tree, which setup.py also installs as data under ``share/shoulder_ros/benchmarks``.
This command finds that folder (:func:`benchmarks_dir`) and runs its ``suite.py`` with the
options given, in a child process of the same Python, passing its output and exit status on;
``--json`` keeps the figures. The live part starts ``stability_node`` and a publisher as child
processes over DDS (in a ROS domain of its own, discovering only this machine).
"""

from __future__ import annotations

import argparse
import os
import subprocess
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

The benchmarks are the scripts of the benchmarks/ folder (each part also runs alone, with its
own options: docs/performance.md); this command runs its suite.py, found beside the package in a
source checkout or under share/shoulder_ros/benchmarks of the install.

exit status: 0 when every part ran, 1 when a part failed (its error is printed, the other parts'
figures too) or the benchmarks folder is missing, 2 on a usage error.
"""


#: the parts of ``PARTS`` in ``benchmarks/suite.py`` (which the package does not import)
PARTS = ("core", "batch", "bag", "live", "baselines")
#: the file of the benchmarks folder this command runs
SUITE = "suite.py"


class BenchmarksNotFound(FileNotFoundError):
    """The benchmarks folder (holding ``suite.py``) is in none of the places looked at."""


def benchmarks_search_paths() -> list[Path]:
    """Folders where the benchmarks may be, in order.

    1. ``benchmarks/`` beside the package folder (the source checkout, an editable install);
    2. ``<prefix>/share/shoulder_ros/benchmarks`` of the prefix the package is installed in
       (``<prefix>/lib/pythonX.Y/site-packages/shoulder_ros``: pip or colcon);
    3. the same under ``sys.prefix``;
    4. the same under every prefix of ``AMENT_PREFIX_PATH``.
    """
    package = Path(__file__).resolve().parents[1]
    share = Path("share") / "shoulder_ros" / "benchmarks"
    paths = [package.parent / "benchmarks"]
    if len(package.parents) > 3:
        paths.append(package.parents[3] / share)
    paths.append(Path(sys.prefix) / share)
    paths += [Path(p) / share for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    return list(dict.fromkeys(paths))


def benchmarks_dir(paths=None) -> Path:
    """The first of ``paths`` (default :func:`benchmarks_search_paths`) that holds ``suite.py``."""
    paths = benchmarks_search_paths() if paths is None else [Path(p) for p in paths]
    for folder in paths:
        if (folder / SUITE).is_file():
            return folder
    raise BenchmarksNotFound(
        f"the benchmarks folder is missing: no {SUITE} in " + ", ".join(str(p) for p in paths)
        + ". The benchmarks live in benchmarks/ of the source checkout, and `pip install` or colcon install "
          "them to share/shoulder_ros/benchmarks; run from a checkout or reinstall the package")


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
    parts = args.part or ["all"]
    if args.json is not None and args.json.parent and not args.json.parent.is_dir():
        print(f"shoulder-stability bench: error: --json {args.json}: folder {args.json.parent} does not exist",
              file=sys.stderr)
        return 2
    try:
        folder = benchmarks_dir()
    except BenchmarksNotFound as err:
        print(f"shoulder-stability bench: error: {err}", file=sys.stderr)
        return 1
    command = [sys.executable, str(folder / SUITE), *(w for p in parts for w in ("--part", p))]
    if args.quick:
        command.append("--quick")
    if args.json is not None:
        command += ["--json", str(args.json.resolve())]
    with subprocess.Popen(command) as proc:
        try:
            code = proc.wait()
        except KeyboardInterrupt:  # the child has the same signal: let it stop and report
            code = proc.wait()
    return code if code >= 0 else 128 - code  # ended by a signal: as a shell reports it
