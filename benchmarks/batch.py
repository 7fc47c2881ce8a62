"""Offline throughput of ShoulderModel.solve_batch (samples per second).

    .venv/bin/python benchmarks/batch.py                  # 100 000 samples
    .venv/bin/python benchmarks/batch.py --samples 1000000 --repeat 3

Same figure as ``shoulder-stability bench --part batch``; ``--repeat`` runs it several times
and prints each (the spread shows the machine's load).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from shoulder_ros import benchmarks


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--samples", type=int, default=benchmarks.SIZES["full"]["batch"])
    p.add_argument("--repeat", type=int, default=1)
    p.add_argument("--json", type=Path, default=None, help="also write the figures as JSON")
    a = p.parse_args(argv)
    if a.samples < 2 or a.repeat < 1:
        p.error("--samples must be at least 2 and --repeat at least 1")
    res = {"machine": benchmarks.machine()}
    runs = []
    for _ in range(a.repeat):
        runs.append(benchmarks.bench_batch(a.samples))
        print(benchmarks.report({"batch": runs[-1]}), flush=True)
    res["batch_runs"] = runs
    res["machine"]["load_average_after"] = benchmarks.load_average()
    print(benchmarks.report({"machine": res["machine"]}))
    if a.json:
        a.json.write_text(benchmarks.to_json(res) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
