"""mcap message records written many at a time, for :class:`~shoulder_ros.bag.writer.BagWriter`.

rosbags' mcap writer builds each Message record in its own buffer (about 8-12 us per message
on the 2-vCPU AMD EPYC of docs/performance.md); :func:`write_messages` writes the same bytes,
index entries, chunk boundaries and counts for a run of messages with one join per chunk, and
:func:`_close_chunk` packs a chunk's message index at once. Both follow rosbags 0.11.9 (the
release pinned in requirements/base.txt); :func:`takes_messages` checks that release and the
attributes they use, else the caller writes through rosbags message by message. The tests
compare the files with rosbags' own, byte for byte (test/test_bag_mcap_records.py).
"""

from __future__ import annotations

import functools
import importlib.metadata
import struct

__all__ = ["takes_messages", "write_messages"]

#: an mcap Message record's head: opcode 0x05, record length, channel id, sequence (0, as
#: rosbags writes it), log time, publish time (the log time again); the data follows
_MESSAGE_HEAD = struct.Struct("<BQHIQQ")
#: rosbags closes the open chunk once it holds more than this many bytes
_CHUNK_LIMIT = 2**20


#: the rosbags release whose mcap bytes these functions write
ROSBAGS_RELEASE = "0.11.9"


@functools.lru_cache(maxsize=1)
def _rosbags_release() -> str | None:
    try:
        return importlib.metadata.version("rosbags")
    except importlib.metadata.PackageNotFoundError:
        return None


def takes_messages(writer) -> bool:
    """Whether :func:`write_messages` can write for ``writer``, an open rosbags Writer: rosbags is
    the release these functions follow, its storage is rosbags' mcap writer with the attributes
    they use, without compression."""
    if _rosbags_release() != ROSBAGS_RELEASE:
        return False
    storage = getattr(writer, "storage", None)
    mode = getattr(writer, "compression_mode", None)
    chunk = getattr(storage, "chunk", None)
    return (type(storage).__name__ == "McapWriter" and getattr(mode, "name", None) == "NONE"
            and all(hasattr(storage, a) for a in ("bio", "chunks", "compressor", "compression", "channel_stats",
                                                   "message_start_time", "message_end_time"))
            and all(hasattr(chunk, a) for a in ("bio", "msgs", "message_start_time", "message_end_time"))
            and all(hasattr(writer, a) for a in ("counts", "min_timestamp", "max_timestamp")))


def write_messages(writer, items) -> None:
    """Write ``items``, (connection, log time [ns], bytes) in order, through ``writer`` (an open
    rosbags Writer for which :func:`takes_messages` holds): the bytes, index entries, chunk
    boundaries and counts its own ``write`` gives message by message, at a fraction of the
    cost (one join and one write per chunk instead of a record buffer per message)."""
    storage = writer.storage
    counts, stats = writer.counts, storage.channel_stats
    head = _MESSAGE_HEAD.pack
    chunk = storage.chunk
    index = chunk.msgs
    pos = chunk.bio.tell()
    parts = []
    put = parts.append
    lo = hi = None
    for conn, ts, data in items:
        if type(data) is not bytes:
            data = bytes(data)
        cid = conn.id
        size = len(data)
        index[cid].append((ts, pos))
        put(head(5, 22 + size, cid, 0, ts, ts))
        put(data)
        pos += 31 + size
        stats[cid] += 1
        counts[cid] += 1
        if lo is None:
            lo = hi = ts
        elif ts < lo:
            lo = ts
        elif ts > hi:
            hi = ts
        if pos > _CHUNK_LIMIT:
            _append(writer, chunk, parts, lo, hi)
            _close_chunk(storage)
            chunk, parts, lo = storage.chunk, [], None
            index, put = chunk.msgs, parts.append
            pos = chunk.bio.tell()
    if parts:
        _append(writer, chunk, parts, lo, hi)


def _append(writer, chunk, parts, lo: int, hi: int) -> None:
    """The records ``parts`` (log times ``lo`` to ``hi``) into the open ``chunk``, and the times kept."""
    storage = writer.storage
    chunk.bio.write(b"".join(parts))
    chunk.message_start_time = min(chunk.message_start_time, lo)
    chunk.message_end_time = max(chunk.message_end_time, hi)
    storage.message_start_time = min(storage.message_start_time, lo)
    storage.message_end_time = max(storage.message_end_time, hi)
    writer.min_timestamp = min(writer.min_timestamp, lo)
    writer.max_timestamp = max(writer.max_timestamp, hi)


def _close_chunk(storage) -> None:
    """rosbags' ``McapWriter.close_chunk`` (release 0.11.9), its per-message index packed at once:
    the Chunk record, one MessageIndex record per channel, the chunk's ChunkIndex kept for the
    summary, and a new empty chunk."""
    from collections import defaultdict
    from io import BytesIO

    chunk = storage.chunk
    data = chunk.bio.getvalue()
    size = len(data)
    compressed = storage.compressor(data)
    comp = storage.compression.encode()
    body = b"".join((struct.pack("<QQQI", chunk.message_start_time, chunk.message_end_time, size, 0),
                     struct.pack("<I", len(comp)), comp, struct.pack("<Q", len(compressed)), compressed))
    bio = storage.bio
    chunk_start = bio.tell()
    bio.write(struct.pack("<BQ", 0x06, len(body)))
    bio.write(body)
    chunk_end = bio.tell()
    offsets = []
    for cid, msgs in chunk.msgs.items():
        offsets.append((cid, bio.tell()))
        flat = [v for pair in msgs for v in pair]
        bio.write(struct.pack(f"<BQHI{len(flat)}Q", 0x07, 6 + 8 * len(flat), cid, 8 * len(flat), *flat))
    index = BytesIO()
    index.write(struct.pack("<QQQQI", chunk.message_start_time, chunk.message_end_time, chunk_start,
                            chunk_end - chunk_start, len(offsets) * 10))
    for cid, offset in offsets:
        index.write(struct.pack("<HQ", cid, offset))
    index.write(struct.pack("<Q", bio.tell() - chunk_end))
    index.write(struct.pack("<I", len(comp)) + comp)
    index.write(struct.pack("<QQ", len(compressed), size))
    storage.chunks.append(index)
    storage.chunk = type(chunk)(2**63 - 1, 0, BytesIO(), defaultdict(list))
