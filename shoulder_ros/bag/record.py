"""``bag record``: record live topics into a ROS 2 bag with rosbags (no rosbag2 needed).

Raw subscriptions (the CDR bytes as they arrive, never deserialised) of the requested topics,
each written with its receive time (the recorder's clock) into a rosbags writer. Topics are
picked up as they appear in the graph (checked a few times per second), with the type the
graph reports and the message definition from the type store (standard types, shoulder_msgs,
or any installed ``.msg`` file); the subscription's QoS adapts to the publishers (best effort
only if every publisher is, transient local only if every publisher is), and the publishers'
QoS is stored in the bag so that a later replay offers the same.

Recording stops cleanly, closing a valid bag, on Ctrl-C, SIGTERM (the command line turns it into
Ctrl-C), after ``duration_s`` or after ``max_messages``. A recorder killed outright (SIGKILL, a
crash, power loss) cannot close the bag: with mcap storage the messages are written in chunks
handed to the operating system every ``flush_interval_s`` (0.25 s), so the bag tools read such
a recording up to its last complete chunk (see :mod:`shoulder_ros.bag.recover`); at most the
last interval is lost.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from ..interrupts import SignalStop
from ..model.validation import quote
from .errors import OutputError
from .process import _topic
from .writer import STORAGES, VERSIONS, BagWriter

__all__ = ["RecordOptions", "RecordSummary", "record", "MAX_FLUSH_INTERVAL_S"]

#: longest time a received message may wait in memory before its chunk is written out [s]
MAX_FLUSH_INTERVAL_S = 0.5


@dataclass(frozen=True)
class RecordOptions:
    topics: tuple = ()
    all_topics: bool = False
    exclude: tuple = ()
    storage: str = "mcap"
    version: int = 8
    duration_s: float | None = None
    max_messages: int | None = None
    discovery_period_s: float = 0.25
    depth: int = 1000
    node_name: str = "shoulder_bag_recorder"
    flush_interval_s: float = 0.25

    def validated(self) -> "RecordOptions":
        out = {"topics": tuple(dict.fromkeys(_topic(t, "topic (--topics)") for t in self.topics)),
               "exclude": tuple(_topic(t, "topic (--exclude)") for t in self.exclude)}
        if not out["topics"] and not self.all_topics:
            raise ValueError("name the topics to record (--topics) or ask for all of them (--all)")
        if self.storage not in STORAGES:
            raise ValueError(f"storage (--storage) must be one of {', '.join(STORAGES)}, got {quote(self.storage)}")
        if self.version not in VERSIONS:
            raise ValueError(f"bag version (--bag-version) must be 8 or 9, got {quote(self.version)}")
        if self.duration_s is not None and not (isinstance(self.duration_s, (int, float)) and
                                                math.isfinite(self.duration_s) and self.duration_s > 0):
            raise ValueError(f"duration (--duration) must be a positive number of seconds, got {quote(self.duration_s)}")
        if self.max_messages is not None and not (isinstance(self.max_messages, int) and self.max_messages >= 1):
            raise ValueError(f"max messages (--max-messages) must be a positive integer, got {quote(self.max_messages)}")
        if not (isinstance(self.discovery_period_s, (int, float)) and 0 < self.discovery_period_s <= 60):
            raise ValueError(f"discovery period must be in (0, 60] s, got {quote(self.discovery_period_s)}")
        if isinstance(self.flush_interval_s, bool) or not (isinstance(self.flush_interval_s, (int, float)) and
                                                           0.01 <= self.flush_interval_s <= MAX_FLUSH_INTERVAL_S):
            raise ValueError(f"flush interval (--flush-interval) must be in [0.01, {MAX_FLUSH_INTERVAL_S:g}] s, "
                             f"got {quote(self.flush_interval_s)}")
        if not (isinstance(self.depth, int) and 1 <= self.depth <= 100000):
            raise ValueError(f"queue depth (--depth) must be an integer in [1, 100000], got {quote(self.depth)}")
        return dataclasses.replace(self, **out)


@dataclass
class RecordSummary:
    bag: str
    recorded: dict = field(default_factory=dict)  # topic -> messages
    types: dict = field(default_factory=dict)  # topic -> type
    never_seen: list = field(default_factory=list)  # requested topics that never appeared
    warnings: list = field(default_factory=list)
    elapsed_s: float = 0.0

    def lines(self) -> list[str]:
        total = sum(self.recorded.values())
        out = [f"recorded {total} messages on {len(self.recorded)} topics into {self.bag} in {self.elapsed_s:.2f} s"]
        out += [f"  {t}: {n} ({self.types[t]})" for t, n in sorted(self.recorded.items())]
        out += [f"  never published: {t}" for t in self.never_seen]
        return out


def _rosbags_qos(profile):
    """rosbags Qos of an rclpy QoSProfile (as offered by a publisher)."""
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

    def t(duration):
        ns = int(duration.nanoseconds)
        if ns >= 2**63 - 1 or ns < 0:  # "infinite"
            return QosTime(0x7FFFFFFF, 0xFFFFFFFF)
        return QosTime(*divmod(ns, 1_000_000_000))

    def enum(cls, value, default):
        try:
            return cls(int(value))
        except ValueError:
            return default

    return Qos(enum(QosHistory, profile.history, QosHistory.UNKNOWN), int(profile.depth),
               enum(QosReliability, profile.reliability, QosReliability.UNKNOWN),
               enum(QosDurability, profile.durability, QosDurability.UNKNOWN),
               t(profile.deadline), t(profile.lifespan),
               enum(QosLiveliness, profile.liveliness, QosLiveliness.UNKNOWN),
               t(profile.liveliness_lease_duration), bool(profile.avoid_ros_namespace_conventions))


def record(out, options: RecordOptions, *, should_stop=None, log=None, context=None) -> RecordSummary:
    """Record into a new bag ``out`` until stopped; returns what was recorded.

    ``log(text)`` receives progress lines (default: stderr). ``context``: an initialised rclpy
    Context to use (default: a private one). The bag is closed (valid) however recording ends.
    """
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    from ..codec import ensure_type, typestore

    opts = options.validated()
    out = Path(out)
    say = log or (lambda s: print(s, file=sys.stderr, flush=True))
    if out.exists() or out.is_symlink():
        raise OutputError(f"output {out} exists already")
    if not out.parent.is_dir():
        raise OutputError(f"cannot write {out}: folder {out.parent} does not exist")
    store = typestore()
    summary = RecordSummary(bag=str(out))
    own_context = context is None
    ctx = Context() if own_context else context
    node = executor = None
    writer = BagWriter(out, storage=opts.storage, version=opts.version, store=store,
                       flush_interval_s=opts.flush_interval_s)
    started = time.monotonic()
    opened = False
    signals = SignalStop(interrupt=False)
    try:
        if own_context:
            rclpy.init(context=ctx)
        node = rclpy.create_node(opts.node_name, context=ctx)
        executor = SingleThreadedExecutor(context=ctx)
        executor.add_node(node)
        writer.open()
        opened = True
        subscribed = {}
        refused = set()
        total = [0]
        stop = [False]  # end of recording reached (max_messages; a signal is `signals`)
        full = [False]  # max_messages reached: nothing more is written
        own_name = node.get_fully_qualified_name()

        def callback_for(topic):
            def callback(raw):
                if full[0]:
                    return
                writer.write(topic, node.get_clock().now().nanoseconds, raw)
                summary.recorded[topic] += 1
                total[0] += 1
                if opts.max_messages is not None and total[0] >= opts.max_messages:
                    full[0] = stop[0] = True
            return callback

        def discover():
            for topic, types in node.get_topic_names_and_types():
                if topic in subscribed or topic in refused or topic in opts.exclude:
                    continue
                if not opts.all_topics and topic not in opts.topics:
                    continue
                pubs = [p for p in node.get_publishers_info_by_topic(topic)
                        if f"{p.node_namespace.rstrip('/')}/{p.node_name}" != own_name]
                if not pubs:
                    continue  # only subscribers so far: wait for a publisher to learn its QoS
                typ = types[0]
                if len(types) > 1:
                    summary.warnings.append(f"{topic} has several types {types}; recording {typ}")
                    say(f"warning: {topic} has several types {', '.join(types)}; recording {typ}")
                if not ensure_type(typ, store):
                    msg = (f"no message definition found for {typ}: {topic} is recorded without one "
                           "(readers need the type installed)")
                    summary.warnings.append(msg)
                    say("warning: " + msg)
                offered = [_rosbags_qos(p.qos_profile) for p in pubs]
                best_effort = all(p.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT for p in pubs)
                latched = all(p.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in pubs)
                reliability = ReliabilityPolicy.BEST_EFFORT if best_effort else ReliabilityPolicy.RELIABLE
                qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=opts.depth, reliability=reliability,
                                 durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)
                cls = _message_class_or_none(typ)
                if cls is None:  # rclpy needs the type support even for raw subscriptions
                    refused.add(topic)
                    msg = f"{topic}: type {typ} cannot be imported here, not recorded"
                    summary.warnings.append(msg)
                    say("warning: " + msg)
                    continue
                writer.add_topic(topic, typ, qos=offered)
                summary.recorded[topic] = 0
                summary.types[topic] = typ
                subscribed[topic] = node.create_subscription(cls, topic, callback_for(topic), qos, raw=True)
                say(f"subscribed to {topic} ({typ})")

        # Ctrl-C and SIGTERM end the loop between messages, never in the middle of a write
        signals.install()
        say(f"recording to {out}: " + ("all topics" if opts.all_topics else ", ".join(opts.topics)))
        next_discovery = 0.0
        end = None if opts.duration_s is None else started + opts.duration_s
        while not stop[0] and not signals() and ctx.ok():
            now = time.monotonic()
            if should_stop is not None and should_stop():
                break
            if end is not None and now >= end:
                break
            if now >= next_discovery:
                discover()
                next_discovery = now + opts.discovery_period_s
            executor.spin_once(timeout_sec=0.05)
            writer.flush_if_due()  # also while no message arrives
        # messages already received by DDS when the stop came are still written
        drain_end = time.monotonic() + 0.2
        while time.monotonic() < drain_end and ctx.ok() and not full[0]:
            executor.spin_once(timeout_sec=0.02)
    except KeyboardInterrupt:
        pass
    finally:
        signals.restore()
        summary.elapsed_s = time.monotonic() - started
        if node is not None:
            if executor is not None:
                executor.remove_node(node)
                executor.shutdown()
            node.destroy_node()
        if own_context:
            ctx.try_shutdown()
        if opened:
            writer.close()  # a valid bag with everything received so far
    summary.never_seen = [t for t in opts.topics if t not in summary.recorded]
    return summary


def _message_class_or_none(typename):
    from .play import _message_class

    try:
        return _message_class(typename)
    except (ImportError, ValueError):
        return None
