"""``bag process``: run recorded JointState samples through the live node's pipeline into a new bag.

Every message of the input bag is read in log-time order (the order a node listening to a
replay would receive them). JointState samples of the joint topic go to
:meth:`StabilityStream.process <shoulder_ros.model.stream.StabilityStream.process>` with their
``header.stamp`` (a zero stamp falls back to the log time, as the node falls back to the receive
time); hand loads (``std_msgs/Float64``) go to ``add_hand_load`` at their log time and interaction
wrenches (``geometry_msgs/WrenchStamped``) to ``add_wrench`` at their header stamp, exactly as the
node feeds them. So the outputs are those the node would have published for the same messages.

The output bag holds every input message unchanged (same topic, type, definition, QoS and log
time; an input topic that has an output's name, e.g. the ``/stability`` of a session recorded
with the node running, is kept under ``/recorded/...``), plus, at the log time of the sample
that produced them: every per-sample topic of :func:`shoulder_ros.outputs.sample_messages`, the
markers (rate limited on the sample stamps, 30 Hz by default) and ``/diagnostics`` once per
second of bag time (and once more after the last message, with the final counts).

Nothing is lost silently: every message of the joint topic is processed or counted as rejected
with its reason (those of :data:`~shoulder_ros.model.stream.REJECT_REASONS`, plus ``undecodable``
for bytes that are not a JointState), and likewise for the auxiliary topics. The output bag and
CSV are written to a temporary folder next to the output and moved into place only when
complete (:class:`~shoulder_ros.bag.writer.AtomicOutput`).

By default (``batch=True``; ``--per-sample`` turns it off) the samples are solved in chunks
through the model's batch path (:class:`~shoulder_ros.model.chunked.ChunkedStream`: what depends on the order of the
messages stays per sample and is the stream's) and each chunk's messages are written as CDR
bytes at once (:class:`~shoulder_ros.bag.columns.ChunkEncoder`); the writes wait, in message
order, until their chunk is solved, and a chunk is solved before every diagnostics tick. The
outputs then equal the per-sample path's to rounding (docs/bags.md).

No physics here: this module only converts bag messages to the stream's plain arguments and
the stream's outputs to bag messages.
"""

from __future__ import annotations

import collections
import contextlib
import dataclasses
import functools
import os
import re
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..model.validation import quote
from .errors import BagError, OutputError
from .pipeline import PipelineLost, SolverProcess, usable_cpus
from .reader import connections_of, find_bags, is_bag, open_bag, read_messages
from .writer import STORAGES, VERSIONS, AtomicOutput, BagWriter, describe_os_error, reliable_qos

__all__ = ["ProcessOptions", "ProcessSummary", "Job", "process_bag", "plan_jobs", "process_jobs",
           "JOINT_STATE_TYPE", "HAND_LOAD_TYPE", "WRENCH_TYPE", "RECORDED_PREFIX", "BAG_REJECT_REASONS"]

JOINT_STATE_TYPE = "sensor_msgs/msg/JointState"
HAND_LOAD_TYPE = "std_msgs/msg/Float64"
WRENCH_TYPE = "geometry_msgs/msg/WrenchStamped"
#: prefix of input topics that carry the name of an output topic
RECORDED_PREFIX = "/recorded"
#: JointState messages from which ``pipeline`` None (auto) solves in a second process (it starts
#: in about 1-2 s, a new interpreter that builds the model; this process solves the chunks until
#: then; with fewer samples the gain is small: docs/performance.md)
PIPELINE_MIN_SAMPLES = 50_000
#: rejection reasons added by the bag reader to those of the stream
BAG_REJECT_REASONS = ("undecodable", "output_error")

_TOPIC_RE = re.compile(r"^/?[A-Za-z_~{][A-Za-z0-9_/{}~]*$")


def _topic(name: str, label: str) -> str:
    if not isinstance(name, str) or not name or not _TOPIC_RE.match(name) or "//" in name or name.endswith("/"):
        raise ValueError(f"{label} must be a ROS topic name such as /joint_states, got {quote(name)}")
    return name if name.startswith("/") else "/" + name


def _namespace(ns: str) -> str:
    if ns in ("", "/"):
        return ""
    return _topic(ns, "namespace").rstrip("/")


@dataclass(frozen=True)
class ProcessOptions:
    """Settings of ``bag process`` (validated by :meth:`validated`; every error names the option).

    ``parameters`` are values of the live node's parameters (names of
    :data:`shoulder_ros.runtime.PARAMS`, e.g. read from its parameters file with
    :func:`~shoulder_ros.runtime.node_parameters_from_file`), validated by
    :func:`~shoulder_ros.runtime.check_parameters` exactly as the node validates the values it is
    started with (same types, ranges and messages): ``model_config`` or ``preset`` and the model
    settings (``body_mass_kg``, ``threshold_deg``, ...), ``joint_names``, ``elbow_joint_name``,
    ``load_timeout_s``, ``wrench_frame_id``, ``wrench_point``, ``wrench_sensor_frame`` with
    ``wrench_sensor_translation`` and ``wrench_sensor_rotation``, ``frame_id``, ``output_topics`` (the
    per-sample topics written; the CSV keeps every column), ``marker_rate_hz`` (0: no markers),
    ``diagnostics_period_s`` and ``stale_timeout_s``. Absent ones take the node's defaults, so
    the model and the stream are built exactly as the node builds them.

    Topics are absolute names in the bag. ``namespace`` prefixes the output topics (the node's
    namespace, if it ran in one).
    """

    joint_topic: str = "/joint_states"
    hand_load_topic: str = "/hand_load"
    wrench_topic: str = "/interaction_wrench"
    parameters: dict = field(default_factory=dict)
    namespace: str = ""
    node_name: str = "stability_node"  # names the diagnostics status, as the node does
    storage: str = "mcap"
    version: int = 8
    overwrite: bool = False
    copy_inputs: bool = True
    skip_corrupt: bool = False  # read an mcap chunk by chunk and skip damaged chunks (counted in the summary)
    #: solve the samples in chunks through the model's batch path
    #: (:class:`~shoulder_ros.model.chunked.ChunkedStream`, the default): the node's outputs to
    #: rounding (1e-9 of each field's scale), several times faster. False (``--per-sample``): one
    #: by one through the stream, bit for bit the node's.
    batch: bool = True
    chunk_samples: int = 1024  # samples per chunk of the batch path
    #: solve the chunks in a second process while this one reads and writes
    #: (:mod:`~shoulder_ros.bag.pipeline`; outputs identical): True, False (the default in
    #: Python), or None (``auto``, the command line's default: when two CPUs are free to this
    #: process, the bag holds at least :data:`PIPELINE_MIN_SAMPLES` JointState messages and the
    #: model is built from the parameters, not given). The second process is started with
    #: multiprocessing's ``spawn``: a script that turns it on keeps its work under
    #: ``if __name__ == "__main__":``, as for any multiprocessing use
    pipeline: bool | None = False

    def validated(self) -> "ProcessOptions":
        from ..model.validation import ConfigError
        from ..runtime import check_parameters

        out = {}
        out["joint_topic"] = _topic(self.joint_topic, "joint topic (--topic)")
        out["hand_load_topic"] = _topic(self.hand_load_topic, "hand-load topic (--hand-load-topic)")
        out["wrench_topic"] = _topic(self.wrench_topic, "wrench topic (--wrench-topic)")
        if len({out["joint_topic"], out["hand_load_topic"], out["wrench_topic"]}) != 3:
            raise ValueError("the joint, hand-load and wrench topics must be three different topics, got "
                             f"{out['joint_topic']}, {out['hand_load_topic']}, {out['wrench_topic']}")
        out["namespace"] = _namespace(self.namespace)
        if not isinstance(self.parameters, dict):
            raise ValueError(f"parameters must be a dict of node parameter name to value, got {quote(self.parameters)}")
        params = check_parameters(dict(self.parameters))  # the node's own validation and messages
        config = params.get("model_config") or None
        if config is not None and not Path(config).is_file():
            raise ConfigError(f"model_config (--config) {config} does not exist")
        out["parameters"] = params
        if not isinstance(self.node_name, str) or not re.match(r"^[A-Za-z_][A-Za-z0-9_]*$", self.node_name):
            raise ValueError(f"node name must be a valid ROS node name, got {quote(self.node_name)}")
        if self.storage not in STORAGES:
            raise ValueError(f"storage (--storage) must be one of {', '.join(STORAGES)}, got {quote(self.storage)}")
        if not isinstance(self.batch, bool):
            raise ValueError(f"batch must be true or false, got {quote(self.batch)}")
        if self.pipeline not in (None, True, False):
            raise ValueError(f"pipeline (--pipeline) must be true, false or None (auto), got {quote(self.pipeline)}")
        if isinstance(self.chunk_samples, bool) or not isinstance(self.chunk_samples, int) or not (
                1 <= self.chunk_samples <= 100_000):
            raise ValueError(f"chunk_samples (--chunk) must be a whole number of samples in [1, 100000], "
                             f"got {quote(self.chunk_samples)}")
        if self.version not in VERSIONS:
            raise ValueError(f"bag version (--bag-version) must be 8 or 9, got {quote(self.version)}")
        return dataclasses.replace(self, **out)

    def parameter(self, name: str):
        """The value of a node parameter: given, else the node's default."""
        from ..runtime import PARAMS_BY_NAME

        if name in self.parameters:
            return self.parameters[name]
        return PARAMS_BY_NAME[name].default

    def output_topic(self, relative: str) -> str:
        """Absolute bag topic of a node output (relative names get the namespace)."""
        if relative.startswith("/"):
            return relative
        return f"{self.namespace}/{relative}"

    @property
    def diagnostics_name(self) -> str:
        """The node's diagnostics status name: ``<fully qualified node name>: glenohumeral stability``."""
        return f"{self.namespace}/{self.node_name}: glenohumeral stability"


@dataclass
class StreamCounts:
    """Messages of one input topic: read = accepted + sum(rejected)."""

    topic: str
    read: int = 0
    accepted: int = 0
    rejected: dict = field(default_factory=dict)

    @property
    def rejected_total(self) -> int:
        return sum(self.rejected.values())

    @property
    def rejected_share(self) -> float:
        """Fraction of the messages read that were rejected (0 when none was read)."""
        return self.rejected_total / self.read if self.read else 0.0

    def line(self, accepted_word: str) -> str:
        rej = ", ".join(f"{k} {v}" for k, v in self.rejected.items() if v)
        share = f" ({self.rejected_share * 100:.1f} %)" if self.rejected_total else ""
        return (f"{self.topic}: {self.read} read = {self.accepted} {accepted_word} + {self.rejected_total} rejected"
                + share + (f": {rej}" if rej else ""))


@dataclass
class ProcessSummary:
    """What one ``bag process`` run read, processed, rejected and wrote."""

    input: str
    output: str
    csv: str | None
    storage: str
    version: int
    messages_read: int = 0
    topics_read: dict = field(default_factory=dict)
    joint: StreamCounts | None = None
    hand_load: StreamCounts | None = None
    wrench: StreamCounts | None = None
    written: dict = field(default_factory=dict)
    renamed: dict = field(default_factory=dict)
    csv_rows: int = 0
    csv_skipped: str | None = None  # the table asked for, not written (no processed sample)
    lost_from_stamp_gaps: int = 0  # samples that never reached the recording (stamp gaps)
    pauses: int = 0  # stamp gaps longer than session_gap_s: pauses between sessions, not loss
    zero_stamps: int = 0
    estimator_restarts: int = 0
    bounded_solves: int = 0
    infeasible_solves: int = 0
    failed_solves: int = 0
    unstable_samples: int = 0
    bag_duration_s: float = 0.0
    elapsed_s: float = 0.0
    recovered: str | None = None  # what was read of an unfinished or damaged input file
    chunks: int = 0  # chunks of the batch path solved
    chunks_replayed: int = 0  # of them, replayed sample by sample through the stream
    #: how the chunks were solved: None (in this process), "solver process", or "redone in one
    #: process: <reason>" when the solver process could not go on
    solver_process: str | None = None
    chunks_elsewhere: int = 0  # of the chunks, solved in the solver process

    @property
    def processed(self) -> int:
        return self.joint.accepted if self.joint else 0

    @property
    def rejected(self) -> int:
        return self.joint.rejected_total if self.joint else 0

    def as_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["processed"] = self.processed
        d["rejected"] = self.rejected
        return d

    def lines(self) -> list[str]:
        out = [f"{self.input} -> {self.output} ({self.storage}, metadata version {self.version})",
               f"  read {self.messages_read} messages on {len(self.topics_read)} topics, "
               f"{self.bag_duration_s:.3f} s of bag time"]
        if self.recovered:
            out.append(f"  input {self.recovered}")
        if self.joint is not None:
            out.append("  " + self.joint.line("processed"))
        for aux in (self.hand_load, self.wrench):
            if aux is not None:
                out.append("  " + aux.line("accepted"))
        out.append(f"  wrote {sum(self.written.values())} messages on {len(self.written)} topics")
        for old, new in self.renamed.items():
            out.append(f"  input topic {old} kept as {new} (the recomputed output has its name)")
        if self.csv:
            out.append(f"  csv {self.csv}: {self.csv_rows} rows")
        elif self.csv_skipped:
            out.append(f"  csv {self.csv_skipped} not written: no sample was processed")
        out.append(f"  {self.lost_from_stamp_gaps} samples lost before recording (stamp gaps), "
                   f"{self.pauses} pauses between sessions, "
                   f"{self.zero_stamps} zero stamps (log time used), {self.infeasible_solves} infeasible solves, "
                   f"{self.failed_solves} failed, {self.unstable_samples} unstable samples")
        if self.chunks_replayed:
            out.append(f"  {self.chunks_replayed} of {self.chunks} chunks replayed sample by sample (a sample the "
                       f"stream rejected after its solve, or a batch solve that failed)")
        if self.solver_process == "solver process":
            out.append(f"  {self.chunks_elsewhere} of {self.chunks} chunks solved in a second process (--pipeline)")
        elif self.solver_process:
            out.append(f"  chunks {self.solver_process}")
        rate = self.processed / self.elapsed_s if self.elapsed_s > 0 else 0.0
        out.append(f"  took {self.elapsed_s:.2f} s ({rate:.0f} samples/s)")
        return out


@dataclass
class _InFlight:
    """A chunk handed to the solver process: what :meth:`ChunkedStream.take` returned (an empty
    list: no sample, nothing sent), the other messages of its time, and the diagnostics ticks
    that wait for it (bag time, the counters then, the last JointState's log time then)."""

    ticket: list
    events: list
    ticks: list = field(default_factory=list)


def _stamp_ns(stamp) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


class _CsvSink:
    """The per-sample table, written in chunks with :func:`shoulder_ros.table.write_csv`.

    Each chunk is a stacked :class:`~shoulder_ros.model.core.Result`; rows are formatted one by
    one, so the file equals one ``write_csv`` of all samples, with bounded memory.
    """

    CHUNK = 2048

    def __init__(self, path: Path, final: Path | None = None, model=None):
        self.path = Path(path)
        self.final = final
        #: column names of the model's muscles and groups (None: the paper's six and two)
        self.names = {} if model is None else {"muscle_names": model.muscle_names, "group_names": model.group_names}
        self.rows = 0
        self._pending = []
        self._t0 = None

    def add(self, out, log_ns: int):
        if self._t0 is None:
            self._t0 = out.stamp_ns
        self._pending.append((out, log_ns))
        if len(self._pending) >= self.CHUNK:
            self.flush()

    def flush(self):
        if not self._pending:
            return
        try:
            self._flush()
        except OSError as err:
            raise OutputError(describe_os_error(err, self.final or self.path)) from err

    def add_chunk(self, chunk, log_ns):
        """Every sample of a solved chunk (:class:`~shoulder_ros.model.chunked.SolvedChunk`), in order."""
        self.flush()
        if self._t0 is None:
            self._t0 = int(chunk.stamp_ns[0])
        try:
            self._write(chunk.result, np.asarray(chunk.stamp_ns, dtype=np.int64), log_ns,
                        chunk.stamp_from_receive_time, chunk.settling, chunk.wrench_applied)
        except OSError as err:
            raise OutputError(describe_os_error(err, self.final or self.path)) from err

    def _flush(self):
        from ..model.core import Result

        outs = self._pending
        self._pending = []
        self._write(Result.stack([o.result for o, _ in outs]), np.array([o.stamp_ns for o, _ in outs], dtype=np.int64),
                    [ln for _, ln in outs], [o.stamp_from_receive_time for o, _ in outs],
                    [o.settling for o, _ in outs], [o.wrench_applied for o, _ in outs])

    def _write(self, res, stamps, log_ns, from_log, settling, wrench_applied):
        from ..table import write_csv

        n = len(stamps)
        extra = {
            "stamp_ns": stamps,
            "log_time_ns": np.asarray(log_ns, dtype=np.int64),
            "stamp_from_log_time": np.asarray(from_log, dtype=bool).astype(np.int64),
            "settling": np.asarray(settling, dtype=bool).astype(np.int64),
            "wrench_applied": np.asarray(wrench_applied, dtype=bool).astype(np.int64),
        }
        t = (stamps - self._t0) * 1e-9
        if self.rows == 0:
            write_csv(self.path, t, res, extra, **self.names)
        else:
            part = self.path.with_name(self.path.name + ".part")
            write_csv(part, t, res, extra, **self.names)
            with open(part, encoding="utf-8", newline="") as src, open(self.path, "a", encoding="utf-8",
                                                                        newline="") as dst:
                src.readline()  # header, already written
                for line in src:
                    dst.write(line)
            part.unlink()
        self.rows += n


def _all_rejected(inp, joint: StreamCounts, first: dict, joint_names) -> str:
    """The message of a run in which every sample of the joint topic was rejected."""
    reasons = sorted(((n, r) for r, n in joint.rejected.items() if n), reverse=True)
    text = "; ".join(f"{r} {n}" + (f" (first: {first[r]})" if r in first else "") for n, r in reasons)
    hint = ""
    if any(r in ("missing_joint", "duplicate_joint") for _, r in reasons):
        hint = (f"; the joint names looked for are {', '.join(joint_names)} "
                "(--joint-names, parameter joint_names)")
    return (f"no sample of {joint.topic} in {inp} could be processed: all {joint.read} rejected (100 %): "
            f"{text}{hint}")


class _Interrupted(KeyboardInterrupt):
    """Raised inside a run when its stop callback says so (Ctrl-C of the parent, SIGTERM)."""


def process_bag(inp, out, options: ProcessOptions | None = None, *, csv=None, progress=None,
                should_stop=None, model=None) -> ProcessSummary:
    """Process one bag ``inp`` into the bag ``out`` (and the table ``csv``); returns the summary.

    ``progress(done, total)`` is called now and then with the messages read so far;
    ``should_stop()`` is polled per message (a true value aborts like Ctrl-C). Raises
    :class:`~shoulder_ros.bag.errors.BagError` (missing or corrupt bag, missing topic, wrong
    type, existing or unwritable output) or a ``ConfigError`` for a bad model setting; in every
    failure nothing is left under ``out`` or ``csv``. ``model``: a model built from the same
    parameters (:func:`shoulder_ros.bag.archive.worker_model`, reused from bag to bag by a
    worker; each bag's stream has its own solver state); None builds one.
    """
    opts = (options or ProcessOptions()).validated()
    started = time.perf_counter()
    try:
        return _process_bag(inp, out, opts, csv, progress, should_stop, model, opts.pipeline, started)
    except PipelineLost as err:  # redone whole in this process (the first try left nothing)
        summary = _process_bag(inp, out, opts, csv, progress, should_stop, model, False, started)
        summary.solver_process = f"redone in one process: {err}"
        return summary


def _process_bag(inp, out, opts: ProcessOptions, csv, progress, should_stop, model, pipeline, started):
    """:func:`process_bag` with ``pipeline`` True, False or None (auto), from ``started`` (perf_counter)."""
    from ..model.stream import AUX_REJECT_REASONS, REJECT_REASONS, Rejection
    from ..model.chunked import ChunkedStream, counters_at
    from .columns import ChunkEncoder
    from .jointstate import decode_joint_state
    from ..runtime import MarkerSchedule, diagnostics_status, model_from_parameters, stream_from_parameters
    from .. import outputs
    from ..codec import LearnedWriter, MessageBuildError, deserialize, serialize, typestore

    inp, out = Path(inp), Path(out)
    csv = None if csv is None else Path(csv)
    if out.resolve() == inp.resolve() or inp.resolve() in out.resolve().parents:
        raise OutputError(f"output {out} must not be the input bag {inp} or inside it")
    if csv is not None and (csv.resolve() == out.resolve() or inp.resolve() in csv.resolve().parents):
        raise OutputError(f"csv {csv} must not be the output bag or inside the input bag")
    bag_out = AtomicOutput(out, overwrite=opts.overwrite)
    bag_out.check()
    csv_out = None if csv is None else AtomicOutput(csv, overwrite=opts.overwrite)
    if csv_out is not None:
        csv_out.check()

    reader = open_bag(inp, skip_corrupt=opts.skip_corrupt)
    try:
        joint_conns = connections_of(reader, opts.joint_topic, JOINT_STATE_TYPE, path=inp)
        hand_conns = connections_of(reader, opts.hand_load_topic, HAND_LOAD_TYPE, required=False, path=inp)
        wrench_conns = connections_of(reader, opts.wrench_topic, WRENCH_TYPE, required=False, path=inp)
        # the model and stream the node builds from the same parameter values
        model_given = model is not None
        model = model_from_parameters(opts.parameters) if model is None else model
        stream = stream_from_parameters(opts.parameters, model)
        frame_id = opts.parameter("frame_id")
        marker_rate_hz = float(opts.parameter("marker_rate_hz"))
        diag_period_s = float(opts.parameter("diagnostics_period_s"))
        stale_timeout_s = float(opts.parameter("stale_timeout_s"))
        store = typestore()
        mode = model.settings.load_sharing_mode
        total = int(reader.message_count)
        start_ns = int(reader.start_time) if total else 0
        end_ns = max(int(reader.end_time) - 1, start_ns) if total else 0
        summary = ProcessSummary(input=str(inp), output=str(out), csv=None if csv is None else str(csv),
                                 storage=opts.storage, version=opts.version,
                                 bag_duration_s=(end_ns - start_ns) * 1e-9,
                                 recovered=getattr(reader, "recovery", None))
        joint = StreamCounts(opts.joint_topic, rejected={r: 0 for r in REJECT_REASONS + BAG_REJECT_REASONS})
        summary.joint = joint
        aux_hand = [r for r in AUX_REJECT_REASONS if r.startswith("hand_load")] + ["undecodable"]
        aux_wrench = [r for r in AUX_REJECT_REASONS if r.startswith("wrench")] + ["undecodable"]
        hand = StreamCounts(opts.hand_load_topic, rejected={r: 0 for r in aux_hand}) if hand_conns else None
        wrench = StreamCounts(opts.wrench_topic, rejected={r: 0 for r in aux_wrench}) if wrench_conns else None
        summary.hand_load, summary.wrench = hand, wrench
        joint_ids = {c.id for c in joint_conns}
        hand_ids = {c.id for c in hand_conns}
        wrench_ids = {c.id for c in wrench_conns}

        chosen = set(opts.parameter("output_topics"))  # the node's output_topics: only those are built and written
        sample_topics = [(rel, opts.output_topic(rel), typ) for rel, typ in outputs.TOPICS.items() if rel in chosen]
        markers_topic = opts.output_topic(outputs.MARKERS_TOPIC)
        diag_topic = opts.output_topic(outputs.DIAGNOSTICS_TOPIC)
        out_topics = {t: typ for _, t, typ in sample_topics}
        if marker_rate_hz > 0:
            out_topics[markers_topic] = outputs.MARKERS_TYPE
        out_topics[diag_topic] = outputs.DIAGNOSTICS_TYPE
        abs_topic = {rel: t for rel, t, _ in sample_topics}
        if pipeline is None:
            pipeline = (not model_given and usable_cpus() >= 2
                        and sum(c.msgcount for c in joint_conns) >= PIPELINE_MIN_SAMPLES)
        solver = None
        if opts.batch and pipeline:
            try:
                solver = SolverProcess(opts.parameters)
                summary.solver_process = "solver process"
            except (OSError, RuntimeError) as err:  # e.g. no process may be started here
                summary.solver_process = f"solved in one process: the solver process did not start ({err})"

        none = contextlib.nullcontext()
        with (solver if solver is not None else none), bag_out, (csv_out if csv_out is not None else none):
            writer = BagWriter(
                bag_out.path, storage=opts.storage, version=opts.version, store=store, shown_as=bag_out.final).open()
            try:
                # input topics, in the bag's order; one output connection per input topic name
                copy_topic = {}
                if opts.copy_inputs:
                    for c in reader.connections:
                        name = c.topic
                        if name in out_topics:
                            name = RECORDED_PREFIX + c.topic
                            summary.renamed[c.topic] = name
                        key = ("input", name, c.msgtype)  # a topic may carry several types
                        copy_topic[c.id] = key
                        if not writer.has_topic(key):
                            writer.add_topic(name, c.msgtype, msgdef=c.msgdef.data or None, digest=c.digest or None,
                                             qos=c.ext.offered_qos_profiles, key=key)
                for t, typ in out_topics.items():
                    writer.add_topic(t, typ, qos=[reliable_qos(10)])
                sink = _CsvSink(csv_out.path, csv, model) if csv_out is not None else None

                markers = MarkerSchedule(marker_rate_hz)  # on the sample stamps, as the node
                diag_period = int(round(diag_period_s * 1e9))
                stale_ns = int(round(stale_timeout_s * 1e9))
                next_diag = None
                last_joint_log = None
                last_diag_log = None
                output_errors = 0
                summary_markers = [0]

                def diagnostics(now_ns, counters=None, last_log=None):  # as the node reports, plus the source
                    """``counters``, ``last_log``: those of an earlier moment (the stream's now: None)."""
                    d = diagnostics_status(stream, now_ns, name=opts.diagnostics_name, now_ns=now_ns, stats=counters,
                                           last_input_ns=last_joint_log if counters is None else last_log,
                                           stale_timeout_ns=stale_ns,
                                           published=joint.accepted, markers_published=summary_markers[0],
                                           source=f"bag process {inp.name}", output_topics=list(abs_topic))
                    writer.write(diag_topic, now_ns, serialize(outputs.DIAGNOSTICS_TYPE, d, store))

                first_rejection = {}  # reason -> detail of its first sample
                done = 0
                last_progress = 0.0

                # per type: a writer of the first message's layout (the bytes of serialize()); what
                # changes in the markers is MARKER_SAMPLE_FIELDS
                learned = {outputs.MARKERS_TYPE: LearnedWriter(outputs.MARKERS_TYPE, store,
                                                               outputs.MARKER_SAMPLE_FIELDS)}

                def sample_bytes(typ, fields):
                    w = learned.get(typ)
                    if w is None:
                        w = learned[typ] = LearnedWriter(typ, store)
                    return w.write(fields)

                def emit(res, log_ns):
                    """A sample's result (or rejection) into the bag, the markers, the counts and the table."""
                    nonlocal output_errors
                    if isinstance(res, Rejection):
                        joint.rejected[res.reason] += 1
                        first_rejection.setdefault(res.reason, res.detail)
                        return
                    try:
                        msgs = [(abs_topic[rel], sample_bytes(typ, fields))
                                for rel, typ, fields in outputs.sample_messages(res, frame_id, mode, model, abs_topic)]
                        marker = None
                        if markers.due(res.stamp_ns):
                            marker = sample_bytes(outputs.MARKERS_TYPE,
                                                  outputs.marker_array(res, model.anatomy, frame_id))
                    except MessageBuildError:
                        output_errors += 1
                        joint.rejected["output_error"] += 1
                        return
                    for topic, data in msgs:
                        writer.write(topic, log_ns, data)
                    if marker is not None:
                        writer.write(markers_topic, log_ns, marker)
                        summary_markers[0] += 1
                        markers.taken(res.stamp_ns)
                    joint.accepted += 1
                    if sink is not None:
                        sink.add(res, log_ns)

                # chunked: the writes wait, in message order, until the chunk's samples are solved
                chunker = ChunkedStream(stream, opts.chunk_samples) if opts.batch else None
                pending = []  # ("copy", key, log_ns, raw) or ("joint", log_ns, index or Rejection)

                encoder = None  # the chunk's messages as CDR bytes at once, laid out from the first chunk

                def write_chunk(chunk, pending):
                    """A solved chunk's messages (and the other events ``pending`` of its time) into the bag."""
                    nonlocal encoder
                    summary.chunks += chunk is None or len(chunk) > 0
                    if chunk is None:  # replayed through the stream sample by sample
                        summary.chunks_replayed += 1
                        replayed = iter(chunker.replayed)
                        for ev in pending:
                            if ev[0] == "copy":
                                writer.write(ev[1], ev[2], ev[3])
                            else:
                                emit(next(replayed), ev[1])
                        pending.clear()
                        return
                    encoded = None
                    if len(chunk):
                        if encoder is None:
                            encoder = ChunkEncoder(chunk.output(0), frame_id, mode, model, store, list(abs_topic))
                        encoded = encoder.encode(chunk)
                    if encoded is None:  # the per-sample dictionaries
                        for ev in pending:
                            if ev[0] == "copy":
                                writer.write(ev[1], ev[2], ev[3])
                            else:
                                emit(ev[2] if isinstance(ev[2], Rejection) else chunk.output(ev[2]), ev[1])
                        pending.clear()
                        return
                    # each topic's bytes at once; a sample's message is a slice of them, and the
                    # chunk's messages go to the writer at once (in the order of the input)
                    rows = [(abs_topic[rel], buf.tobytes(), buf.shape[1]) for rel, buf in encoded]
                    logs = []
                    out = []
                    for ev in pending:
                        if ev[0] == "copy":
                            out.append(ev[1:])
                            continue
                        log_ns, k = ev[1], ev[2]
                        if isinstance(k, Rejection):
                            emit(k, log_ns)
                            continue
                        stamp = int(chunk.stamp_ns[k])
                        marker = None
                        if markers.due(stamp):
                            try:
                                marker = sample_bytes(outputs.MARKERS_TYPE,
                                                      outputs.marker_array(chunk.output(k), model.anatomy, frame_id))
                            except MessageBuildError:  # as per sample: the sample is not published
                                writer.write_many(out)
                                out.clear()
                                emit(chunk.output(k), log_ns)
                                continue
                        out.extend([(topic, log_ns, data[k * size:(k + 1) * size]) for topic, data, size in rows])
                        if marker is not None:
                            out.append((markers_topic, log_ns, marker))
                            summary_markers[0] += 1
                            markers.taken(stamp)
                        joint.accepted += 1
                        logs.append((k, log_ns))
                    writer.write_many(out)
                    if sink is not None and len(logs) == len(chunk):
                        sink.add_chunk(chunk, [ln for _, ln in logs])
                    elif sink is not None:  # some sample not published: the others one by one
                        for k, ln in logs:
                            sink.add(chunk.output(k), ln)
                    pending.clear()

                inflight = collections.deque()  # _InFlight of the chunks handed over, oldest first
                handed_over = False  # chunks go to the solver process (from when it is ready)

                def solver_ready():
                    nonlocal solver
                    try:
                        return solver.ready
                    except PipelineLost as err:  # it could not start: nothing was handed over, go on here
                        solver.close()
                        solver = None
                        summary.solver_process = f"solved in one process: {err}"
                        return False

                def flush():
                    nonlocal handed_over
                    if solver is None or not (handed_over or solver_ready()):
                        # in this process; while the solver process starts, too (about 1-2 s)
                        write_chunk(chunker.solve(), pending)
                        return
                    # the solver process solved the chunk before while this one was staged: its
                    # result first (so neither process waits to send), then this chunk in, then
                    # the one before out, while the solver process solves this one
                    inputs, ticket = chunker.take()
                    entry = _InFlight(ticket, pending[:])
                    pending.clear()
                    before = inflight.popleft() if inflight else None
                    solved = solver.receive(should_stop) if before is not None and before.ticket else None
                    if ticket:  # the first one from the warm start of the chunks solved here
                        solver.submit(inputs, None if handed_over else stream.solver_state.warm_start)
                        handed_over = True
                        summary.chunks_elsewhere += 1
                    inflight.append(entry)
                    if before is not None:
                        write_solved(before, solved)

                def write_solved(entry, solved):
                    write_chunk(chunker.finish(entry.ticket, solved), entry.events)
                    for tick_ns, counters, last_log in entry.ticks:
                        diagnostics(tick_ns, counters_at(counters, stream.stats), last_log)

                def tick(now_ns):
                    """The diagnostics at bag time ``now_ns``, once every sample before it is solved."""
                    if inflight:  # the counts of this moment, with the solve counts of the chunks staged by now
                        inflight[-1].ticks.append((now_ns, chunker.stats_now(), last_joint_log))
                    else:
                        diagnostics(now_ns)

                def drain():
                    while inflight:
                        entry = inflight.popleft()
                        write_solved(entry, solver.receive(should_stop) if entry.ticket else None)

                if progress is not None:
                    progress(0, total)
                for conn, log_ns, raw in read_messages(reader, path=inp):
                    if should_stop is not None and should_stop():
                        raise _Interrupted()
                    done += 1
                    summary.topics_read[conn.topic] = summary.topics_read.get(conn.topic, 0) + 1
                    if next_diag is None:
                        next_diag = log_ns + diag_period
                    if log_ns >= next_diag and pending:
                        flush()  # the diagnostics report the counts of every message before the tick
                    while log_ns >= next_diag:  # ticks of bag time passed before this message
                        tick(next_diag)
                        last_diag_log = next_diag
                        next_diag += diag_period
                    if conn.id in copy_topic:
                        if chunker is None:
                            writer.write(copy_topic[conn.id], log_ns, raw)
                        else:
                            pending.append(("copy", copy_topic[conn.id], log_ns, raw))
                    if conn.id in joint_ids:
                        joint.read += 1
                        args = decode_joint_state(raw) if chunker is not None else None
                        if args is None:  # rosbags' decoder (the fast one leaves it anything unusual)
                            try:
                                msg = deserialize(raw, JOINT_STATE_TYPE, store)
                            except Exception:  # noqa: BLE001 - bytes that are not a JointState: counted
                                joint.rejected["undecodable"] += 1
                                continue
                            args = (_stamp_ns(msg.header.stamp), msg.name, msg.position, msg.velocity)
                        last_joint_log = log_ns
                        if chunker is None:
                            emit(stream.process(*args, receive_ns=log_ns, monotonic_s=log_ns * 1e-9), log_ns)
                        else:
                            pending.append(("joint", log_ns, chunker.stage(*args, receive_ns=log_ns,
                                                                           monotonic_s=log_ns * 1e-9)))
                            if chunker.full:
                                flush()
                    elif conn.id in hand_ids:
                        hand.read += 1
                        try:
                            kg = float(deserialize(raw, HAND_LOAD_TYPE, store).data)
                        except Exception:  # noqa: BLE001
                            hand.rejected["undecodable"] += 1
                            continue
                        rej = (stream if chunker is None else chunker).add_hand_load(log_ns, kg)
                        if rej is None:
                            hand.accepted += 1
                        else:
                            hand.rejected[rej.reason] += 1
                    elif conn.id in wrench_ids:
                        wrench.read += 1
                        try:
                            w = deserialize(raw, WRENCH_TYPE, store)
                        except Exception:  # noqa: BLE001
                            wrench.rejected["undecodable"] += 1
                            continue
                        stamp = _stamp_ns(w.header.stamp) or log_ns
                        f, m = w.wrench.force, w.wrench.torque
                        rej = (stream if chunker is None else chunker).add_wrench(
                            stamp, w.header.frame_id, (f.x, f.y, f.z), (m.x, m.y, m.z))
                        if rej is None:
                            wrench.accepted += 1
                        else:
                            wrench.rejected[rej.reason] += 1
                    if chunker is not None and len(pending) >= 4 * opts.chunk_samples:
                        flush()  # many messages of other topics: bounded all the same
                    if progress is not None:
                        now = time.monotonic()
                        if now - last_progress >= 0.1:
                            progress(done, total)
                            last_progress = now
                if chunker is not None:
                    flush()
                if solver is not None:
                    drain()
                summary.messages_read = done
                if done and last_diag_log != end_ns:
                    diagnostics(max(end_ns, last_diag_log or 0))  # the final counts
                if progress is not None:
                    progress(done, total)
                if sink is not None:
                    sink.flush()
                    summary.csv_rows = sink.rows
                writer.close()
            except BaseException:
                writer.abort()
                raise
            summary.written = dict(writer.counts)
            st = stream.stats
            if joint.read and not joint.accepted:  # nothing to show for it: a failure, not an empty result
                raise BagError(_all_rejected(inp, joint, first_rejection, stream.joint_names))
            if st.processed - output_errors != joint.accepted:  # the stream's own count must agree
                raise BagError(f"internal count mismatch on {opts.joint_topic}: stream processed "
                               f"{st.processed - output_errors}, bag counted {joint.accepted}")
            summary.lost_from_stamp_gaps = st.lost
            summary.pauses = st.pauses
            summary.zero_stamps = st.zero_stamps
            summary.estimator_restarts = st.restarts
            summary.bounded_solves = st.bounded
            summary.infeasible_solves = st.best_effort
            summary.failed_solves = st.failed
            summary.unstable_samples = st.unstable_samples
            if csv_out is not None and sink.rows == 0:
                summary.csv, summary.csv_skipped = None, str(csv)  # no file rather than an empty table
            bag_out.commit()
            if csv_out is not None and sink.rows:
                csv_out.commit()
    except OSError as err:
        raise OutputError(describe_os_error(err, out)) from err
    finally:
        try:
            reader.close()
        except Exception:  # noqa: BLE001 - closing a reader of a corrupt file may fail again
            pass
    summary.elapsed_s = time.perf_counter() - started
    return summary


# -- several bags ----------------------------------------------------------------------------
@dataclass(frozen=True)
class Job:
    input: Path
    output: Path
    csv: Path | None = None


def _bag_name(path: Path) -> str:
    return path.stem if path.is_file() else path.name


def plan_jobs(inputs, out, csv=None) -> tuple[list[Job], bool]:
    """Jobs for the command line's inputs; (jobs, several) where ``several`` means OUT is a folder.

    One input that is a bag: OUT (and CSV) name the outputs themselves. Several inputs, or a
    folder holding bags: OUT (and CSV) are folders receiving one ``<bag name>`` output (and
    ``<bag name>.csv``) per input bag.
    """
    inputs = [Path(p) for p in inputs]
    if not inputs:
        raise BagError("no input bag given")
    bags: list[Path] = []
    for p in inputs:
        if not p.exists():
            raise BagError(f"bag {p} does not exist")
        if is_bag(p):
            bags.append(p)
        elif p.is_dir():
            found = find_bags(p)
            if not found:
                raise BagError(f"{p} is neither a bag nor a folder holding bags")
            bags += found
        else:
            raise BagError(f"{p} is not a ROS 2 bag: expected a bag folder or a .mcap or .db3 file")
    out = Path(out)
    several = len(inputs) > 1 or not is_bag(inputs[0])
    if not several:
        return [Job(bags[0], out, None if csv is None else Path(csv))], False
    names = [_bag_name(b) for b in bags]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise BagError(f"several input bags are named {', '.join(dup)}: their outputs would collide in {out}")
    return [Job(b, out / n, None if csv is None else Path(csv) / f"{n}.csv") for b, n in zip(bags, names)], True


# worker-process state (set by _init_worker)
_worker_stop = None
_worker_progress = None


def _init_worker(stop_event, progress_queue):
    import signal

    global _worker_stop, _worker_progress
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent asks workers to stop through the event
    _worker_stop, _worker_progress = stop_event, progress_queue


def _run_job(index: int, job: Job, options: ProcessOptions):
    from .archive import run_bag  # the per-bag work of every engine

    if _worker_progress is not None:  # which bag this worker runs (a death is then blamed on it)
        _worker_progress.put((index, None, os.getpid()))

    def progress(done, total):
        if _worker_progress is not None:
            _worker_progress.put((index, done, total))

    should_stop = (lambda: _worker_stop.is_set()) if _worker_stop is not None else None
    return run_bag(job, options, progress=progress, should_stop=should_stop)


def process_jobs(jobs: list[Job], options: ProcessOptions, *, workers: int | None = None, progress=None,
                 on_done=None, should_stop=None):
    """Process several bags in parallel worker processes of this machine (the ``local`` engine).

    Each bag is one call of :func:`shoulder_ros.bag.archive.run_bag` in a worker, which builds
    the model once and reuses it for its next bags. Returns one
    :class:`~shoulder_ros.bag.archive.BagResult` per job, in job order (a failed bag has
    ``status`` failed and its reason). ``progress(done, total)`` aggregates the messages read by
    every worker; ``on_done(result)`` is called as each bag finishes. On Ctrl-C the workers are
    told to stop, each removes its temporary output, and KeyboardInterrupt is raised again.

    A worker process that dies (killed, out of memory) breaks its pool: the bags it had not
    finished go to a new pool. Those that were running then are run again alone, one worker
    each, so that a second death is theirs: such a bag is reported failed, the others complete.
    """
    import multiprocessing as mp

    options = options.validated()
    n = len(jobs)
    workers = max(1, min(workers or os.cpu_count() or 1, n))
    ctx = mp.get_context("spawn")
    stop_event = ctx.Event()
    pq = ctx.Queue()
    state = {i: (0, 0) for i in range(n)}
    results: list = [None] * n
    for job in jobs:
        job.output.parent.mkdir(parents=True, exist_ok=True)
        if job.csv is not None:
            job.csv.parent.mkdir(parents=True, exist_ok=True)

    def finished(i, result):
        results[i] = result
        if on_done is not None:
            on_done(result)

    run = functools.partial(_pool_round, jobs, options, ctx, stop_event, pq, state, progress, should_stop, finished)
    try:
        suspects = run(list(range(n)), workers)
        while True:  # a death with other bags running says little: each suspect alone
            todo = [i for i in range(n) if results[i] is None and i not in suspects]
            if todo:
                suspects |= run(todo, workers)
                continue
            if not suspects:
                break
            i = min(suspects)
            suspects.discard(i)
            if run([i], 1):
                from .archive import BagResult

                finished(i, BagResult.failed(jobs[i], "its worker process died while processing it, twice (the "
                                                      "second time alone): killed, or out of memory"))
    finally:
        pq.close()
    return results


def _pool_round(jobs, options, ctx, stop_event, pq, state, progress, should_stop, finished, indices, width):
    """Run the jobs ``indices`` in a pool of ``width`` worker processes; ``finished(i, result)`` as
    each ends. Returns the set of those whose worker died while running them (empty when the pool
    held: none died); the others the pool did not finish are left for the caller."""
    import concurrent.futures as cf
    import queue as queue_mod
    from concurrent.futures.process import BrokenProcessPool

    started: set = set()  # bags a worker said it took
    queued: set = set()  # bags handed to the workers (taken, or next in line)

    def drain():
        changed = False
        while True:
            try:
                i, d, t = pq.get_nowait()
            except queue_mod.Empty:
                break
            if d is None:  # a worker took the bag
                started.add(i)
                continue
            state[i] = (d, t)
            changed = True
        if changed and progress is not None:
            progress(sum(d for d, _ in state.values()), sum(t for _, t in state.values()))

    pool = cf.ProcessPoolExecutor(max_workers=width, mp_context=ctx, initializer=_init_worker,
                                  initargs=(stop_event, pq))
    futures = {}
    broken = set()
    try:
        for i in indices:
            futures[pool.submit(_run_job, i, jobs[i], options)] = i
        pending = set(futures)
        while pending:
            if should_stop is not None and should_stop():
                raise KeyboardInterrupt
            running = {futures[f] for f in pending if f.running()}
            done, pending = cf.wait(pending, timeout=0.2, return_when=cf.FIRST_COMPLETED)
            drain()
            for fut in done:
                i = futures[fut]
                try:
                    result = fut.result()
                except BrokenProcessPool:
                    broken.add(i)
                    if i in running:  # handed to the workers before the death
                        queued.add(i)
                    continue
                except Exception as err:  # noqa: BLE001 - run_bag itself does not raise
                    from .archive import BagResult

                    result = BagResult.failed(jobs[i], f"its worker process failed ({type(err).__name__}: {err})")
                finished(i, result)
        drain()
    except BaseException:
        stop_event.set()
        pool.shutdown(wait=True, cancel_futures=True)
        raise
    finally:
        pool.shutdown(wait=True)
    if not broken:
        return set()
    # the bags a worker had taken; if none said so (a death at once), those handed to the workers,
    # else every bag left of the round
    return (broken & started) or (broken & queued) or broken
