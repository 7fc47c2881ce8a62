"""The process that writes a bag for :class:`~shoulder_ros.bag.writer.ProcessBagWriter`.

Run as a script by its path (``python writer_process.py FD PATH STORAGE VERSION``), so that it
imports rosbags and nothing of this package: the process starts in a fraction of the time an
import of the package takes. FD is the descriptor of its end of a
:func:`multiprocessing.connection.Pipe`, on which it receives:

* ``("t", topic, msgtype, msgdef, digest, qos)``: a connection (numbered in the order added);
* ``("b", [(connection number, log time, bytes), ...])``: messages to write, in order;
* ``("c",)``: close the bag, answered ``("closed", None)``;
* ``("a",)``: abort (the bag is left incomplete).

Any failure is answered ``("error", exception)`` and aborts the bag; so does the end of the
parent (end of file on the pipe). Ctrl-C is left to the parent, which aborts this process.
"""

from __future__ import annotations

import contextlib
import signal
import sys
from multiprocessing.connection import Connection
from pathlib import Path


def serve(conn, path: str, storage: str, version: int) -> None:
    """Write the bag ``path`` from the messages of ``conn`` until close, abort or end of file."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    writer = None
    try:
        writer = Writer(Path(path), version=version,
                        storage_plugin=StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3)
        writer.open()
        conns = []
        while True:
            try:
                msg = conn.recv()
            except EOFError:  # the parent is gone
                break
            kind = msg[0]
            if kind == "b":
                write = writer.write
                for i, log_ns, raw in msg[1]:
                    write(conns[i], log_ns, raw)
            elif kind == "t":
                _, topic, msgtype, msgdef, digest, qos = msg
                conns.append(writer.add_connection(topic, msgtype, msgdef=msgdef, rihs01=digest,
                                                   offered_qos_profiles=qos))
            elif kind == "c":
                w, writer = writer, None
                w.close()
                conn.send(("closed", None))
                return
            else:  # "a"
                break
    except BaseException as err:  # noqa: BLE001 - every failure goes to the parent
        try:
            conn.send(("error", err))
        except Exception:  # noqa: BLE001 - an exception that does not pickle: its text
            with contextlib.suppress(Exception):
                conn.send(("error", RuntimeError(f"{type(err).__name__}: {err}")))
    finally:
        if writer is not None:
            with contextlib.suppress(Exception):
                writer.abort()
        conn.close()


def main(argv) -> int:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent stops the run (and aborts this one)
    fd, path, storage, version = argv
    serve(Connection(int(fd)), path, storage, int(version))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
