"""Archives of bags: ``bag process ARCHIVE/ -o OUT/``, one task per bag, on local processes or on Dask.

One function does the work of one bag, whatever runs it: :func:`run_bag` processes the bag
with :func:`~shoulder_ros.bag.process.process_bag` into its own output (and table), reads the
peak contact force back from the finished output and returns a :class:`BagResult` (the row of
``OUT/summary.csv``). A bag that fails (unreadable, no sample accepted, ...) gives a failed
result with the reason, never an exception, so the other bags go on; nothing of it is left
under its output names (the outputs are written to a temporary folder and renamed into place
only when complete, :class:`~shoulder_ros.bag.writer.AtomicOutput`).

Two engines run the tasks:

* ``local`` (the default, nothing to install): a pool of worker processes on this machine,
  :func:`~shoulder_ros.bag.process.process_jobs`;
* ``dask``: `dask.distributed <https://distributed.dask.org>`_, an optional extra (``pip install
  'shoulder_ros[cluster]'``): a ``LocalCluster`` of worker processes on this machine, or an
  existing cluster given by its scheduler's address (started with ``dask scheduler`` and
  ``dask worker tcp://HOST:8786`` on the machines that see the archive and the output folder).
  A worker that dies while it processes a bag (killed, out of memory) has that bag rerun
  elsewhere by the scheduler (up to its ``allowed-failures``, 3 by default, then the bag is
  reported failed).

With either engine a worker process builds the model once (:func:`worker_model`: a cache keyed
by the estimator settings; the model is immutable and each bag's stream has its own solver
state, so each bag's results equal those of a fresh model) instead of receiving it with every task; the Dask engine
also builds it when the worker starts (:class:`ModelPlugin`).

A rerun skips the bags whose outputs are complete (:func:`complete`: the output bag finalised,
i.e. renamed into place with its ``metadata.yaml``, and its table when one is asked for);
``overwrite`` redoes them. A complete output made with other settings is not skipped: the
summary records the key of the settings each output was made with (:func:`settings_key`: the
estimator parameters, the contents of the model file, the topics, the storage, the path of the
solve and the package version), and a rerun with other settings reports such a bag failed
("made with other settings ... --overwrite to redo"), leaving its outputs as they are, instead
of passing stale results off as this run's. (An output with no row in the summary, e.g. a
summary deleted by hand, cannot be checked and is skipped.) The summary of every bag, skipped ones included with the figures of
the run that made them, is written to ``OUT/summary.csv`` (:data:`SUMMARY_COLUMNS`), replaced
atomically during the run (every :data:`SUMMARY_EVERY_S` with the bags done so far) and at
its end.
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import json
import logging
import math
import os
import socket
import time
from dataclasses import dataclass
from pathlib import Path

from .errors import BagError
from .process import Job, ProcessOptions, ProcessSummary, process_bag

try:  # the worker plugin needs its base class; without dask the class is defined but unusable
    from distributed import WorkerPlugin as _WorkerPlugin
except ImportError:  # pragma: no cover - exercised by the missing-extra test in a subprocess
    _WorkerPlugin = object

__all__ = ["ENGINES", "SUMMARY_NAME", "SUMMARY_COLUMNS", "INSTALL_HINT", "ArchiveError", "BagResult", "run_bag",
           "worker_model", "complete", "settings_key", "run_archive", "require_dask", "read_summary", "write_summary",
           "ModelPlugin", "peak_contact_force", "local_cluster"]

ENGINES = ("local", "dask")
SUMMARY_NAME = "summary.csv"
#: columns of ``OUT/summary.csv``, one row per bag
SUMMARY_COLUMNS = ("input", "output", "csv", "samples", "processed", "rejected", "lost", "peak_contact_force_n",
                   "unstable_fraction", "seconds", "status", "error", "worker", "settings")
STATUSES = ("ok", "failed", "skipped")
INSTALL_HINT = "pip install 'shoulder_ros[cluster]' (or pip install 'dask[distributed]')"
#: default limit for reaching a scheduler [s]
CONNECT_TIMEOUT_S = 5.0
#: during a run, summary.csv is rewritten with the bags done at most this often [s] (and at the end)
SUMMARY_EVERY_S = 10.0


class ArchiveError(BagError):
    """The engine cannot run (missing package, unreachable scheduler): no bag was processed."""


# -- one bag -----------------------------------------------------------------------------------
@dataclass
class BagResult:
    """What became of one bag: ``status`` ok, failed (``error`` says why) or skipped (done before)."""

    input: str
    output: str
    csv: str | None = None
    status: str = "ok"
    error: str | None = None
    samples: int | None = None  # messages read on the joint topic
    processed: int | None = None
    rejected: int | None = None
    lost: int | None = None  # samples lost before recording (stamp gaps)
    peak_contact_force_n: float | None = None
    unstable_fraction: float | None = None  # unstable samples / processed samples
    seconds: float | None = None  # wall time of the task on its worker
    worker: str | None = None  # host:pid of the process that ran it
    settings: str | None = None  # settings_key of the run that made the outputs
    summary: ProcessSummary | None = None  # the full summary (runs of this process only)
    cpu_seconds: float | None = None  # CPU time of the task's thread (not in summary.csv)

    @classmethod
    def failed(cls, job: Job, error: str, seconds: float | None = None, worker: str | None = None) -> "BagResult":
        return cls(str(job.input), str(job.output), None if job.csv is None else str(job.csv), status="failed",
                   error=error, seconds=seconds, worker=worker)

    def row(self) -> dict:
        """The summary.csv row (numbers as text, empty when unknown)."""
        def num(v, fmt):
            return "" if v is None else format(v, fmt)

        return {"input": self.input, "output": self.output, "csv": self.csv or "",
                "samples": num(self.samples, "d"), "processed": num(self.processed, "d"),
                "rejected": num(self.rejected, "d"), "lost": num(self.lost, "d"),
                "peak_contact_force_n": num(self.peak_contact_force_n, ".3f"),
                "unstable_fraction": num(self.unstable_fraction, ".6f"), "seconds": num(self.seconds, ".3f"),
                "status": self.status, "error": self.error or "", "worker": self.worker or "",
                "settings": self.settings or ""}

    @classmethod
    def from_row(cls, row: dict) -> "BagResult":
        """A result read back from summary.csv (numbers parsed; missing or bad ones are None)."""
        def get(name, typ):
            text = (row.get(name) or "").strip()
            try:
                return typ(text) if text else None
            except ValueError:
                return None

        return cls(row.get("input", ""), row.get("output", ""), row.get("csv") or None,
                   status=row.get("status", ""), error=row.get("error") or None, samples=get("samples", int),
                   processed=get("processed", int), rejected=get("rejected", int), lost=get("lost", int),
                   peak_contact_force_n=get("peak_contact_force_n", float),
                   unstable_fraction=get("unstable_fraction", float), seconds=get("seconds", float),
                   worker=row.get("worker") or None, settings=(row.get("settings") or "").strip() or None)

    def line(self) -> str:
        """One line for the terminal."""
        name = Path(self.input).name
        if self.status == "failed":
            return f"{name}: failed: {self.error}"
        if self.status == "skipped":
            return f"{name}: skipped, complete outputs exist in {self.output} (--overwrite to redo)"
        peak = "" if self.peak_contact_force_n is None else f", peak contact force {self.peak_contact_force_n:.1f} N"
        return (f"{name}: {self.processed} processed, {self.rejected} rejected, {self.lost} lost{peak}, "
                f"{(self.unstable_fraction or 0.0) * 100:.1f} % unstable, {self.seconds:.2f} s on {self.worker}")


def _worker_name() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


_models: dict = {}


def _model_key(options: ProcessOptions) -> str:
    params = dict(options.parameters)
    config = params.get("model_config") or None
    if config:  # a model file edited between two runs of one worker gives a new model
        try:
            st = Path(config).stat()
            params["__model_config_file__"] = [str(Path(config).resolve()), st.st_mtime_ns, st.st_size]
        except OSError:
            pass
    return json.dumps(params, sort_keys=True, default=str)


def worker_model(options: ProcessOptions):
    """The model of these settings, built once per process and reused.

    The model is immutable and holds no per-stream state: each bag's stream has a new
    :class:`~shoulder_ros.model.core.SolverState` (warm start, caches), so a bag's outputs do not
    depend on the bags its worker processed before.
    """
    from ..runtime import model_from_parameters

    key = _model_key(options)
    model = _models.get(key)
    if model is None:
        if len(_models) >= 4:  # a long-lived worker serving several settings keeps a few
            _models.pop(next(iter(_models)))
        model = _models[key] = model_from_parameters(options.parameters)
    return model


def peak_contact_force(path, options: ProcessOptions) -> float | None:
    """The largest contact force magnitude [N] in an output bag (None when it has no sample).

    An mcap output (the default) is read from its storage file alone: rosbags' reading of
    ``metadata.yaml`` (the QoS profiles of every topic) costs ten times the reading of the
    contact forces of a short bag.
    """
    from ..codec import deserialize, typestore
    from ..outputs import CONTACT_TOPIC, TOPICS

    topic = options.output_topic(CONTACT_TOPIC)
    typ = TOPICS[CONTACT_TOPIC]
    store = typestore()
    path = Path(path)
    files = sorted(path.glob("*.mcap")) if path.is_dir() else [path] if path.suffix == ".mcap" else []
    if len(files) == 1:
        from rosbags.rosbag2.storage_mcap import McapReader

        reader = McapReader(files[0])
        reader.open()
        try:
            conns = [c for c in reader.connections if c.topic == topic and c.msgtype == typ]
            return _peak(deserialize(raw, typ, store) for _, _, raw in reader.messages(conns)) if conns else None
        finally:
            reader.close()
    from .reader import connections_of, open_bag, read_messages

    reader = open_bag(path)
    try:
        conns = connections_of(reader, topic, typ, required=False, path=path)
        return _peak(deserialize(raw, typ, store) for _, _, raw in read_messages(reader, conns, path=path)) \
            if conns else None
    finally:
        reader.close()


def _peak(wrenches) -> float | None:
    peak = None
    for w in wrenches:
        f = w.wrench.force
        m = math.sqrt(f.x * f.x + f.y * f.y + f.z * f.z)
        peak = m if peak is None or m > peak else peak
    return peak


def _remove_outputs(job: Job):
    import shutil

    for p in (job.output, job.csv):
        if p is not None and (p.exists() or p.is_symlink()):
            if p.is_dir() and not p.is_symlink():
                shutil.rmtree(p, ignore_errors=True)
            else:
                p.unlink(missing_ok=True)


def run_bag(job: Job, options: ProcessOptions, *, progress=None, should_stop=None) -> BagResult:
    """Process one bag of an archive: the per-bag work of every engine.

    Never raises for a bad bag: the result is ``failed`` with the reason, and nothing is left
    under the job's outputs. KeyboardInterrupt (a stop request) is raised again.
    """
    started, cpu = time.perf_counter(), time.thread_time()
    worker = _worker_name()
    try:
        model = worker_model(options)
        summary = process_bag(job.input, job.output, options, csv=job.csv, progress=progress,
                              should_stop=should_stop, model=model)
    except KeyboardInterrupt:
        raise
    except BagError as err:
        return BagResult.failed(job, str(err), time.perf_counter() - started, worker)
    except Exception as err:  # noqa: BLE001 - one bad bag does not stop the others
        return BagResult.failed(job, f"{type(err).__name__}: {err}", time.perf_counter() - started, worker)
    try:
        peak = peak_contact_force(job.output, options)
    except Exception as err:  # noqa: BLE001 - the output just written cannot be read back: not complete
        _remove_outputs(job)
        return BagResult.failed(job, f"output {job.output} written but unreadable ({err}); removed",
                                time.perf_counter() - started, worker)
    processed = summary.processed
    return BagResult(str(job.input), str(job.output), summary.csv, status="ok",
                     samples=summary.joint.read if summary.joint else 0, processed=processed,
                     rejected=summary.rejected, lost=summary.lost_from_stamp_gaps, peak_contact_force_n=peak,
                     unstable_fraction=summary.unstable_samples / processed if processed else 0.0,
                     seconds=time.perf_counter() - started, worker=worker, summary=summary,
                     cpu_seconds=time.thread_time() - cpu)


def settings_key(options: ProcessOptions) -> str:
    """A short key (16 hex digits) of everything that decides a bag's outputs besides the bag.

    The validated estimator parameters, the contents of the model file they name (a file edited
    in place is other settings), the topics, namespace and node name, the storage and bag
    version, whether inputs are copied, the solve path (batch or per sample: equal to rounding,
    not bit for bit) and the package version.
    """
    import hashlib
    import json

    from .. import __version__

    opts = options.validated()
    params = dict(opts.parameters)
    config = params.get("model_config") or None
    digest = None
    if config is not None:
        with open(config, "rb") as fh:
            digest = hashlib.sha256(fh.read()).hexdigest()
    what = {"parameters": params, "model_config_sha256": digest, "joint_topic": opts.joint_topic,
            "hand_load_topic": opts.hand_load_topic, "wrench_topic": opts.wrench_topic,
            "namespace": opts.namespace, "node_name": opts.node_name, "storage": opts.storage,
            "version": opts.version, "copy_inputs": opts.copy_inputs, "batch": opts.batch,
            "package": __version__}
    text = json.dumps(what, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def complete(job: Job) -> bool:
    """True when the job's outputs were finished by an earlier run (a rerun skips it).

    The output bag is complete when it sits under its final name: the writer renames it into
    place only once closed. A bag folder must hold its ``metadata.yaml`` (written last).
    """
    out = job.output
    done = (out / "metadata.yaml").is_file() if out.is_dir() else out.is_file() and out.suffix in (".mcap", ".db3")
    return done and (job.csv is None or job.csv.is_file())


# -- the summary table -------------------------------------------------------------------------
def read_summary(path) -> dict:
    """output path -> BagResult of an existing summary.csv ({} when absent or unreadable)."""
    path = Path(path)
    try:
        with open(path, encoding="utf-8", newline="") as fh:
            return {row["output"]: BagResult.from_row(row) for row in csv.DictReader(fh) if row.get("output")}
    except (OSError, csv.Error, KeyError, UnicodeDecodeError):
        return {}


def write_summary(path, results) -> Path:
    """Write the rows of ``results`` to ``path`` (complete or not at all: temporary file, then rename)."""
    from .errors import OutputError
    from .writer import describe_os_error

    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.part")
    try:
        with open(tmp, "w", encoding="utf-8", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=SUMMARY_COLUMNS)
            w.writeheader()
            for r in results:
                w.writerow(r.row())
        os.replace(tmp, path)
    except OSError as err:
        tmp.unlink(missing_ok=True)
        raise OutputError(describe_os_error(err, path)) from err
    return path


# -- engines -----------------------------------------------------------------------------------
def require_dask():
    """Import dask.distributed, or raise ArchiveError saying how to install it."""
    try:
        import distributed  # noqa: PLC0415
    except ImportError as err:
        raise ArchiveError(f"the dask engine needs dask.distributed, which is not installed ({err}): "
                           f"{INSTALL_HINT}") from err
    return distributed


class ModelPlugin(_WorkerPlugin):
    """Dask worker plugin: builds the model of the run's settings when a worker starts or joins."""

    name = "shoulder-ros-model"
    idempotent = False

    def __init__(self, options: ProcessOptions):
        self.options = options

    def setup(self, worker):
        import rosbags.rosbag2  # noqa: F401 - loaded once here, not in the first bag's time
        import rosbags.rosbag2.storage_mcap  # noqa: F401

        from .. import outputs  # noqa: F401
        from ..codec import typestore
        from ..model import stream  # noqa: F401

        worker_model(self.options)
        typestore()


def local_cluster(workers: int):
    """A Dask LocalCluster of ``workers`` processes of one thread each, on the loopback interface.

    No dashboard (its HTTP routes on a free loopback port, not 8787, which another cluster may
    hold); worker logs below ERROR are silenced.
    """
    require_dask()
    from distributed import LocalCluster

    return LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                        dashboard_address=None, scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
                        silence_logs=logging.ERROR)


def _dask_task(job: Job, options: ProcessOptions) -> BagResult:
    return run_bag(job, options)


def _check_address(address) -> str:
    from ..model.validation import quote

    if not isinstance(address, str) or not address.strip():
        raise ValueError(f"--scheduler must be a scheduler address such as tcp://HOST:8786, got {quote(address)}")
    address = address.strip()
    proto, sep, rest = address.partition("://")
    if sep and proto not in ("tcp", "tls", "ucx", "inproc", "ws", "wss"):
        raise ValueError(f"--scheduler {address}: unknown protocol {proto!r} (expected tcp://HOST:PORT)")
    hostport = rest if sep else address
    host, colon, port = hostport.rpartition(":")
    if proto != "inproc" and (not colon or not host or not port.isdigit() or not 0 < int(port) < 65536):
        raise ValueError(f"--scheduler {address}: expected tcp://HOST:PORT, e.g. tcp://10.0.0.5:8786")
    return address


def connect(address: str, timeout_s: float = CONNECT_TIMEOUT_S):
    """A dask Client of the scheduler at ``address``, or ArchiveError naming the address."""
    require_dask()
    from distributed import Client

    address = _check_address(address)
    try:
        return Client(address, timeout=timeout_s, set_as_default=False)
    except (OSError, TimeoutError) as err:
        raise ArchiveError(f"cannot reach the Dask scheduler at {address} within {timeout_s:g} s ({err}); "
                           "is `dask scheduler` running there, and the port open?") from err


def _by_size(jobs):
    """Largest inputs first: the long bags start early and the short ones fill in (less idle tail)."""
    def size(job):
        p = job.input
        try:
            return p.stat().st_size if p.is_file() else sum(f.stat().st_size for f in p.iterdir() if f.is_file())
        except OSError:
            return 0

    return sorted(jobs, key=size, reverse=True)


def _run_local(jobs, options, workers, on_done, should_stop):
    from .process import process_jobs

    return process_jobs(jobs, options, workers=workers, on_done=on_done, should_stop=should_stop)


def _run_dask(jobs, options, workers, scheduler, timeout_s, on_done, on_start):
    require_dask()
    from distributed import as_completed

    cluster = client = None
    results = []
    try:
        if scheduler is None:
            n = max(1, min(workers or os.cpu_count() or 1, len(jobs)))
            cluster = local_cluster(n)
            from distributed import Client

            client = Client(cluster, set_as_default=False)
        else:
            client = connect(scheduler, timeout_s)
        if on_start is not None:
            on_start(client)
        client.register_plugin(ModelPlugin(options))
        futures = {}
        for job in _by_size(jobs):
            fut = client.submit(_dask_task, job, options, key=f"bag-process-{job.input.name}-{os.urandom(4).hex()}",
                                pure=False)
            futures[fut] = job
        for fut in as_completed(list(futures), loop=client.loop):
            job = futures[fut]
            try:
                result = fut.result()
            except Exception as err:  # noqa: BLE001 - the task itself never raises: its workers died
                result = BagResult.failed(job, f"its workers died while processing it ({type(err).__name__}: {err})")
            results.append(result)
            on_done(result)
    finally:
        if client is not None:
            if cluster is None:  # a cluster that outlives the run: its later workers need no model of ours
                with contextlib.suppress(Exception):
                    client.unregister_worker_plugin(ModelPlugin.name)
            client.close()
        if cluster is not None:
            cluster.close()
    return results


def run_archive(jobs, options: ProcessOptions, *, engine: str = "local", workers: int | None = None,
                scheduler: str | None = None, connect_timeout_s: float = CONNECT_TIMEOUT_S, overwrite=None,
                summary: Path | None = None, on_done=None, on_start=None, should_stop=None) -> list[BagResult]:
    """Process the bags of ``jobs`` (one task each) and write their summary table.

    ``engine``: ``local`` (worker processes of this machine) or ``dask`` (a LocalCluster of
    ``workers`` processes, or the existing cluster of ``scheduler``). ``overwrite`` (default:
    the options') redoes bags whose outputs are complete; otherwise they are skipped.
    ``summary``: where the table goes (None: none). ``on_done(result)`` is called as each bag
    ends (skipped ones first); ``on_start(client)`` with the Dask client once connected.
    ``should_stop()`` is polled by the local engine while it waits (a true value stops it like
    Ctrl-C). Returns one :class:`BagResult` per job, in job order. Raises :class:`ArchiveError` when
    the engine cannot start (nothing processed) and KeyboardInterrupt on Ctrl-C (the unfinished
    bags leave nothing; on a local engine their temporary folders are removed).
    """
    from .writer import remove_stale_partials

    if engine not in ENGINES:
        raise ValueError(f"engine must be one of {', '.join(ENGINES)}, got {engine!r}")
    if scheduler is not None and engine != "dask":
        raise ValueError("--scheduler needs --engine dask")
    if not (isinstance(connect_timeout_s, (int, float)) and math.isfinite(connect_timeout_s)
            and 0 < connect_timeout_s <= 3600):
        raise ValueError(f"--connect-timeout must be a positive number of seconds, got {connect_timeout_s!r}")
    if engine == "dask":
        require_dask()
        if scheduler is not None:
            _check_address(scheduler)
    options = options.validated()
    overwrite = options.overwrite if overwrite is None else bool(overwrite)
    # absolute paths: the workers of a cluster do not share this process's working folder
    jobs = [Job(j.input.absolute(), j.output.absolute(), None if j.csv is None else j.csv.absolute()) for j in jobs]
    previous = read_summary(summary) if summary is not None else {}
    key = settings_key(options)
    by_output = {}  # the results so far, also for the table of an interrupted run
    notify = on_done or (lambda result: None)
    last_write = [time.monotonic()]

    def on_done(result):
        if result.status == "ok":
            result = dataclasses.replace(result, settings=key)
        by_output[Path(result.output)] = result
        notify(result)
        if summary is not None and time.monotonic() - last_write[0] >= SUMMARY_EVERY_S:
            # a client killed outright (no finally) still leaves the table of the bags done
            with contextlib.suppress(BagError):
                write_summary(summary, [by_output[j.output] for j in jobs if j.output in by_output])
            last_write[0] = time.monotonic()

    todo = []
    for job in jobs:
        job.output.parent.mkdir(parents=True, exist_ok=True)
        if job.csv is not None:
            job.csv.parent.mkdir(parents=True, exist_ok=True)
        if not overwrite and complete(job):
            old = previous.get(str(job.output))
            if old is not None and old.settings is not None and old.settings != key:
                # the outputs on disk are another run's: said, kept, and still recorded as theirs
                on_done(dataclasses.replace(BagResult.failed(
                    job, f"its outputs in {job.output} were made with other settings (settings {old.settings}, "
                         f"this run {key}): --overwrite to redo them with these"), settings=old.settings))
                continue
            res = dataclasses.replace(old, status="skipped", error=None) if old is not None and old.status != \
                "failed" else BagResult(str(job.input), str(job.output), None if job.csv is None else str(job.csv),
                                        status="skipped", settings=None if old is None else old.settings)
            on_done(res)
        else:
            todo.append(job)
    # what is under the name of an unfinished bag is not a finished output (e.g. the bag renamed into
    # place, its table not yet, when the run was killed): it is redone whole
    run_opts = dataclasses.replace(options, overwrite=True)
    local_paths = {j.output.parent for j in jobs} | {j.csv.parent for j in jobs if j.csv is not None}

    def finish(quiet: bool):
        for folder in local_paths:  # of killed workers of this machine (those of others are kept)
            remove_stale_partials(folder)
        if summary is not None and by_output:
            try:
                write_summary(summary, [by_output[j.output] for j in jobs if j.output in by_output])
            except BagError:
                if not quiet:
                    raise

    try:
        if todo:
            if engine == "local":
                _run_local(todo, run_opts, workers, on_done, should_stop)
            else:
                _run_dask(todo, run_opts, workers, scheduler, connect_timeout_s, on_done, on_start)
    except BaseException:
        finish(quiet=True)  # the table of the bags that ended; the error that stopped the run is raised
        raise
    finish(quiet=False)
    return [by_output[j.output] for j in jobs]
