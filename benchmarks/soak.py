"""Soak test of stability_node: a long run at a steady input rate (a benchmark, not part of CI).

    .venv/bin/python benchmarks/soak.py                       # 10 minutes at 1 kHz
    .venv/bin/python benchmarks/soak.py --duration 60 --rate 500 --json soak.json

Three processes over real DDS, in a ROS domain of their own and discovering only this machine:

* a publisher of sensor_msgs/JointState samples (a varied motion over the whole working range,
  ``shoulder_ros.motions.varied_motion``) on a fixed schedule, like a hardware-timed sensor:
  sample k is stamped with its scheduled time (system clock) and published then (monotonic
  clock); a late sample goes out at once, none is skipped. Regular stamps are what the node's
  count of lost samples relies on (a gap in the stamps);
* the ``stability_node`` console script with the package's parameters file
  (``config/stability_node.yaml``);
* a receiver of the node's ``stability`` topic (reliable) and ``/diagnostics``.

While it runs, this script prints the node's resident memory (VmRSS) and CPU use every
``--sample-every`` seconds, and the receiver prints the latency of each minute (receive time
minus the input's stamp, both on the system clock: scheduled publication to estimate, so
it includes how late the publisher was, reported on its own). At the end it
prints the memory trend, the latency per minute and the accounting of every sample::

    published = received by the node + lost (counted by the node from stamp gaps) + unexplained
    received by the node = processed + rejected (per reason)

``unexplained`` must be zero: a sample the node never saw is counted as lost from the gap in
the stamps. Figures depend on the machine and its load; record them with the load average.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
BIN = Path(sys.executable).parent
NODE_NAME = 'stability_node'


def _percentiles(values) -> dict:
    if not len(values):
        return {'n': 0, 'p50_ms': float('nan'), 'p99_ms': float('nan'), 'max_ms': float('nan')}
    a = np.asarray(values, dtype=float) * 1e3
    return {'n': int(a.size), 'p50_ms': float(np.percentile(a, 50)), 'p99_ms': float(np.percentile(a, 99)),
            'max_ms': float(a.max())}


def _stop_flag():
    """A list that becomes [True] on SIGINT or SIGTERM (rclpy's own handlers are not installed)."""
    flag = [False]

    def handler(signum, frame):
        flag[0] = True

    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)
    return flag


# -- publisher -------------------------------------------------------------------------------
def run_publisher(args) -> int:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from rclpy.signals import SignalHandlerOptions
    from sensor_msgs.msg import JointState

    from shoulder_ros.model.stream import DEFAULT_JOINT_NAMES
    from shoulder_ros.motions import varied_motion

    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    stop = _stop_flag()
    node = rclpy.create_node('soak_publisher', namespace=args.ns)
    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.VOLATILE)
    pub = node.create_publisher(JointState, 'joint_states', qos)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    deadline = time.monotonic() + 60.0
    while pub.get_subscription_count() < 1 and not stop[0]:  # the node's subscription
        if time.monotonic() > deadline:
            print('soak publisher: no subscriber on joint_states after 60 s', file=sys.stderr)
            return 1
        executor.spin_once(timeout_sec=0.05)
    time.sleep(1.0)  # let the connection settle
    Path(args.result).with_name('publisher.started').write_text(str(time.time_ns()))
    n = int(round(args.duration * args.rate))
    _, q = varied_motion(n, args.rate, seed=1)
    msg = JointState()
    msg.name = list(DEFAULT_JOINT_NAMES)
    late_minutes: list[list[float]] = []
    start = time.monotonic()
    start_ns = time.time_ns()
    period = 1.0 / args.rate
    period_ns = 1e9 / args.rate
    published = 0
    for k in range(n):
        if stop[0]:
            break
        due = start + k * period
        wait = due - time.monotonic()
        if wait > 0:
            time.sleep(wait)
        stamp_ns = start_ns + int(round(k * period_ns))
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
        msg.position = q[k].tolist()
        pub.publish(msg)
        published += 1
        minute = int(k * period // 60)
        while len(late_minutes) <= minute:
            late_minutes.append([])
        late_minutes[minute].append(time.monotonic() - due)
    elapsed = time.monotonic() - start
    result = {'published': published, 'planned': n, 'elapsed_s': elapsed, 'rate_hz': args.rate,
              'late_per_minute': [_percentiles(m) for m in late_minutes]}
    Path(args.result).write_text(json.dumps(result))
    print(f'soak publisher: published {published} samples in {elapsed:.1f} s', flush=True)
    time.sleep(0.5)  # let the last samples leave before the participant goes
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


# -- receiver --------------------------------------------------------------------------------
def run_receiver(args) -> int:
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from rclpy.signals import SignalHandlerOptions
    from shoulder_msgs.msg import StabilityEstimate

    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    stop = _stop_flag()
    node = rclpy.create_node('soak_receiver', namespace=args.ns)
    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.VOLATILE)
    minutes: list[list[float]] = []
    state = {'count': 0, 'non_finite': 0, 'first_stamp': None, 'last_stamp': None, 'out_of_order': 0,
             'diagnostics': None, 'printed': 0}
    fqn = f'{args.ns.rstrip("/")}/{NODE_NAME}'

    def on_estimate(msg):
        now = time.time_ns()
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        if state['first_stamp'] is None:
            state['first_stamp'] = stamp
        if state['last_stamp'] is not None and stamp <= state['last_stamp']:
            state['out_of_order'] += 1
        state['last_stamp'] = stamp
        state['count'] += 1
        values = list(msg.muscle_forces) + [msg.contact_force.x, msg.contact_force.y, msg.contact_force.z,
                                            msg.anterior_margin, msg.contact_force_magnitude]
        if not all(math.isfinite(v) for v in values):
            state['non_finite'] += 1
        minute = int((stamp - args.t0_ns) // 60_000_000_000)
        while len(minutes) <= max(minute, 0):
            minutes.append([])
        minutes[max(minute, 0)].append((now - stamp) * 1e-9)

    def on_diagnostics(msg):
        for st in msg.status:
            if st.name.startswith(fqn + ':'):
                d = {kv.key: kv.value for kv in st.values}
                d['_level'] = st.level[0] if isinstance(st.level, bytes) else int(st.level)
                d['_message'] = st.message
                state['diagnostics'] = d

    node.create_subscription(StabilityEstimate, 'stability', on_estimate, qos)
    node.create_subscription(DiagnosticArray, '/diagnostics', on_diagnostics, qos)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    progress = Path(args.result).with_name('progress.json')
    next_progress = time.monotonic()
    while not stop[0]:
        executor.spin_once(timeout_sec=0.1)
        if time.monotonic() >= next_progress:  # for the orchestrator: the node's latest counts
            tmp = progress.with_suffix('.tmp')
            tmp.write_text(json.dumps({'received': state['count'], 'diagnostics': state['diagnostics']}))
            os.replace(tmp, progress)
            next_progress += 1.0
        # print each minute once the next one has begun (its samples are then all in)
        while state['printed'] < len(minutes) - 1:
            m = state['printed']
            p = _percentiles(minutes[m])
            d = state['diagnostics'] or {}
            print(f'soak receiver: minute {m + 1}: {p["n"]} estimates, latency p50 {p["p50_ms"]:.2f} ms, '
                  f'p99 {p["p99_ms"]:.2f} ms, max {p["max_ms"]:.1f} ms; node: processed {d.get("processed")}, '
                  f'lost {d.get("lost_from_stamp_gaps")}, rejected {d.get("rejected")}', flush=True)
            state['printed'] += 1
    result = {'received': state['count'], 'non_finite': state['non_finite'], 'out_of_order': state['out_of_order'],
              'latency_per_minute': [_percentiles(m) for m in minutes],
              'latency_all': _percentiles([x for m in minutes for x in m]),
              'diagnostics': state['diagnostics']}
    Path(args.result).write_text(json.dumps(result))
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


# -- the node's resources ----------------------------------------------------------------------
def _proc_status(pid: int) -> dict:
    """VmRSS and VmHWM [MB], threads, CPU time [s] of a process, from /proc."""
    out = {}
    with open(f'/proc/{pid}/status') as f:
        for line in f:
            key, _, value = line.partition(':')
            if key in ('VmRSS', 'VmHWM'):
                out[key] = int(value.split()[0]) / 1024.0
            elif key == 'Threads':
                out['threads'] = int(value)
    with open(f'/proc/{pid}/stat') as f:
        fields = f.read().rsplit(')', 1)[1].split()
    out['cpu_s'] = (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')
    return out


def _slope_per_minute(t_s, y) -> float:
    if len(t_s) < 3:
        return float('nan')
    return float(np.polyfit(np.asarray(t_s) / 60.0, np.asarray(y), 1)[0])


# -- orchestration ---------------------------------------------------------------------------
def run_soak(args) -> int:
    from _common import machine

    from shoulder_ros.node.process import child_env

    domain = args.domain if args.domain is not None else 102 + os.getpid() % 100
    env = child_env(ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    work = Path(tempfile.mkdtemp(prefix='shoulder-soak-'))
    ns = args.ns
    t0_ns = time.time_ns()
    me = [sys.executable, str(Path(__file__).resolve())]
    common = ['--ns', ns, '--duration', str(args.duration), '--rate', str(args.rate), '--t0-ns', str(t0_ns)]
    info = machine()
    print(f'soak: {args.duration:g} s at {args.rate:g} Hz, domain {domain}, logs in {work}')
    print(f'soak: machine {info}')
    node_log = open(work / 'node.log', 'w')  # noqa: SIM115
    node_cmd = [str(BIN / 'stability_node'), '--ros-args', '-r', f'__ns:={ns}', '--params-file',
                str(REPO / 'config' / 'stability_node.yaml')] + [a for p in args.param for a in ('-p', p)]
    procs = {}
    samples = []
    try:
        procs['node'] = subprocess.Popen(node_cmd, env=env, stdout=node_log, stderr=subprocess.STDOUT,
                                         stdin=subprocess.DEVNULL)
        procs['receiver'] = subprocess.Popen(me + ['--role', 'receiver', '--result', str(work / 'receiver.json')]
                                             + common, env=env, stdin=subprocess.DEVNULL)
        procs['publisher'] = subprocess.Popen(me + ['--role', 'publisher', '--result', str(work / 'publisher.json')]
                                              + common, env=env, stdin=subprocess.DEVNULL)
        node_pid = procs['node'].pid
        started = None  # when the publisher begins (the node is then up and matched)
        last_cpu = None
        next_sample = 0.0
        while procs['publisher'].poll() is None:
            for name in ('node', 'receiver'):
                if procs[name].poll() is not None:
                    raise RuntimeError(f'{name} ended early (code {procs[name].returncode}); see {work}')
            now = time.monotonic()
            if started is None and (work / 'publisher.started').exists():
                started = next_sample = now
            if started is not None and now >= next_sample:
                s = _proc_status(node_pid)
                s['t_s'] = now - started
                cpu = {name: _proc_status(p.pid)['cpu_s'] for name, p in procs.items()}
                for name, c in cpu.items():
                    s[f'cpu_percent_{name}'] = (float('nan') if last_cpu is None
                                                else 100.0 * (c - last_cpu[1][name]) / (now - last_cpu[0]))
                s['cpu_percent'] = s['cpu_percent_node']
                last_cpu = (now, cpu)
                s['load_average'] = os.getloadavg()[0]
                samples.append(s)
                print(f'soak: t {s["t_s"]:6.0f} s  node RSS {s["VmRSS"]:7.1f} MB (peak {s["VmHWM"]:.1f}), '
                      f'CPU node {s["cpu_percent"]:5.1f} %, publisher {s["cpu_percent_publisher"]:5.1f} %, '
                      f'receiver {s["cpu_percent_receiver"]:5.1f} %, {s["threads"]} threads, '
                      f'load {s["load_average"]:.2f}', flush=True)
                next_sample += args.sample_every
            time.sleep(0.2)
        if procs['publisher'].returncode != 0:
            raise RuntimeError(f'the publisher failed (code {procs["publisher"].returncode})')
        publisher = json.loads((work / 'publisher.json').read_text())
        # wait until the node has worked through its queue: every sample seen or counted lost,
        # or its counts stop changing for 3 s (samples lost at the very end leave no gap)
        drain_start = time.monotonic()
        last, still = None, 0
        while time.monotonic() - drain_start < 120.0 and still < 3:
            time.sleep(1.0)
            count = _node_count(work)
            if count is not None and sum(count) >= publisher['published']:
                time.sleep(1.5)  # one more diagnostics period with the final counts
                break
            still = still + 1 if count is not None and count == last else 0
            last = count
        samples.append(dict(_proc_status(node_pid), t_s=time.monotonic() - started, cpu_percent=float('nan'),
                            load_average=os.getloadavg()[0]))
        procs['receiver'].send_signal(signal.SIGINT)
        procs['receiver'].wait(60)
        receiver = json.loads((work / 'receiver.json').read_text())
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        for p in procs.values():
            try:
                p.wait(30)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        node_log.close()
    node_code = procs['node'].returncode
    report = summarise(args, info, samples, publisher, receiver, node_code)
    print(report['text'])
    if args.json:
        Path(args.json).write_text(json.dumps({k: v for k, v in report.items() if k != 'text'}, indent=1))
    return 0 if report['unexplained'] == 0 and receiver['non_finite'] == 0 and node_code == 0 else 1


def _node_count(work: Path):
    """(received, lost) of the node's latest diagnostics as the receiver saw them, or None."""
    try:
        d = json.loads((work / 'progress.json').read_text()).get('diagnostics') or {}
        return int(d['received']), int(d['lost_from_stamp_gaps'])
    except (OSError, ValueError, KeyError):
        return None


def summarise(args, info, samples, publisher, receiver, node_code) -> dict:
    d = receiver.get('diagnostics') or {}
    as_int = lambda k: int(d.get(k, 0))  # noqa: E731
    published = publisher['published']
    node_received = as_int('received')
    processed = as_int('processed')
    rejected = as_int('rejected')
    lost = as_int('lost_from_stamp_gaps')
    unexplained = published - node_received - lost
    warm = [s for s in samples if s['t_s'] >= 60.0] or samples
    rss_slope = _slope_per_minute([s['t_s'] for s in warm], [s['VmRSS'] for s in warm])
    lines = ['', f'soak summary: {args.duration:g} s at {args.rate:g} Hz (node exit code {node_code})',
             f'  machine: {info.get("cpu", "?")}, {info.get("cpus")} CPUs, load average at start '
             f'{info.get("load_average", ("?",))[0]}',
             f'  node RSS: {samples[0]["VmRSS"]:.1f} MB at {samples[0]["t_s"]:.0f} s, '
             f'{warm[0]["VmRSS"]:.1f} MB at {warm[0]["t_s"]:.0f} s, {samples[-1]["VmRSS"]:.1f} MB at the end '
             f'(peak {samples[-1]["VmHWM"]:.1f} MB); trend after the first minute {rss_slope:+.3f} MB/min',
             '  CPU (mean, % of one core): ' + ', '.join(
                 f'{name} {np.nanmean([s.get(f"cpu_percent_{name}", float("nan")) for s in samples]):.0f}'
                 for name in ('node', 'publisher', 'receiver')),
             f'  samples: published {published}, received by the node {node_received}, processed {processed}, '
             f'rejected {rejected}, lost (stamp gaps) {lost}, unexplained {unexplained}',
             f'  estimates received: {receiver["received"]} of {d.get("published_samples")} published by the node; '
             f'non-finite {receiver["non_finite"]}, out of order {receiver["out_of_order"]}',
             '',
             '  | minute | estimates | latency p50 [ms] | p99 [ms] | max [ms] | publisher late p99 [ms] '
             '| node RSS [MB] |',
             '  |---|---|---|---|---|---|---|']
    lat = receiver['latency_per_minute']
    late = publisher['late_per_minute']
    for m, p in enumerate(lat):
        rss = [s['VmRSS'] for s in samples if m * 60 <= s['t_s'] < (m + 1) * 60]
        lp = late[m]['p99_ms'] if m < len(late) else float('nan')
        lines.append(f'  | {m + 1} | {p["n"]} | {p["p50_ms"]:.2f} | {p["p99_ms"]:.2f} | {p["max_ms"]:.1f} | '
                     f'{lp:.2f} | {rss[-1] if rss else float("nan"):.1f} |')
    a = receiver['latency_all']
    lines.append(f'  all: latency p50 {a["p50_ms"]:.2f} ms, p99 {a["p99_ms"]:.2f} ms, max {a["max_ms"]:.1f} ms')
    return {'text': '\n'.join(lines), 'unexplained': unexplained, 'published': published,
            'node_received': node_received, 'processed': processed, 'rejected': rejected, 'lost': lost,
            'rss_samples': samples, 'rss_slope_mb_per_min': rss_slope, 'receiver': receiver,
            'publisher': publisher, 'machine': info, 'diagnostics': d}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--duration', type=float, default=600.0, help='seconds of input (default 600)')
    ap.add_argument('--rate', type=float, default=1000.0, help='input rate [Hz] (default 1000)')
    ap.add_argument('--sample-every', type=float, default=10.0, help='seconds between RSS samples (default 10)')
    ap.add_argument('--ns', default='/soak', help='namespace of the three processes (default /soak)')
    ap.add_argument('--domain', type=int, default=None, help='ROS_DOMAIN_ID (default: 102 + pid %% 100)')
    ap.add_argument('--param', action='append', default=[], metavar='NAME:=VALUE',
                    help='extra node parameter (repeatable), e.g. marker_rate_hz:=0.0')
    ap.add_argument('--json', default=None, help='write every figure to this JSON file')
    ap.add_argument('--role', choices=('publisher', 'receiver'), help=argparse.SUPPRESS)
    ap.add_argument('--result', help=argparse.SUPPRESS)
    ap.add_argument('--t0-ns', type=int, default=0, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if not (math.isfinite(args.duration) and args.duration > 0):
        ap.error(f'--duration must be a positive number of seconds, got {args.duration!r}')
    if not (math.isfinite(args.rate) and 0 < args.rate <= 10000):
        ap.error(f'--rate must lie in (0, 10000] Hz, got {args.rate!r}')
    if not (math.isfinite(args.sample_every) and args.sample_every > 0):
        ap.error(f'--sample-every must be a positive number of seconds, got {args.sample_every!r}')
    if args.role == 'publisher':
        return run_publisher(args)
    if args.role == 'receiver':
        return run_receiver(args)
    return run_soak(args)


if __name__ == '__main__':
    sys.exit(main())
