"""Writing bags with rosbags, and outputs that appear only when complete.

:class:`AtomicOutput` gives a temporary path in a hidden folder next to the final output; the
output is moved into place with one rename when :meth:`AtomicOutput.commit` is called, and the
temporary folder is removed whatever happens (error, Ctrl-C). So a run that does not finish
leaves nothing under the output path, and an existing output replaced with ``overwrite`` stays
intact until the new one is complete. A run killed outright (SIGKILL, power loss) cannot clean
up: its temporary folder carries its process id and the next run writing there removes it.
"""

from __future__ import annotations

import contextlib
import errno
import os
import shutil
import tempfile
from collections import Counter
from pathlib import Path

from ..model.validation import quote
from .errors import OutputError
from .mcap_records import takes_messages, write_messages

__all__ = ["AtomicOutput", "BagWriter", "STORAGES", "VERSIONS", "reliable_qos", "TEMP_PREFIX", "remove_stale_partials"]

STORAGES = ("mcap", "sqlite3")
VERSIONS = (8, 9)
#: name prefix of the temporary folders next to an output (removed when a run ends)
TEMP_PREFIX = ".shoulder-stability-partial-"


def describe_os_error(err: OSError, path) -> str:
    if err.errno == errno.ENOSPC:
        return f"no space left on the device writing {path}"
    if err.errno in (errno.EACCES, errno.EPERM):
        return f"permission denied writing {path}"
    if err.errno == errno.EROFS:
        return f"{path} is on a read-only file system"
    return f"cannot write {path}: {err.strerror or err}"


def host_token() -> str:
    """``h`` and 8 hex digits naming this machine in temporary folder names (``h`` + sha1 of the host name)."""
    import hashlib
    import socket

    return "h" + hashlib.sha1(socket.gethostname().encode("utf-8", "replace")).hexdigest()[:8]


def remove_stale_partials(folder) -> list:
    """Remove temporary folders left in ``folder`` by runs that were killed (their process is gone).

    The folders are named ``TEMP_PREFIX<pid>-<host token>-...``; one whose process still runs is
    kept, and so is one of another machine (a worker of a cluster writing to the same shared
    folder: its process id means nothing here). Returns the removed paths.
    """
    removed = []
    try:
        entries = list(Path(folder).glob(TEMP_PREFIX + "*"))
    except OSError:
        return removed
    here = host_token()
    for entry in entries:
        parts = entry.name[len(TEMP_PREFIX):].split("-")
        pid_text = parts[0]
        if not pid_text.isdigit() or not entry.is_dir():
            continue
        if len(parts) >= 3 and len(parts[1]) == 9 and parts[1].startswith("h") and parts[1] != here:
            continue  # written by another machine
        pid = int(pid_text)
        try:
            os.kill(pid, 0)
            continue  # that run is still going
        except ProcessLookupError:
            pass
        except PermissionError:
            continue  # another user's live process
        shutil.rmtree(entry, ignore_errors=True)
        removed.append(entry)
    return removed


class AtomicOutput:
    """A temporary location for ``final`` (a file or a folder), moved into place on commit.

    Use as a context manager: on leaving, the temporary folder is removed; if :meth:`commit`
    was not called (error, interruption) ``final`` is untouched.
    """

    def __init__(self, final, *, overwrite: bool = False):
        self.final = Path(final)
        self.overwrite = bool(overwrite)
        self._tmpdir: Path | None = None
        self.committed = False

    def check(self):
        """Raise :class:`OutputError` when ``final`` exists and may not be overwritten."""
        if (self.final.exists() or self.final.is_symlink()) and not self.overwrite:
            raise OutputError(f"output {self.final} exists already (use --overwrite to replace it)")
        parent = self.final.parent
        if not parent.is_dir():
            raise OutputError(f"cannot write {self.final}: folder {parent} does not exist")

    def __enter__(self) -> "AtomicOutput":
        self.check()
        remove_stale_partials(self.final.parent)
        try:
            self._tmpdir = Path(tempfile.mkdtemp(prefix=f"{TEMP_PREFIX}{os.getpid()}-{host_token()}-",
                                              dir=self.final.parent))
        except OSError as err:
            raise OutputError(describe_os_error(err, self.final)) from err
        return self

    @property
    def path(self) -> Path:
        """Where to write: a path (not yet existing) with the final name, in the temporary folder."""
        if self._tmpdir is None:
            raise RuntimeError("AtomicOutput is not open")
        return self._tmpdir / self.final.name

    def commit(self):
        """Move the completed output into place (replacing the old one if ``overwrite``)."""
        if self._tmpdir is None or not (self.path.exists()):
            raise RuntimeError("nothing to commit")
        old = None
        try:
            if self.final.exists() or self.final.is_symlink():
                if not self.overwrite:
                    raise OutputError(f"output {self.final} exists already (use --overwrite to replace it)")
                old = self._tmpdir / (".previous-" + self.final.name)
                os.replace(self.final, old)
            os.replace(self.path, self.final)
        except OSError as err:
            if old is not None and old.exists() and not self.final.exists():
                with contextlib.suppress(OSError):
                    os.replace(old, self.final)  # put the previous output back
            raise OutputError(describe_os_error(err, self.final)) from err
        self.committed = True

    def __exit__(self, *exc):
        if self._tmpdir is not None:
            shutil.rmtree(self._tmpdir, ignore_errors=True)
            self._tmpdir = None
        return False


def reliable_qos(depth: int = 10):
    """rosbags Qos of a reliable, volatile, keep-last publisher (the node's outputs)."""
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

    zero = QosTime(0, 0)
    return Qos(QosHistory.KEEP_LAST, depth, QosReliability.RELIABLE, QosDurability.VOLATILE, zero, zero,
               QosLiveliness.AUTOMATIC, zero, False)


class BagWriter:
    """A rosbags writer keyed by topic: ``add_topic`` once, then ``write(topic, log_ns, raw)``.

    A connection is named by its topic, or by the ``key`` given to ``add_topic`` (for a topic
    that carries several types). Counts the messages written per topic. ``storage`` is ``mcap``
    or ``sqlite3``, ``version`` the rosbag2 metadata version (8: readable by rosbag2 of ROS 2
    Jazzy; 9: Kilted and later). ``shown_as``: the path error messages name (the final output
    when ``path`` is a temporary location).

    ``flush_interval_s`` (mcap only): close the open chunk and hand it to the operating system at
    least this often while messages arrive (and on :meth:`flush_if_due`), so that a writer killed
    outright (SIGKILL, a crash) leaves every chunk but the last interval's complete and readable
    (:mod:`shoulder_ros.bag.recover`). None: rosbags' own chunking (1 MiB), for outputs that are
    only used once closed.
    """

    def __init__(self, path, *, storage: str = "mcap", version: int = 8, store=None, shown_as=None,
                 flush_interval_s: float | None = None):
        from rosbags.rosbag2 import StoragePlugin, Writer

        if storage not in STORAGES:
            raise ValueError(f"storage must be one of {', '.join(STORAGES)}, got {quote(storage)}")
        if version not in VERSIONS:
            raise ValueError(f"bag version must be 8 or 9, got {quote(version)}")
        plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
        self.path = Path(path)
        self.shown_as = Path(shown_as) if shown_as is not None else self.path  # the path errors name
        self._writer = Writer(self.path, version=version, storage_plugin=plugin)
        self._store = store
        self._connections: dict[str, object] = {}
        self.counts: dict[str, int] = {}
        self.types: dict[str, str] = {}
        if flush_interval_s is not None and not (isinstance(flush_interval_s, (int, float)) and
                                                 not isinstance(flush_interval_s, bool) and
                                                 0.0 < flush_interval_s <= 3600.0):
            raise ValueError(f"flush interval must be a positive number of seconds, got {quote(flush_interval_s)}")
        self.flush_interval_s = None if flush_interval_s is None or storage != "mcap" else float(flush_interval_s)
        self._last_flush = None
        self._fast = False  # mcap records written by write_messages (from open)
        self.flushes = 0

    def open(self) -> "BagWriter":
        import time

        try:
            self._writer.open()
        except OSError as err:
            raise OutputError(describe_os_error(err, self.shown_as)) from err
        self._fast = takes_messages(self._writer)
        self._last_flush = time.monotonic()
        return self

    def flush(self) -> None:
        """Close the open mcap chunk (if it holds messages) and write it out to the operating system."""
        import time

        storage = getattr(self._writer, "storage", None)
        chunk = getattr(storage, "chunk", None)
        self._last_flush = time.monotonic()
        if chunk is None or not chunk.msgs:
            return
        try:
            storage.close_chunk()
            storage.bio.flush()
        except OSError as err:
            raise OutputError(describe_os_error(err, self.shown_as)) from err
        self.flushes += 1

    def flush_if_due(self) -> None:
        """:meth:`flush` when ``flush_interval_s`` has passed since the last one."""
        if self.flush_interval_s is None or self._last_flush is None:
            return
        import time

        if time.monotonic() - self._last_flush >= self.flush_interval_s:
            self.flush()

    def __enter__(self) -> "BagWriter":
        return self.open()

    def __exit__(self, exc_type, exc, tb):
        if exc_type is None:
            self.close()
        else:
            self.abort()
        return False

    def has_topic(self, key) -> bool:
        return key in self._connections

    def add_topic(self, topic: str, msgtype: str, *, msgdef: str | None = None, digest: str | None = None,
                  qos=(), key=None):
        """Register a topic; ``msgdef``/``digest`` default to the type store's definition."""
        key = topic if key is None else key
        if key in self._connections:
            raise ValueError(f"topic {key} added twice")
        msgdef, digest = _definition(self._store, msgtype, msgdef, digest)  # unknown type: what the input had
        conn = self._writer.add_connection(topic, msgtype, msgdef=msgdef, rihs01=digest,
                                           offered_qos_profiles=list(qos))
        self._connections[key] = conn
        self.counts.setdefault(topic, 0)
        self.types.setdefault(topic, msgtype)
        return conn

    def write(self, key, log_ns: int, raw) -> None:
        """Write raw CDR bytes on the connection named ``key`` (its topic, or the key given)."""
        conn = self._connections[key]
        self._put(((conn, int(log_ns), raw),))
        self.counts[conn.topic] += 1

    def write_many(self, items) -> None:
        """Write ``items``, (key, log time [ns], raw CDR bytes), in order: the bag :meth:`write`
        gives called on each, in one pass (an mcap bag's records are joined and written once
        per chunk, :func:`~shoulder_ros.bag.mcap_records.write_messages`)."""
        conns = self._connections
        items = items if isinstance(items, (list, tuple)) else list(items)
        self._put([(conns[key], int(log_ns), raw) for key, log_ns, raw in items])
        for key, n in Counter([key for key, _, _ in items]).items():
            self.counts[conns[key].topic] += n

    def _put(self, todo) -> None:
        """(connection, log time, bytes) in order into the bag; an OSError as OutputError."""
        try:
            if self._fast:
                write_messages(self._writer, todo)
            else:
                for conn, log_ns, raw in todo:
                    self._writer.write(conn, log_ns, raw)
        except OSError as err:
            raise OutputError(describe_os_error(err, self.shown_as)) from err
        if self.flush_interval_s is not None:
            self.flush_if_due()

    def close(self) -> None:
        try:
            self._writer.close()
        except OSError as err:
            raise OutputError(describe_os_error(err, self.shown_as)) from err

    def abort(self) -> None:
        with contextlib.suppress(Exception):
            self._writer.abort()

    @property
    def total(self) -> int:
        return sum(self.counts.values())


def _definition(store, msgtype: str, msgdef, digest):
    """(msgdef, digest) of a type: the ones given, else the type store's (an unknown type keeps what it has)."""
    if msgdef and digest:
        return msgdef, digest
    if store is None:
        from ..codec import typestore

        store = typestore()
    if msgtype in store.fielddefs:
        return msgdef or store.generate_msgdef(msgtype, ros_version=2)[0], digest or store.hash_rihs01(msgtype)
    return msgdef or "", digest or "RIHS01_" + "0" * 64
