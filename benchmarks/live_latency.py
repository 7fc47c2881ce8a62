"""End-to-end latency of stability_node over DDS, dropped samples, the highest rate kept up with.

    .venv/bin/python benchmarks/live_latency.py                       # 250, 500, 1000 Hz, 10 s each
    .venv/bin/python benchmarks/live_latency.py --rates 1000 2000 --duration 30 --no-search
    .venv/bin/python benchmarks/live_latency.py --node-arg -p --node-arg stability_demand:=false
    .venv/bin/python benchmarks/live_latency.py --topic-costs          # what each output topic costs at 1 kHz

A publisher process sends JointState samples (a varied motion, fixed schedule), the node runs
in its own process (python -m shoulder_ros.node.stability_node), and this process receives
glenohumeral/contact_force: latency is the receipt time minus the publish time of the sample
it answers (system clock). The node's own counters (received, processed, lost, rejected) come
from its diagnostics; ``~/reset`` clears them before each rate. After the rates, higher ones
are tried (--search) until one is not kept up with; then a relay node that computes nothing
gives the floor of rclpy and DDS. Everything runs in a ROS domain of its own, discovering
only this machine. Same figures as ``shoulder-stability bench --part live``.

``--topic-costs`` measures what each per-sample output topic costs (:func:`bench_topic_costs`):
the node at one rate (1 kHz) with every topic, with only the contact force and the flag, with
each topic switched off in turn and with none (``output_topics``), a subscriber in this process
on every topic published, the configurations in turn for several rounds, then the relay; a
topic's cost is the node's CPU per processed sample with every topic minus that without it
(median over the rounds).

The publisher and the relay are this file too, run as child processes
(``python benchmarks/live_latency.py live-publisher|live-relay ...``).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from _common import SIZES, finish, load_average, machine, ms, percentiles

from shoulder_ros.model.stream import DEFAULT_JOINT_NAMES
from shoulder_ros.motions import varied_motion

#: input rates [Hz] of a full run
LIVE_RATES = SIZES["full"]["live_rates"]
#: rates tried above the nominal ones, in order, until one is not kept up with
LIVE_SEARCH = SIZES["full"]["live_search"]
#: this file, the program of the publisher and relay child processes
PROGRAM = str(Path(__file__).resolve())
#: kept up with: every sample answered, and the median latency below this [s]. A node slower
#: than its input builds a queue whose latency grows for as long as the input lasts; a node that
#: keeps up works off the queue a stall of the machine leaves (that shows in the p99, not here).
KEPT_UP_MEDIAN_S = 0.005
CONTACT_TOPIC = "glenohumeral/contact_force"
#: message types whose CDR starts with a std_msgs/Header: the stamp is in bytes 4 to 12
STAMPED_TYPES = ("geometry_msgs/msg/WrenchStamped", "shoulder_msgs/msg/MuscleForces",
                 "shoulder_msgs/msg/StabilityEstimate")
#: messages taken per callback at most by a receiver of several topics (the queue of one topic drained)
RECEIVER_DRAIN = 50
#: a publish later than this [s] on its schedule is a stall of the publisher (see ``latency_undisturbed``)
UNDISTURBED_LATE_S = 0.001
#: samples within this time [s] after such a stall are left out of ``latency_undisturbed``
UNDISTURBED_S = 0.100


def _child_env(domain_id: int) -> dict:
    from shoulder_ros.node.process import child_env  # noqa: PLC0415

    return child_env(ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")


def _use_domain(domain_id: int) -> dict:
    """This process's ROS domain set to ``domain_id`` (localhost discovery), as for the children of
    :func:`_child_env`; returns the previous values, for :func:`_restore_env`."""
    saved = {k: os.environ.get(k) for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")}
    os.environ["ROS_DOMAIN_ID"] = str(domain_id)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    return saved


def _restore_env(saved: dict) -> None:
    """Put back the environment values of :func:`_use_domain` (unset where they were unset)."""
    for key, value in saved.items():
        if value is None:
            os.environ.pop(key, None)
        else:
            os.environ[key] = value


def _stat_cpu(path: str):
    """(name, user + system CPU time [s]) of the process or thread whose /proc stat file is
    ``path``, or None (Linux /proc)."""
    try:
        with open(path) as f:
            head, tail = f.read().rsplit(")", 1)
        fields = tail.split()
        return head.split("(", 1)[1], (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError):
        return None


def _cpu_seconds(pid: int):
    """User + system CPU time [s] of a process so far, or None."""
    got = _stat_cpu(f"/proc/{pid}/stat")
    return None if got is None else got[1]


def _thread_cpu(pid: int):
    """User + system CPU time [s] of each thread of a process so far, by thread id: (name, s),
    or None."""
    try:
        tids = os.listdir(f"/proc/{pid}/task")
    except OSError:
        return None
    got = {tid: _stat_cpu(f"/proc/{pid}/task/{tid}/stat") for tid in tids}
    return {tid: v for tid, v in got.items() if v is not None}


def thread_cpu_per_sample(before, after, samples: int) -> dict | None:
    """Each thread name's CPU time per sample [s] between two :func:`_thread_cpu` readings
    (threads of one name summed; those under 1 us per sample left out), largest first."""
    if before is None or after is None or samples <= 0:
        return None
    by = {}
    for tid, (name, cpu) in after.items():
        by[name] = by.get(name, 0.0) + (cpu - before.get(tid, (name, 0.0))[1]) / samples
    return {k: v for k, v in sorted(by.items(), key=lambda kv: -kv[1]) if v >= 1e-6}


def scheduler_jitter(seconds: float = 2.0, period_s: float = 0.001) -> dict:
    """How late a 1 ms sleep of this process wakes up [s]: the machine's scheduling floor.

    A latency percentile of a live node cannot be better than the stalls measured here: on a
    shared virtual machine, a process that asked to run is sometimes not run for tens of ms.
    """
    late = []
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        t0 = time.monotonic()
        time.sleep(period_s)
        late.append(time.monotonic() - t0 - period_s)
    a = np.asarray(late)
    out = percentiles(a)
    out["p99_9"] = float(np.percentile(a, 99.9)) if a.size else float("nan")
    out["over_5ms_per_s"] = float((a > 0.005).sum() / seconds)
    return out


def _log_tail(path: Path, lines: int = 12) -> str:
    try:
        text = path.read_text(errors="replace").strip().splitlines()
    except OSError:
        return "(no log)"
    return "\n".join(text[-lines:]) or "(empty log)"


def _stop(proc: subprocess.Popen, timeout: float = 10.0):
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


class _Receiver:
    """The benchmark's own node: contact_force (raw bytes: the stamp is all it needs) and diagnostics.

    ``topics`` ({topic: type name}, raw bytes each): the node's outputs to receive instead, as a
    consumer of each would; the latency is measured on the first stamped one (None: none is
    stamped), the others are counted. Each callback then takes what waits in its topic's queue
    (at most :data:`RECEIVER_DRAIN`), so that this process keeps up with several topics at 1 kHz.
    """

    def __init__(self, context, node_fqn: str, topics=None):
        from diagnostic_msgs.msg import DiagnosticArray  # noqa: PLC0415
        from rclpy.executors import SingleThreadedExecutor  # noqa: PLC0415
        from rclpy.node import Node  # noqa: PLC0415
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy  # noqa: PLC0415
        from std_srvs.srv import Trigger  # noqa: PLC0415

        from shoulder_ros.node.messages import message_class  # noqa: PLC0415

        self.node = Node("bench_receiver", context=context)
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=5000, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
        self.received: list = []  # (receive time ns, stamp ns)
        drain = topics is not None
        topics = {CONTACT_TOPIC: STAMPED_TYPES[0]} if topics is None else dict(topics)
        self.latency_topic = next((t for t, ty in topics.items() if ty in STAMPED_TYPES), None)
        self.counts = {t: 0 for t in topics}
        self.subs = {t: self.node.create_subscription(message_class(ty), t, self._callback(t, drain), qos, raw=True)
                     for t, ty in topics.items()}
        self.sub = self.subs.get(self.latency_topic)
        self.diagnostics = None
        self.diag_count = 0
        self._prefix = node_fqn + ":"
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, 100)
        self.reset = self.node.create_client(Trigger, node_fqn + "/reset")
        self._trigger = Trigger
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)

    def _callback(self, topic: str, drain: bool):
        stamped = topic == self.latency_topic

        def take(raw: bytes):
            self.counts[topic] += 1
            if stamped:
                now = time.time_ns()
                sec = int.from_bytes(raw[4:8], "little", signed=True)
                nsec = int.from_bytes(raw[8:12], "little")
                self.received.append((now, sec * 1_000_000_000 + nsec))

        def on_message(raw: bytes):
            take(raw)
            if drain:
                sub = self.subs[topic]
                for _ in range(RECEIVER_DRAIN - 1):
                    with sub.handle:
                        taken = sub.handle.take_message(sub.msg_type, sub.raw)
                    if taken is None:
                        break
                    take(taken[0])
        return on_message

    def matched(self) -> bool:
        """Every subscription has its publisher."""
        return all(sub.get_publisher_count() >= 1 for sub in self.subs.values())

    def clear(self) -> None:
        self.received.clear()
        self.counts = {t: 0 for t in self.counts}

    def _on_diag(self, msg):
        for st in msg.status:
            if st.name.startswith(self._prefix):
                self.diagnostics = {kv.key: kv.value for kv in st.values}
                self.diag_count += 1

    def spin_until(self, predicate, timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while not predicate():
            if time.monotonic() > deadline:
                return predicate()
            self.executor.spin_once(timeout_sec=0.02)
        return True

    def call_reset(self, timeout: float = 10.0) -> bool:
        if not self.reset.wait_for_service(timeout_sec=timeout):
            return False
        fut = self.reset.call_async(self._trigger.Request())
        return self.spin_until(fut.done, timeout) and bool(fut.result().success)

    def fresh_diagnostics(self, timeout: float = 5.0):
        """The diagnostics of a status published after this call (None on timeout)."""
        n = self.diag_count
        self.spin_until(lambda: self.diag_count >= n + 2, timeout)  # the second one is surely fresh
        return self.diagnostics

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()


def _live_run(rx: _Receiver, rate_hz: float, duration_s: float, env: dict, work: Path, with_diag: bool,
              seed: int, server_pid: int | None = None, namespace: str = "/") -> dict:
    """One run at ``rate_hz``: a publisher process (its joint_states in ``namespace``), then the
    answers and the node's counters."""
    if with_diag and not rx.call_reset():
        raise RuntimeError("the node's ~/reset service did not answer")
    rx.clear()
    cpu0 = _cpu_seconds(server_pid) if server_pid else None
    threads0 = _thread_cpu(server_pid) if server_pid else None
    n = max(round(rate_hz * duration_s), 1)
    out = work / f"publisher_{int(rate_hz)}.json"
    with open(work / f"publisher_{int(rate_hz)}.log", "w") as log:
        pub = subprocess.Popen([sys.executable, PROGRAM, "live-publisher", "--rate-hz",
                                repr(float(rate_hz)), "--samples", str(n), "--seed", str(seed), "--out", str(out),
                                "--namespace", namespace],
                               env=env, stdout=log, stderr=subprocess.STDOUT)
        try:
            rx.spin_until(lambda: pub.poll() is not None, duration_s + 60.0)
        finally:
            _stop(pub)
    if pub.returncode != 0 or not out.exists():
        raise RuntimeError(f"the publisher failed (exit {pub.returncode}):\n"
                           + _log_tail(work / f"publisher_{int(rate_hz)}.log"))
    info = json.loads(out.read_text())
    published = info["published"]
    # the answers still in flight: wait until all arrived (on every topic received) or none came for a second
    def arrived():
        return sum(rx.counts.values())

    last = [arrived(), time.monotonic()]

    def settled():
        if arrived() >= published * len(rx.counts):
            return True
        if arrived() != last[0]:
            last[0], last[1] = arrived(), time.monotonic()
        return time.monotonic() - last[1] > 1.0

    rx.spin_until(settled, 60.0)
    cpu1 = _cpu_seconds(server_pid) if server_pid else None
    threads1 = _thread_cpu(server_pid) if server_pid else None
    publish_ns = np.load(work / info["publish_times"])
    stamp0, period_ns = info["stamp0_ns"], info["period_ns"]
    recv = np.array(rx.received, dtype=np.int64).reshape(-1, 2)
    idx = np.rint((recv[:, 1] - stamp0) / period_ns).astype(np.int64)
    mine = (idx >= 0) & (idx < len(publish_ns))
    recv, idx = recv[mine], idx[mine]
    unique = len(np.unique(idx))
    latency = (recv[:, 0] - publish_ns[idx]) * 1e-9  # from the publish call to the receipt
    from_stamp = (recv[:, 0] - recv[:, 1]) * 1e-9  # from the scheduled time (includes publisher lateness)
    # undisturbed: the publisher kept its schedule for this sample and the UNDISTURBED_S before it
    # (a stalled publisher sends the samples it owes in a burst, which then queue at the node)
    late = np.load(work / info["lateness"])
    stalled = late > UNDISTURBED_LATE_S
    window = max(int(round(UNDISTURBED_S * rate_hz)), 1)
    recent = np.convolve(stalled.astype(np.int64), np.ones(window + 1, dtype=np.int64))[:len(late)] > 0
    res = {"rate_hz": rate_hz, "duration_s": duration_s, "published": published, "answered": unique,
           "dropped": published - unique, "latency": percentiles(latency), "latency_from_schedule":
           percentiles(from_stamp), "latency_undisturbed": percentiles(latency[~recent[idx]]),
           "publisher_late": info["late"], "achieved_rate_hz": info["achieved_rate_hz"],
           # CPU time of the node (or relay) per sample published: its share of a core at this rate
           "server_cpu_per_sample_s": None if cpu0 is None or cpu1 is None else (cpu1 - cpu0) / max(published, 1),
           # the same per thread name (the Python thread, the DDS threads)
           "server_threads_cpu_per_sample_s": thread_cpu_per_sample(threads0, threads1, published)}
    if rx.latency_topic is None:  # nothing stamped received: the samples answered on every topic received
        res["answered"] = min(rx.counts.values()) if rx.counts else None
        res["dropped"] = None if res["answered"] is None else published - res["answered"]
    if len(rx.counts) > 1 or rx.latency_topic != CONTACT_TOPIC:
        res["latency_topic"] = rx.latency_topic
        res["received_per_topic"] = dict(rx.counts)
        res["dropped_any_topic"] = published - min(rx.counts.values()) if rx.counts else None
    if with_diag:
        d = rx.fresh_diagnostics() or {}
        keys = ("received", "processed", "rejected", "lost_from_stamp_gaps", "published_samples",
                "compute_time_p50_ms", "compute_time_p99_ms", "output_errors")
        res["node"] = {k: d.get(k) for k in keys}
        try:
            processed = int(d.get("processed"))
        except (TypeError, ValueError):
            processed = 0
        cpu = res["server_cpu_per_sample_s"]
        # per sample processed: a node that lost samples did less work, not the same work faster
        res["server_cpu_per_processed_s"] = None if cpu is None or processed <= 0 else cpu * published / processed
    res["kept_up"] = bool(res["dropped"] == 0 and (rx.latency_topic is None
                                                   or res["latency"]["median"] <= KEPT_UP_MEDIAN_S))
    return res


def _start(program_args, name: str, work: Path, env: dict):
    """A Python program of the benchmark as a child process, its output in ``work``/``name``.log."""
    log = open(work / f"{name}.log", "w")
    proc = subprocess.Popen([sys.executable, *program_args], env=env, stdout=log, stderr=subprocess.STDOUT)
    return proc, log


def _relay_runs(context, rates, duration_s: float, env: dict, work: Path) -> list:
    """The relay node that computes nothing, run at each rate; its runs."""
    proc, log = _start([PROGRAM, "live-relay"], "relay", work, env)
    rx = _Receiver(context, "/bench_relay")
    try:
        if not rx.spin_until(lambda: rx.sub.get_publisher_count() >= 1, 60.0):
            raise RuntimeError("the relay did not come up within 60 s:\n" + _log_tail(work / "relay.log"))
        return [_live_run(rx, r, duration_s, env, work, False, seed=1, server_pid=proc.pid) for r in rates]
    finally:
        rx.close()
        _stop(proc)
        log.close()


def bench_live(rates=LIVE_RATES, duration_s: float = 10.0, *, search=LIVE_SEARCH, relay: bool = True,
               node_args=(), domain_id: int | None = None, workdir=None) -> dict:
    """End-to-end latency of ``stability_node`` at each input rate, drops, highest rate kept up with.

    Three processes: a publisher of JointState samples (a varied motion, on a fixed schedule,
    each stamped with its scheduled time; the actual time of each publish call is recorded),
    the node (``python -m shoulder_ros.node.stability_node``, default parameters plus
    ``node_args`` as ``--ros-args`` words) and this process receiving the node's
    ``glenohumeral/contact_force`` (reliable) and ``/diagnostics``. Latency is the receipt time
    minus the publish time of the sample it answers (system clock); ``latency_undisturbed`` the
    same over the samples sent while the publisher kept its schedule (no publish more than
    :data:`UNDISTURBED_LATE_S` late within :data:`UNDISTURBED_S` before): a stalled publisher
    sends the samples it owes in a burst, and the publisher's own lateness (``publisher_late``)
    measures how often this machine stalls a process that asked to run. ``dropped`` counts
    samples published and never answered. Before each rate the node's ``~/reset`` clears its counters;
    after it the node's own counts (received, processed, lost from stamp gaps, rejected) are
    read from a fresh diagnostics status. After ``rates``, ``search`` rates are tried in order
    until one is not kept up with (:data:`KEPT_UP_MEDIAN_S`). With ``relay``, the same runs at
    ``rates`` with a node that only copies each stamp into a WrenchStamped (the floor of rclpy
    and DDS on this machine). Runs in its own ROS domain, discovering only this machine.
    """
    import rclpy  # noqa: PLC0415
    from rclpy.context import Context  # noqa: PLC0415

    if domain_id is None:
        domain_id = 102 + os.getpid() % 100  # away from the test sessions' 1..101
    env = _child_env(domain_id)
    own = workdir is None
    work = Path(tempfile.mkdtemp(prefix="shoulder_bench_live_") if own else workdir)
    saved = _use_domain(domain_id)
    context = Context()
    rclpy.init(context=context)
    result = {"domain_id": domain_id, "duration_s": duration_s, "node_args": list(node_args), "runs": [],
              "search": [], "relay": [], "load_before": load_average(),
              "scheduler_jitter": scheduler_jitter(min(2.0, max(duration_s, 0.5)))}
    try:
        def start(program_args, name):
            return _start(program_args, name, work, env)

        node, log = start(["-m", "shoulder_ros.node.stability_node", "--ros-args", *node_args], "stability_node")
        rx = _Receiver(context, "/stability_node")
        try:
            if not rx.spin_until(lambda: rx.sub.get_publisher_count() >= 1 and rx.diagnostics is not None, 60.0):
                raise RuntimeError("stability_node did not come up within 60 s:\n"
                                   + _log_tail(work / "stability_node.log"))
            for r in rates:
                result["runs"].append(_live_run(rx, r, duration_s, env, work, True, seed=1, server_pid=node.pid))
            if search and all(run["kept_up"] for run in result["runs"]):
                for r in search:
                    run = _live_run(rx, r, duration_s, env, work, True, seed=1, server_pid=node.pid)
                    result["search"].append(run)
                    if not run["kept_up"]:
                        break
        finally:
            rx.close()
            _stop(node)
            log.close()
        kept = [run["rate_hz"] for run in result["runs"] + result["search"] if run["kept_up"]]
        result["highest_rate_kept_up_hz"] = max(kept) if kept else None
        first_fail = next((run["rate_hz"] for run in result["runs"] + result["search"] if not run["kept_up"]), None)
        result["first_rate_not_kept_up_hz"] = first_fail
        if relay:
            result["relay"] = _relay_runs(context, rates, duration_s, env, work)
    finally:
        context.try_shutdown()
        _restore_env(saved)
        if own:
            shutil.rmtree(work, ignore_errors=True)
    result["load_after"] = load_average()
    return result


def topic_configurations() -> list:
    """[(label, output_topics)] of :func:`bench_topic_costs`: every topic, the contact force and the
    flag, each topic switched off in turn, none."""
    from shoulder_ros.outputs import FLAG_TOPIC, TOPICS  # noqa: PLC0415

    every = list(TOPICS)
    return ([("all", every), ("contact_force + anterior_instability", [CONTACT_TOPIC, FLAG_TOPIC])]
            + [(f"without {t}", [x for x in every if x != t]) for t in every] + [("none", [])])


def _output_topics_arg(topics) -> str:
    """``output_topics:=[a, b]`` for ``-p`` (``[]``: none)."""
    return "output_topics:=[" + ", ".join(topics) + "]"


def bench_topic_costs(rate_hz: float = 1000.0, duration_s: float = 10.0, *, rounds: int = 3, relay: bool = True,
                      node_args=(), domain_id: int | None = None, workdir=None, configurations=None) -> dict:
    """What each per-sample output topic costs the node at ``rate_hz``: CPU per sample, latency, losses.

    One node per configuration of :func:`topic_configurations` (``output_topics`` set with
    ``-p``, plus ``node_args``; each in a namespace of its own), all started at once and left
    idle between their runs. Then ``rounds`` times, the configurations in turn (so that a change
    of the machine's load spreads over all of them): a receiver in this process subscribes to
    every topic the node publishes (raw bytes, reliable, as a consumer of each would: a publish
    without a subscriber costs less), and one :func:`_live_run` of ``duration_s``. The node's CPU
    comes from /proc of its process over the run, per sample it processed (its diagnostics);
    latency from the first stamped topic published (the contact force when it is). Then the relay
    at the same rate. ``costs``: :func:`topic_costs`.
    """
    import rclpy  # noqa: PLC0415
    from rclpy.context import Context  # noqa: PLC0415

    from shoulder_ros.outputs import TOPICS  # noqa: PLC0415

    configurations = topic_configurations() if configurations is None else list(configurations)
    if domain_id is None:
        domain_id = 102 + os.getpid() % 100
    env = _child_env(domain_id)
    own = workdir is None
    work = Path(tempfile.mkdtemp(prefix="shoulder_bench_topics_") if own else workdir)
    saved = _use_domain(domain_id)
    context = Context()
    rclpy.init(context=context)
    result = {"domain_id": domain_id, "rate_hz": rate_hz, "duration_s": duration_s, "rounds": rounds,
              "node_args": list(node_args), "runs": [], "relay": [], "load_before": load_average()}
    nodes = []
    try:
        def start(program_args, name):
            return _start(program_args, name, work, env)

        for k, (label, topics) in enumerate(configurations, start=1):
            ns = f"/topics{k}"
            proc, log = start(["-m", "shoulder_ros.node.stability_node", "--ros-args", "-r", f"__ns:={ns}",
                               "-p", _output_topics_arg(topics), "-p", "diagnostics_period_s:=0.5", *node_args],
                              f"node_{k}")
            nodes.append((label, list(topics), ns, proc, log, f"node_{k}"))
        for round_ in range(rounds):
            for label, topics, ns, proc, log, name in nodes:
                if proc.poll() is not None:
                    raise RuntimeError(f"stability_node ({label}) ended (exit {proc.returncode}):\n"
                                       + _log_tail(work / f"{name}.log"))
                rx = _Receiver(context, f"{ns}/stability_node", {f"{ns}/{t}": TOPICS[t] for t in topics})
                try:
                    if not rx.spin_until(lambda: rx.matched() and rx.diagnostics is not None, 120.0):
                        raise RuntimeError(f"stability_node ({label}) did not come up within 120 s:\n"
                                           + _log_tail(work / f"{name}.log"))
                    run = _live_run(rx, rate_hz, duration_s, env, work, True, seed=1, server_pid=proc.pid,
                                    namespace=ns)
                finally:
                    rx.close()
                run.update(label=label, output_topics=topics, round=round_ + 1,
                           latency_topic=None if rx.latency_topic is None else rx.latency_topic[len(ns) + 1:],
                           received_per_topic={t[len(ns) + 1:]: n for t, n in rx.counts.items()})
                result["runs"].append(run)
    finally:
        for _, _, _, proc, log, _ in nodes:
            _stop(proc)
            log.close()
    try:
        if relay:
            result["relay"] = _relay_runs(context, [rate_hz], duration_s, env, work)
    finally:
        context.try_shutdown()
        _restore_env(saved)
        if own:
            shutil.rmtree(work, ignore_errors=True)
    result["load_after"] = load_average()
    result["costs"] = topic_costs(result["runs"])
    return result


def _cpu_per_processed(run):
    """The server's CPU per sample it processed [s] (its diagnostics), else per sample published."""
    cpu = run.get("server_cpu_per_processed_s")
    return run.get("server_cpu_per_sample_s") if cpu is None else cpu


def topic_costs(runs) -> dict:
    """Per-topic cost from the runs of :func:`bench_topic_costs` [s of node CPU per processed sample].

    ``cpu_median`` and ``cpu_range`` (min, max) of each configuration over the rounds;
    ``per_topic``: for each round, CPU with every topic minus CPU without the topic, the median
    over the rounds (``per_topic_range``: min and max of those differences);
    ``all_minus_none``: the same for every topic against none; ``sum_per_topic`` for comparison.
    """
    by, rounds = {}, {}
    for r in runs:
        cpu = _cpu_per_processed(r)
        if cpu is not None:
            by.setdefault(r["label"], []).append(cpu)
            rounds.setdefault(r.get("round", 1), {})[r["label"]] = cpu
    out = {"cpu_median": {k: float(np.median(v)) for k, v in by.items()},
           "cpu_range": {k: (float(np.min(v)), float(np.max(v))) for k, v in by.items()},
           "per_topic": {}, "per_topic_range": {}}
    labels = [k for k in by if k.startswith("without ")] + (["none"] if "none" in by else [])
    for label in labels:
        diffs = [rr["all"] - rr[label] for rr in rounds.values() if "all" in rr and label in rr]
        if not diffs:
            continue
        key = label[len("without "):] if label.startswith("without ") else None
        if key is None:
            out["all_minus_none"] = float(np.median(diffs))
            out["all_minus_none_range"] = (float(np.min(diffs)), float(np.max(diffs)))
        else:
            out["per_topic"][key] = float(np.median(diffs))
            out["per_topic_range"][key] = (float(np.min(diffs)), float(np.max(diffs)))
    out["sum_per_topic"] = float(sum(out["per_topic"].values()))
    out["fit"] = _fit_topic_costs(runs)
    return out


def _fit_topic_costs(runs) -> dict | None:
    """Least squares over every run: CPU per sample = a base of its round + the sum of the costs of
    its topics. Uses all the configurations at once (also the contact force and flag, and none),
    so each cost rests on more runs than one difference; ``stderr`` from the residuals.
    """
    from shoulder_ros.outputs import TOPICS  # noqa: PLC0415

    topics = list(TOPICS)
    rows = [(r.get("round", 1), set(r["output_topics"]), _cpu_per_processed(r)) for r in runs
            if "output_topics" in r and _cpu_per_processed(r) is not None]
    rounds = sorted({k for k, _, _ in rows})
    X = np.array([[float(k == j) for j in rounds] + [float(t in chosen) for t in topics] for k, chosen, _ in rows])
    y = np.array([cpu for _, _, cpu in rows])
    if X.size == 0 or np.linalg.matrix_rank(X) < X.shape[1] or len(y) <= X.shape[1]:
        return None
    beta = np.linalg.lstsq(X, y, rcond=None)[0]
    resid = y - X @ beta
    s2 = float(resid @ resid) / (len(y) - X.shape[1])
    se = np.sqrt(np.diag(s2 * np.linalg.inv(X.T @ X)))
    n = len(rounds)
    return {"base_per_round": [float(b) for b in beta[:n]], "per_topic": dict(zip(topics, map(float, beta[n:]))),
            "stderr": dict(zip(topics, map(float, se[n:]))), "residual_sd": float(np.sqrt(s2)), "runs": len(y)}


def topic_cost_lines(results: dict) -> list[str]:
    """The report lines of :func:`bench_topic_costs` in ``results["topic_costs"]`` (none without it)."""
    out = []
    pc = results.get("publish_costs")
    if pc:
        out.append(f"[publish costs] each topic's build + encode + publish alone at {pc['rate_hz']:g} Hz, "
                   f"{pc['samples']} samples x {pc['rounds']} rounds, a subscriber in another process "
                   f"(baseline without a topic {pc['baseline_median'] * 1e6:.0f} us per sample):")
        for t, v in pc["per_topic"].items():
            lo, hi = pc["range"][t]
            out.append(f"    {t:34s} {v * 1e6:6.0f} us  ({lo * 1e6:.0f} - {hi * 1e6:.0f})")
        out.append(f"    sum of the seven: {sum(pc['per_topic'].values()) * 1e6:.0f} us")
    tc = results.get("topic_costs")
    if not tc:
        return out
    out += [f"[topic costs] stability_node at {tc['rate_hz']:g} Hz, {tc['duration_s']:g} s per run, {tc['rounds']} "
           f"round(s); a subscriber on every topic published (load {tc['load_before']} -> {tc.get('load_after')})",
           f"  {'output_topics':40s} {'round':>5s} {'CPU/sample':>11s} {'latency median':>15s} {'p99':>10s} "
           f"{'dropped':>8s} {'lost':>5s}  latency on"]

    def row(label, r, round_="", who=None):
        cpu = _cpu_per_processed(r)
        lat = r["latency"]
        node = r.get("node") or {}
        stamped = r.get("latency_topic", CONTACT_TOPIC) is not None
        lat_s = ms(lat["median"]).strip() if stamped else "-"
        p99_s = ms(lat["p99"]).strip() if stamped else "-"
        dropped = r.get("dropped_any_topic", r.get("dropped"))
        return (f"  {label:40s} {round_!s:>5s} {'-' if cpu is None else f'{cpu * 1e3:.3f} ms':>11s} {lat_s:>15s} "
                f"{p99_s:>10s} {'-' if dropped is None else dropped:>8} {node.get('lost_from_stamp_gaps', '-'):>5}  "
                f"{who or r.get('latency_topic') or '-'}")

    for r in sorted(tc["runs"], key=lambda r: (r.get("round", 1), 0)):
        out.append(row(r["label"], r, r.get("round", "")))
    for r in tc["relay"]:
        out.append(row("relay (computes nothing)", r, "", "its WrenchStamped"))
    c = tc.get("costs") or {}
    if c.get("cpu_median"):
        out.append("  median over the rounds (CPU per processed sample, min - max):")
        for label, v in c["cpu_median"].items():
            lo, hi = c["cpu_range"][label]
            out.append(f"    {label:40s} {v * 1e3:.3f} ms  ({lo * 1e3:.3f} - {hi * 1e3:.3f})")
    if c.get("per_topic"):
        out.append("  cost of each topic (per round: CPU with every topic minus without it; median over the rounds, "
                   "min - max):")
        for t, v in c["per_topic"].items():
            lo, hi = c["per_topic_range"][t]
            out.append(f"    {t:34s} {v * 1e6:6.0f} us  ({lo * 1e6:.0f} - {hi * 1e6:.0f})")
        lo, hi = c.get("all_minus_none_range", (float("nan"), float("nan")))
        out.append(f"    sum of the seven: {c['sum_per_topic'] * 1e6:.0f} us; every topic against none: "
                   f"{c.get('all_minus_none', float('nan')) * 1e6:.0f} us ({lo * 1e6:.0f} - {hi * 1e6:.0f})")
    fit = c.get("fit")
    if fit:
        out.append(f"  cost of each topic, least squares over all {fit['runs']} runs (a base per round + the costs of "
                   f"the topics published; residual sd {fit['residual_sd'] * 1e6:.0f} us):")
        for t, v in fit["per_topic"].items():
            out.append(f"    {t:34s} {v * 1e6:6.0f} us  +- {fit['stderr'][t] * 1e6:.0f}")
        out.append("    base (no per-sample topic) per round: "
                   + ", ".join(f"{b * 1e3:.3f} ms" for b in fit["base_per_round"]))
    lossy = [r for r in tc["runs"] if (r.get("node") or {}).get("lost_from_stamp_gaps") not in (None, "0")]
    if lossy:
        out.append(f"  {len(lossy)} of {len(tc['runs'])} runs lost samples (the node fell behind by more than its "
                   "queue): their CPU per processed sample includes the receipt of the samples lost")
    return out


def bench_publish_costs(rate_hz: float = 1000.0, samples: int = 2000, rounds: int = 5,
                        domain_id: int | None = None) -> dict:
    """Each topic's build, encode and publish alone, as the node does them, paced at ``rate_hz``.

    A child process computes ``samples`` outputs of the default model once, then, ``rounds``
    times and the topics in turn, builds, encodes (the node's CDR writer) and publishes each
    sample's message of one topic (``outputs.sample_messages`` with that topic; none for the
    baseline) on a publisher of the node's QoS, measuring its own CPU time (every thread, DDS
    included). This process subscribes to every topic (raw), so each publish reaches a
    subscriber in another process. ``per_topic``: CPU per sample with the topic minus the
    baseline, median over the rounds (``range``: min and max). No solve is timed, so the
    machine's load disturbs these figures less than the node's own.
    """
    import rclpy  # noqa: PLC0415
    from rclpy.context import Context  # noqa: PLC0415

    from shoulder_ros.outputs import TOPICS  # noqa: PLC0415

    if domain_id is None:
        domain_id = 102 + os.getpid() % 100
    env = _child_env(domain_id)
    work = Path(tempfile.mkdtemp(prefix="shoulder_bench_publish_"))
    saved = _use_domain(domain_id)
    context = Context()
    rclpy.init(context=context)
    ns = "/publish_costs"
    try:
        rx = _Receiver(context, f"{ns}/none", {f"{ns}/{t}": ty for t, ty in TOPICS.items()})
        out = work / "costs.json"
        with open(work / "child.log", "w") as log:
            child = subprocess.Popen([sys.executable, PROGRAM, "publish-costs", "--rate-hz", repr(float(rate_hz)),
                                      "--samples", str(samples), "--rounds", str(rounds), "--namespace", ns,
                                      "--out", str(out)], env=env, stdout=log, stderr=subprocess.STDOUT)
            try:
                rx.spin_until(lambda: child.poll() is not None, 600.0 + 2 * rounds * 8 * samples / rate_hz)
            finally:
                _stop(child)
                rx.close()
        if child.returncode != 0 or not out.exists():
            raise RuntimeError(f"the publish-cost process failed (exit {child.returncode}):\n"
                               + _log_tail(work / "child.log"))
        result = json.loads(out.read_text())
    finally:
        context.try_shutdown()
        _restore_env(saved)
        shutil.rmtree(work, ignore_errors=True)
    base = result["cpu_per_sample"]["none"]
    per, rng = {}, {}
    for t in TOPICS:
        d = [a - b for a, b in zip(result["cpu_per_sample"][t], base)]
        per[t], rng[t] = float(np.median(d)), (float(np.min(d)), float(np.max(d)))
    result.update(per_topic=per, range=rng, baseline_median=float(np.median(base)), rate_hz=rate_hz,
                  received=dict(rx.counts))
    return result


def _publish_costs(argv) -> int:
    """Child process of :func:`bench_publish_costs`."""
    import rclpy  # noqa: PLC0415
    from rclpy.event_handler import PublisherEventCallbacks  # noqa: PLC0415

    from shoulder_ros import outputs  # noqa: PLC0415
    from shoulder_ros.model import ShoulderModel  # noqa: PLC0415
    from shoulder_ros.model.stream import StabilityStream, StreamOutput  # noqa: PLC0415
    from shoulder_ros.node.messages import message_class  # noqa: PLC0415
    from shoulder_ros.node.stability_node import OUTPUT_QOS, StabilityNode  # noqa: PLC0415

    p = argparse.ArgumentParser(prog="publish-costs")
    p.add_argument("--rate-hz", type=float, required=True)
    p.add_argument("--samples", type=int, required=True)
    p.add_argument("--rounds", type=int, required=True)
    p.add_argument("--namespace", required=True)
    p.add_argument("--out", required=True)
    a = p.parse_args(argv)
    model = ShoulderModel.from_config()
    stream = StabilityStream(model)
    _, q = varied_motion(a.samples, a.rate_hz, seed=1)
    period_ns = round(1e9 / a.rate_hz)
    outs = [o for k, row in enumerate(q.tolist()) if isinstance(
        o := stream.process(1_700_000_000_000_000_000 + k * period_ns, list(DEFAULT_JOINT_NAMES), row, []),
        StreamOutput)]
    mode = model.settings.load_sharing_mode
    rclpy.init()
    node = rclpy.create_node("bench_publish_costs", namespace=a.namespace)
    pubs = {t: node.create_publisher(message_class(ty), t, OUTPUT_QOS,
                                     event_callbacks=PublisherEventCallbacks(use_default_callbacks=False))
            for t, ty in outputs.TOPICS.items()}
    enc = {ty: StabilityNode._encoder(ty) for ty in set(outputs.TOPICS.values())}
    deadline = time.monotonic() + 60.0
    while not all(pub.get_subscription_count() >= 1 for pub in pubs.values()):
        if time.monotonic() > deadline:
            print("no subscriber on every topic within 60 s", file=sys.stderr)
            return 1
        time.sleep(0.01)
    time.sleep(0.5)
    cpu = {"none": [], **{t: [] for t in outputs.TOPICS}}
    period = 1.0 / a.rate_hz
    for _ in range(a.rounds):
        for label in cpu:
            topics = () if label == "none" else (label,)
            start = time.monotonic()
            c0 = time.process_time()
            for k, o in enumerate(outs):
                wait = start + k * period - time.monotonic()
                if wait > 0:
                    time.sleep(wait)
                msgs = [(pubs[t], enc[ty](f))
                        for t, ty, f in outputs.sample_messages(o, "glenoid", mode, model, topics)]
                for pub, m in msgs:
                    pub.publish(m)
            cpu[label].append((time.process_time() - c0) / len(outs))
            time.sleep(0.2)  # the subscriber catches up before the next topic
    Path(a.out).write_text(json.dumps({"samples": len(outs), "rounds": a.rounds, "cpu_per_sample": cpu}))
    time.sleep(0.5)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


def _live_publisher(argv) -> int:
    """Child process: publish ``--samples`` JointState samples at ``--rate-hz`` (see :func:`bench_live`)."""
    import argparse  # noqa: PLC0415

    import rclpy  # noqa: PLC0415
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy  # noqa: PLC0415
    from sensor_msgs.msg import JointState  # noqa: PLC0415

    p = argparse.ArgumentParser(prog="live-publisher")
    p.add_argument("--rate-hz", type=float, required=True)
    p.add_argument("--samples", type=int, required=True)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--out", required=True)
    p.add_argument("--namespace", default="/", help="namespace of the node and its joint_states topic")
    a = p.parse_args(argv)
    rclpy.init()
    node = rclpy.create_node("bench_publisher", namespace=a.namespace)
    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.VOLATILE)
    pub = node.create_publisher(JointState, "joint_states", qos)
    deadline = time.monotonic() + 60.0
    while pub.get_subscription_count() < 1:
        if time.monotonic() > deadline:
            print("no subscriber on joint_states within 60 s", file=sys.stderr)
            return 1
        time.sleep(0.01)
    time.sleep(0.5)  # both ends of the connection in place
    n = a.samples
    _, q = varied_motion(n, a.rate_hz, seed=a.seed)
    rows = q.tolist()
    msg = JointState()
    msg.name = list(DEFAULT_JOINT_NAMES)
    period = 1.0 / a.rate_hz
    period_ns = 1e9 / a.rate_hz
    publish_ns = np.empty(n, dtype=np.int64)
    late = np.empty(n)
    start_mono = time.monotonic() + 0.05
    stamp0 = time.time_ns() + 50_000_000
    for k in range(n):
        due = start_mono + k * period
        wait = due - time.monotonic()
        if wait > 0:
            time.sleep(wait)
        stamp = stamp0 + round(k * period_ns)
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp, 1_000_000_000)
        msg.position = rows[k]
        late[k] = time.monotonic() - due
        publish_ns[k] = time.time_ns()
        pub.publish(msg)
    elapsed = time.monotonic() - start_mono
    out = Path(a.out)
    np.save(out.with_suffix(".npy"), publish_ns)
    np.save(out.with_name(out.stem + "_late.npy"), late)
    out.write_text(json.dumps({"published": n, "stamp0_ns": stamp0, "period_ns": period_ns,
                               "publish_times": out.with_suffix(".npy").name,
                               "lateness": out.with_name(out.stem + "_late.npy").name, "late": percentiles(late),
                               "achieved_rate_hz": (n - 1) / elapsed if n > 1 and elapsed > 0 else float("nan")}))
    time.sleep(0.5)  # let the last samples leave
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


def _live_relay(argv) -> int:
    """Child process: a node that answers each JointState with a WrenchStamped of its stamp, nothing else.

    The same subscription (best effort, deep queue, queued samples taken in one callback) and
    publisher QoS as stability_node: the floor of rclpy and DDS for one hop there and back.
    """
    import rclpy  # noqa: PLC0415
    from geometry_msgs.msg import WrenchStamped  # noqa: PLC0415
    from rclpy.executors import ExternalShutdownException  # noqa: PLC0415
    from sensor_msgs.msg import JointState  # noqa: PLC0415

    from shoulder_ros.node.stability_node import DRAIN_BATCH, OUTPUT_QOS, joint_states_qos  # noqa: PLC0415

    rclpy.init(args=argv)
    node = rclpy.create_node("bench_relay")
    pub = node.create_publisher(WrenchStamped, CONTACT_TOPIC, OUTPUT_QOS)
    out = WrenchStamped()
    out.header.frame_id = "glenoid"

    def answer(msg):
        out.header.stamp = msg.header.stamp
        pub.publish(out)

    def on_joint_state(msg):
        answer(msg)
        for _ in range(DRAIN_BATCH - 1):
            with sub.handle:
                taken = sub.handle.take_message(sub.msg_type, sub.raw)
            if taken is None:
                break
            answer(taken[0])

    sub = node.create_subscription(JointState, "joint_states", on_joint_state, joint_states_qos(2000))
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def report_lines(results: dict) -> list[str]:
    """The report lines of this part's figures in ``results`` (none when it has none)."""
    out = []
    live = results.get("live")
    if live:
        out.append(f"[live] stability_node over DDS, {live['duration_s']:g} s per rate (load {live['load_before']})")
        j = live.get("scheduler_jitter")
        if j:
            out.append(f"  scheduling floor of this machine: a 1 ms sleep wakes late by median {ms(j['median'])}, "
                       f"p99 {ms(j['p99'])}, p99.9 {ms(j['p99_9'])}, max {ms(j['max'])} "
                       f"({j['over_5ms_per_s']:.1f} stalls over 5 ms per second)")

        def run_line(r, who):
            lat, node, und = r["latency"], r.get("node") or {}, r.get("latency_undisturbed")
            extra = ""
            if und and und["n"]:
                extra += (f"; undisturbed ({und['n']} samples) median {ms(und['median'])}  p99 {ms(und['p99'])}; "
                          f"publisher late p99 {ms(r['publisher_late']['p99'])}  max {ms(r['publisher_late']['max'])}")
            if node:
                extra += (f"; node received {node.get('received')}, processed {node.get('processed')}, lost "
                         f"{node.get('lost_from_stamp_gaps')}, rejected {node.get('rejected')}, compute p50 "
                         f"{node.get('compute_time_p50_ms')} ms")
            cpu = r.get("server_cpu_per_sample_s")
            if r.get("server_threads_cpu_per_sample_s"):
                extra += "; by thread " + ", ".join(f"{k} {v * 1e3:.2f} ms"
                                                    for k, v in r["server_threads_cpu_per_sample_s"].items())
            return (f"  {who} {r['rate_hz']:6.0f} Hz: latency median {ms(lat['median'])}  p99 {ms(lat['p99'])}  "
                    f"max {ms(lat['max'])}; published {r['published']}, dropped {r['dropped']}"
                    f"{'' if r['kept_up'] else ' (not kept up)'}"
                    + ("" if cpu is None else f"; {who.strip()} CPU {cpu * 1e3:.2f} ms per sample "
                                              f"({cpu * r['rate_hz']:.0%} of a core)") + extra)

        for r in live["runs"] + live["search"]:
            out.append(run_line(r, "node "))
        out.append(f"  highest rate kept up with: {live['highest_rate_kept_up_hz']} Hz (first not kept up: "
                   f"{live['first_rate_not_kept_up_hz']} Hz; kept up = nothing dropped and median latency <= "
                   f"{KEPT_UP_MEDIAN_S * 1e3:g} ms)")
        for r in live["relay"]:
            out.append(run_line(r, "relay"))
    return out


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] == ["live-publisher"]:
        return _live_publisher(argv[1:])
    if argv[:1] == ["live-relay"]:
        return _live_relay(argv[1:])
    if argv[:1] == ["publish-costs"]:
        return _publish_costs(argv[1:])
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rates", type=float, nargs="+", default=list(LIVE_RATES), metavar="HZ")
    p.add_argument("--duration", type=float, default=SIZES["full"]["live_duration_s"], metavar="S",
                   help="seconds per rate")
    p.add_argument("--search", type=float, nargs="*", default=list(LIVE_SEARCH), metavar="HZ",
                   help="higher rates to try, in order, until one is not kept up with")
    p.add_argument("--no-search", action="store_true")
    p.add_argument("--no-relay", action="store_true", help="skip the relay (the floor of rclpy and DDS)")
    p.add_argument("--node-arg", action="append", default=[], metavar="WORD",
                   help="a --ros-args word for the node (repeat), e.g. --node-arg -p --node-arg marker_rate_hz:=0.0")
    p.add_argument("--json", type=Path, default=None, help="also write the figures as JSON")
    p.add_argument("--topic-costs", action="store_true",
                   help="instead: what each output topic costs (output_topics: all, contact force and flag, each "
                        "switched off in turn, none; then the relay) at --cost-rate")
    p.add_argument("--publish-costs", action="store_true",
                   help="only each topic's build, encode and publish, paced at --cost-rate, with a subscriber in "
                        "this process (part of --topic-costs)")
    p.add_argument("--cost-rate", type=float, default=1000.0, metavar="HZ", help="rate of --topic-costs (1000)")
    p.add_argument("--rounds", type=int, default=3, metavar="N",
                   help="--topic-costs: times each configuration runs, in turn (default 3)")
    a = p.parse_args(argv)
    if a.duration <= 0 or any(r <= 0 for r in a.rates + a.search) or a.cost_rate <= 0:
        p.error("rates and --duration must be positive")
    if a.rounds < 1:
        p.error("--rounds must be at least 1")
    if a.topic_costs:
        res = {"machine": machine(),
               "topic_costs": bench_topic_costs(a.cost_rate, a.duration, rounds=a.rounds, relay=not a.no_relay,
                                                node_args=a.node_arg),
               "publish_costs": bench_publish_costs(a.cost_rate)}
        return finish(res, a.json, (topic_cost_lines,))
    if a.publish_costs:
        res = {"machine": machine(), "publish_costs": bench_publish_costs(a.cost_rate)}
        return finish(res, a.json, (topic_cost_lines,))
    res = {"machine": machine(),
           "live": bench_live(a.rates, a.duration, search=() if a.no_search else a.search, relay=not a.no_relay,
                              node_args=a.node_arg)}
    return finish(res, a.json, (report_lines,))


if __name__ == "__main__":
    sys.exit(main())
