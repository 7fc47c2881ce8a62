"""End-to-end latency of stability_node over DDS, dropped samples, the highest rate kept up with.

    .venv/bin/python benchmarks/live_latency.py                       # 250, 500, 1000 Hz, 10 s each
    .venv/bin/python benchmarks/live_latency.py --rates 1000 2000 --duration 30 --no-search
    .venv/bin/python benchmarks/live_latency.py --node-arg -p --node-arg stability_demand:=false

A publisher process sends JointState samples (a varied motion, fixed schedule), the node runs
in its own process (python -m shoulder_ros.node.stability_node), and this process receives
glenohumeral/contact_force: latency is the receipt time minus the publish time of the sample
it answers (system clock). The node's own counters (received, processed, lost, rejected) come
from its diagnostics; ``~/reset`` clears them before each rate. After the rates, higher ones
are tried (--search) until one is not kept up with; then a relay node that computes nothing
gives the floor of rclpy and DDS. Everything runs in a ROS domain of its own, discovering
only this machine. Same figures as ``shoulder-stability bench --part live``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from shoulder_ros import benchmarks


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rates", type=float, nargs="+", default=list(benchmarks.LIVE_RATES), metavar="HZ")
    p.add_argument("--duration", type=float, default=benchmarks.SIZES["full"]["live_duration_s"], metavar="S",
                   help="seconds per rate")
    p.add_argument("--search", type=float, nargs="*", default=list(benchmarks.LIVE_SEARCH), metavar="HZ",
                   help="higher rates to try, in order, until one is not kept up with")
    p.add_argument("--no-search", action="store_true")
    p.add_argument("--no-relay", action="store_true", help="skip the relay (the floor of rclpy and DDS)")
    p.add_argument("--node-arg", action="append", default=[], metavar="WORD",
                   help="a --ros-args word for the node (repeat), e.g. --node-arg -p --node-arg marker_rate_hz:=0.0")
    p.add_argument("--json", type=Path, default=None, help="also write the figures as JSON")
    a = p.parse_args(argv)
    if a.duration <= 0 or any(r <= 0 for r in a.rates + a.search):
        p.error("rates and --duration must be positive")
    res = {"machine": benchmarks.machine(),
           "live": benchmarks.bench_live(a.rates, a.duration, search=() if a.no_search else a.search,
                                         relay=not a.no_relay, node_args=a.node_arg)}
    return benchmarks.finish(res, a.json)


if __name__ == "__main__":
    sys.exit(main())
