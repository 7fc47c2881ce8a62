"""Reading an mcap file that has no footer (a recording that was killed) or damaged chunks.

An mcap storage file is a sequence of records; the messages live in *chunks*, and every chunk
written by rosbags carries the schema and channel records of the connections added while it
was open, so the complete chunks of a file are self-describing without the summary and the
footer written at close. :func:`scan_mcap` walks the records from the start, checks every
chunk (its lengths, its compression, its checksum when it has one, every record inside it) and
stops at the first record that does not fit in the file: an unfinished chunk at the end of a
killed recording.

A chunk that does not check (bytes flipped, a length that points nowhere) is *damaged*: the
scan notes its index, its byte offset and the reason, and looks for the next chunk record whose
header checks, so that the chunks after the damage are found too. :class:`RecoveredReader`
then reads the complete, undamaged chunks with the interface of :class:`rosbags.rosbag2.Reader`
that the bag tools use (``connections``, ``topics``, ``message_count``, ``start_time``,
``end_time``, ``messages()``), in log-time order. Whether damaged chunks may be skipped is the
caller's choice (``bag process --skip-corrupt``); :meth:`McapScan.describe` says what was found.

rosbags (0.11) reads an mcap file only through its footer and summary: a file without them is
refused ("File end magic is invalid"), and a damaged chunk listed in the summary fails the read
part-way. It has no recovery of its own, hence this scan; the records are those of the mcap
specification that rosbags itself writes (header, schema, channel, message, chunk, message
index, chunk index, statistics, metadata, summary offset, data end, footer).
"""

from __future__ import annotations

import heapq
import struct
import zlib
from dataclasses import dataclass, field
from pathlib import Path

__all__ = ["McapScan", "ChunkEntry", "Damage", "scan_mcap", "RecoveredReader", "MCAP_MAGIC"]

MCAP_MAGIC = b"\x89MCAP0\r\n"
_OP_HEADER, _OP_FOOTER, _OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06
_OP_DATA_END = 0x0F
_KNOWN_OPS = set(range(0x01, 0x10))
_COMPRESSIONS = ("", "zstd", "lz4")
#: a chunk larger than this is not believed (rosbags closes chunks at 1 MiB)
_MAX_CHUNK = 1 << 31


@dataclass(frozen=True)
class Damage:
    """A part of the file that could not be read."""

    offset: int  # byte offset of the record (or of the bytes skipped)
    length: int  # bytes skipped
    chunk: int | None  # index of the chunk among the chunk records found, when it is one
    reason: str

    def text(self) -> str:
        where = f"chunk {self.chunk} at byte {self.offset}" if self.chunk is not None else f"bytes {self.offset}"
        return f"{where} ({self.length} bytes): {self.reason}"


@dataclass
class ChunkEntry:
    index: int
    offset: int  # byte offset of the chunk record
    start_ns: int
    end_ns: int
    counts: dict = field(default_factory=dict)  # channel id -> messages

    @property
    def messages(self) -> int:
        return sum(self.counts.values())


@dataclass
class McapScan:
    """What :func:`scan_mcap` found in one file."""

    path: Path
    size: int
    chunks: list = field(default_factory=list)  # ChunkEntry: complete, checked chunks
    damaged: list = field(default_factory=list)  # Damage
    truncated_at: int | None = None  # offset of the first record that runs past the end of the file
    has_footer: bool = False
    schemas: dict = field(default_factory=dict)  # id -> (name, encoding, data)
    channels: dict = field(default_factory=dict)  # id -> (schema id, topic, encoding, metadata bytes)
    orphans: int = 0  # messages of a channel defined in no readable record (its chunk was damaged)

    @property
    def message_count(self) -> int:
        return sum(c.messages for c in self.chunks)

    @property
    def complete(self) -> bool:
        return self.has_footer and not self.damaged and self.truncated_at is None

    def describe(self) -> str:
        """One line: what was recovered and what was not."""
        parts = [f"{len(self.chunks)} complete chunks ({self.message_count} messages) readable"]
        if self.damaged:
            parts.append(f"{len(self.damaged)} damaged: " + "; ".join(d.text() for d in self.damaged[:3])
                         + ("; ..." if len(self.damaged) > 3 else ""))
        if self.truncated_at is not None:
            parts.append(f"the file ends inside a record at byte {self.truncated_at} "
                         f"({self.size - self.truncated_at} bytes of an unfinished chunk dropped)")
        elif not self.has_footer:
            parts.append("no footer")
        if self.orphans:
            parts.append(f"{self.orphans} messages of connections defined only in damaged chunks dropped")
        return ", ".join(parts)


class _Bad(Exception):
    """A record that does not check."""


def _u16(b, o):
    return struct.unpack_from("<H", b, o)[0]


def _u32(b, o):
    return struct.unpack_from("<I", b, o)[0]


def _u64(b, o):
    return struct.unpack_from("<Q", b, o)[0]


def _string(b, o) -> tuple[str, int]:
    n = _u32(b, o)
    end = o + 4 + n
    if end > len(b):
        raise _Bad(f"string of {n} bytes runs past its record")
    try:
        return bytes(b[o + 4:end]).decode("utf-8"), end
    except UnicodeDecodeError as err:
        raise _Bad("string is not UTF-8") from err


def _bytes(b, o) -> tuple[bytes, int]:
    n = _u32(b, o)
    end = o + 4 + n
    if end > len(b):
        raise _Bad(f"field of {n} bytes runs past its record")
    return bytes(b[o + 4:end]), end


def _schema(body) -> tuple[int, tuple]:
    sid = _u16(body, 0)
    name, o = _string(body, 2)
    enc, o = _string(body, o)
    data, o = _string(body, o)
    return sid, (name, enc, data)


def _channel(body) -> tuple[int, tuple]:
    cid = _u16(body, 0)
    sid = _u16(body, 2)
    topic, o = _string(body, 4)
    enc, o = _string(body, o)
    meta, o = _bytes(body, o)
    return cid, (sid, topic, enc, meta)


def _chunk_header(buf, o, end):
    """(start, end, uncompressed size, crc, compression, data offset, compressed size) of a chunk body."""
    if end - o < 8 + 8 + 8 + 4 + 4 + 8:
        raise _Bad("chunk record too short")
    start_ns, end_ns, usize, crc = struct.unpack_from("<QQQI", buf, o)
    clen = _u32(buf, o + 28)
    if clen > 16:
        raise _Bad(f"compression name of {clen} bytes")
    comp = bytes(buf[o + 32:o + 32 + clen]).decode("ascii", "replace")
    if comp not in _COMPRESSIONS:
        raise _Bad(f"unknown compression {comp!r}")
    p = o + 32 + clen
    csize = _u64(buf, p)
    data = p + 8
    if data + csize != end:
        raise _Bad(f"compressed size {csize} does not fill the chunk record")
    if usize > _MAX_CHUNK or start_ns > end_ns:
        raise _Bad(f"implausible chunk header (size {usize}, times {start_ns}..{end_ns})")
    return start_ns, end_ns, usize, crc, comp, data, csize


def _decompress(data: bytes, comp: str, usize: int, crc: int) -> bytes:
    if comp == "zstd":
        try:
            from compression import zstd  # type: ignore[import-not-found]
        except ImportError:
            from backports import zstd  # type: ignore[import-not-found,no-redef]
        out = zstd.decompress(data)
    elif comp == "lz4":
        from lz4.frame import decompress as lz4_decompress  # type: ignore[import-untyped]

        out = lz4_decompress(data)
    else:
        out = data
    if len(out) != usize:
        raise _Bad(f"chunk holds {len(out)} bytes, its header says {usize}")
    if crc and zlib.crc32(out) != crc:
        raise _Bad("chunk checksum does not match")
    return out


def _inner_records(chunk: bytes):
    """(op, body memoryview) of every record in a decompressed chunk; raises _Bad."""
    view = memoryview(chunk)
    o, n = 0, len(chunk)
    while o < n:
        if n - o < 9:
            raise _Bad("record header cut short inside the chunk")
        op = chunk[o]
        size = _u64(chunk, o + 1)
        if size > n - o - 9:
            raise _Bad(f"record of {size} bytes runs past the end of the chunk")
        if op not in _KNOWN_OPS:
            raise _Bad(f"unknown record type 0x{op:02x} inside the chunk")
        yield op, view[o + 9:o + 9 + size]
        o += 9 + size


def _check_chunk(chunk: bytes, scan: McapScan, entry: ChunkEntry, start_ns: int, end_ns: int):
    """Parse every record of a chunk (definitions into ``scan``, counts into ``entry``)."""
    schemas, channels = {}, {}
    for op, body in _inner_records(chunk):
        if op == _OP_SCHEMA:
            sid, s = _schema(body)
            schemas[sid] = s
        elif op == _OP_CHANNEL:
            cid, c = _channel(body)
            channels[cid] = c
        elif op == _OP_MESSAGE:
            if len(body) < 22:
                raise _Bad(f"message record of {len(body)} bytes")
            cid = _u16(body, 0)
            t = _u64(body, 6)
            if not start_ns <= t <= end_ns:
                raise _Bad(f"message log time {t} outside the chunk's {start_ns}..{end_ns}")
            entry.counts[cid] = entry.counts.get(cid, 0) + 1
        else:
            raise _Bad(f"record type 0x{op:02x} does not belong inside a chunk")
    scan.schemas.update(schemas)
    scan.channels.update(channels)


def _resync(buf: bytes, start: int) -> int | None:
    """Offset of the next chunk record at or after ``start`` whose header checks, or None."""
    o = start
    n = len(buf)
    while True:
        o = buf.find(b"\x06", o)
        if o < 0 or o + 9 > n:
            return None
        size = _u64(buf, o + 1)
        end = o + 9 + size
        if end <= n:
            try:
                _chunk_header(buf, o + 9, end)
                return o
            except (_Bad, struct.error):
                pass
        o += 1


def scan_mcap(path) -> McapScan:
    """Walk an mcap file record by record (see the module docstring); never raises for bad content.

    Raises OSError when the file cannot be read, ValueError when it is not an mcap file at all.
    """
    path = Path(path)
    buf = path.read_bytes()
    scan = McapScan(path=path, size=len(buf))
    if len(buf) < len(MCAP_MAGIC) + 9 or not buf.startswith(MCAP_MAGIC):
        raise ValueError(f"{path} is not an mcap file ({len(buf)} bytes, no mcap magic at the start)")
    o = len(MCAP_MAGIC)
    n = len(buf)
    in_summary = False
    chunk_records = 0
    while o < n:
        if buf[o:] == MCAP_MAGIC and scan.has_footer:
            break
        if n - o < 9:
            scan.truncated_at = o
            break
        op = buf[o]
        size = _u64(buf, o + 1)
        end = o + 9 + size
        if op not in _KNOWN_OPS or end > n:
            nxt = _resync(buf, o + 1)
            if op in _KNOWN_OPS and nxt is None:  # the file ends inside this record: a killed writer
                scan.truncated_at = o
                break
            if nxt is None:
                scan.damaged.append(Damage(o, n - o, None, f"unreadable record type 0x{op:02x}; nothing readable after it"))
                break
            scan.damaged.append(Damage(o, nxt - o, None, f"unreadable bytes (record type 0x{op:02x}, length {size})"))
            o = nxt
            continue
        if op == _OP_CHUNK:
            index = chunk_records
            chunk_records += 1
            try:
                start_ns, end_ns, usize, crc, comp, data, csize = _chunk_header(buf, o + 9, end)
                chunk = _decompress(bytes(buf[data:data + csize]), comp, usize, crc)
                entry = ChunkEntry(index, o, start_ns, end_ns)
                _check_chunk(chunk, scan, entry, start_ns, end_ns)
                if entry.messages:
                    scan.chunks.append(entry)
            except Exception as err:  # noqa: BLE001 - any bad content (struct, decompression, decoding)
                reason = str(err) or type(err).__name__
                nxt = _resync(buf, o + 1)
                skip_to = end if nxt is None or nxt >= end else nxt
                scan.damaged.append(Damage(o, skip_to - o, index, f"corrupt chunk: {reason}"))
                o = skip_to
                continue
        elif op in (_OP_SCHEMA, _OP_CHANNEL):
            try:
                body = memoryview(buf)[o + 9:end]
                if op == _OP_SCHEMA:
                    sid, s = _schema(body)
                    scan.schemas.setdefault(sid, s)
                else:
                    cid, c = _channel(body)
                    scan.channels.setdefault(cid, c)
            except (_Bad, struct.error) as err:
                if not in_summary:
                    scan.damaged.append(Damage(o, end - o, None, f"corrupt definition record: {err}"))
        elif op == _OP_DATA_END:
            in_summary = True
        elif op == _OP_FOOTER:
            scan.has_footer = True
        o = end
    known = set(scan.channels)
    for c in scan.chunks:
        scan.orphans += sum(k for cid, k in c.counts.items() if cid not in known)
    return scan


class _TopicInfo:
    def __init__(self, msgtype, msgcount, connections):
        self.msgtype, self.msgcount, self.connections = msgtype, msgcount, connections


class RecoveredReader:
    """The readable chunks of a scanned mcap file, with the reader interface the bag tools use."""

    def __init__(self, scan: McapScan):
        from rosbags.interfaces import Connection, ConnectionExtRosbag2
        from rosbags.rosbag2.storage_mcap import Schema, get_msgdef, get_qos

        self.scan = scan
        self.path = scan.path
        counts: dict[int, int] = {}
        for c in scan.chunks:
            for cid, k in c.counts.items():
                counts[cid] = counts.get(cid, 0) + k
        self.connections = []
        for cid, (sid, topic, enc, meta) in sorted(scan.channels.items()):
            schema = scan.schemas.get(sid)
            msgtype = schema[0] if schema else "__schemaless__"
            msgdef = get_msgdef(Schema(sid, *schema) if schema else None)
            try:
                qos = get_qos(meta)
            except Exception:  # noqa: BLE001 - unreadable QoS metadata: none
                qos = []
            self.connections.append(Connection(cid, topic, msgtype, msgdef, "", counts.get(cid, 0),
                                               ConnectionExtRosbag2(enc, qos), self))
        self._by_id = {c.id: c for c in self.connections}
        self.message_count = sum(counts.get(c.id, 0) for c in self.connections)
        used = [c for c in scan.chunks if any(cid in self._by_id for cid in c.counts)]
        self.start_time = min((c.start_ns for c in used), default=2**63 - 1)
        self.end_time = max((c.end_ns for c in used), default=-1) + 1 if used else 0
        topics: dict[str, list] = {}
        for c in self.connections:
            topics.setdefault(c.topic, []).append(c)
        self.topics = {t: _TopicInfo(cs[0].msgtype if len({x.msgtype for x in cs}) == 1 else None,
                                     sum(x.msgcount for x in cs), cs) for t, cs in topics.items()}
        self._file = None

    @property
    def duration(self) -> int:
        return max(self.end_time - self.start_time, 0) if self.message_count else 0

    def open(self):
        return self

    def close(self):
        if self._file is not None:
            self._file.close()
            self._file = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False

    def _chunk_messages(self, entry: ChunkEntry, wanted: set, start, stop):
        """(log time, chunk index, position, connection, data) of one chunk, sorted; lazily loaded."""
        yield (entry.start_ns, entry.index, -1, None, None)  # sentinel: orders the chunk without loading it
        if self._file is None:
            self._file = open(self.path, "rb")  # noqa: SIM115 - closed by close()
        f = self._file
        f.seek(entry.offset)
        head = f.read(9)
        size = _u64(head, 1)
        body = f.read(size)
        _, _, usize, crc, comp, data, csize = _chunk_header(body, 0, len(body))
        chunk = _decompress(bytes(body[data:data + csize]), comp, usize, crc)
        out = []
        for k, (op, rec) in enumerate(_inner_records(chunk)):
            if op != _OP_MESSAGE:
                continue
            cid = _u16(rec, 0)
            t = _u64(rec, 6)
            if cid in wanted and (start is None or t >= start) and (stop is None or t < stop):
                out.append((t, entry.index, k, self._by_id[cid], bytes(rec[22:])))
        out.sort(key=lambda m: (m[0], m[2]))
        yield from out

    def messages(self, connections=(), start=None, stop=None):
        """Yield (connection, log time [ns], raw bytes) of the readable chunks in log-time order."""
        wanted = {c.id for c in connections} if connections else set(self._by_id)
        wanted &= set(self._by_id)
        sources = [self._chunk_messages(c, wanted, start, stop) for c in self.scan.chunks
                   if any(cid in wanted for cid in c.counts)
                   and (start is None or c.end_ns >= start) and (stop is None or c.start_ns < stop)]
        for t, _, pos, conn, data in heapq.merge(*sources, key=lambda m: (m[0], m[1], m[2])):
            if pos < 0:
                continue
            yield conn, t, data
