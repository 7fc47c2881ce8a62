"""sensor_msgs/JointState straight from its CDR bytes: stamp, names, positions, velocities.

The fields ``bag process`` reads of every sample, decoded with ``struct`` from the little-endian
CDR that rosbag2 records (positions and velocities as tuples of floats), a fraction of the cost
of rosbags' message objects.
Anything else (big-endian data, a length that runs past the end, bytes left over, a name that
is not UTF-8) returns None, and the caller decodes those bytes with rosbags, which then decodes
them or says why not: the values are rosbags' own either way (tested on random messages).
"""

from __future__ import annotations

import struct

__all__ = ["decode_joint_state"]

_U32 = struct.Struct("<I")
_STAMP = struct.Struct("<iI")
_CDR_LE = b"\x00\x01"
_F64: dict = {}  # float64 sequences by length


def _f64s(raw, pos: int, end: int):
    """(tuple of floats, next position) of a float64 sequence at ``pos`` (payload offsets from 4), or None."""
    pos += -(pos - 4) % 4
    if pos + 4 > end:
        return None
    (n,) = _U32.unpack_from(raw, pos)
    pos += 4
    if n:
        pos += -(pos - 4) % 8
    stop = pos + 8 * n
    if stop > end:
        return None
    f = _F64.get(n)
    if f is None:
        f = _F64[n] = struct.Struct(f"<{n}d")
    return f.unpack_from(raw, pos), stop


class _Layout:
    """The byte layout of the last message decoded: the bytes from frame_id to the first array
    (frame and names) and one struct reading the three arrays with their lengths."""

    __slots__ = ("size", "block", "names", "arrays", "n")

    def __init__(self, raw, start: int, names, lengths):
        self.size = len(raw)
        self.block = bytes(raw[12:start])
        self.names = tuple(names)
        fmt, pos = "<", start
        for n in lengths:  # as _f64s walks them
            pad = -(pos - 4) % 4
            pos += pad + 4
            fmt += "x" * pad + "I"
            if n:
                pad = -(pos - 4) % 8
                fmt += "x" * pad + f"{n}d"
                pos += pad + 8 * n
        self.arrays = struct.Struct(fmt)
        self.n = tuple(lengths)


_LAST = [None]  # the _Layout of the last message (a recording keeps its names and lengths)


def decode_joint_state(raw):
    """(stamp_ns, names, position, velocity) of JointState CDR bytes, or None (decode with rosbags).

    A message with the frame, names and array lengths of the one before and of its size is read
    with one struct call from where its arrays start (the same values as the full walk).
    """
    lay = _LAST[0]
    if lay is not None and len(raw) == lay.size:
        block = lay.block
        start = 12 + len(block)
        if raw[12:start] == block and raw[:2] == _CDR_LE:
            v = lay.arrays.unpack_from(raw, start)
            n1, n2, n3 = lay.n
            if v[0] == n1 and v[n1 + 1] == n2 and v[n1 + n2 + 2] == n3:
                sec, nsec = _STAMP.unpack_from(raw, 4)
                return sec * 1_000_000_000 + nsec, list(lay.names), v[1:n1 + 1], v[n1 + 2:n1 + n2 + 2]
    got = _decode(raw)
    if got is not None:
        _LAST[0] = _Layout(raw, *got[1])
        return got[0]
    return None


def _decode(raw):
    """((stamp_ns, names, position, velocity), (start of the arrays, names, their lengths)), or None."""
    try:
        if bytes(raw[:2]) != _CDR_LE:
            return None
        end = len(raw)
        sec, nsec = _STAMP.unpack_from(raw, 4)
        (n,) = _U32.unpack_from(raw, 12)  # frame_id: read (as rosbags does) though not used
        pos = 16 + n
        if n == 0 or pos > end or raw[pos - 1] != 0:
            return None
        bytes(raw[16:pos - 1]).decode("utf-8")
        pos += -(pos - 4) % 4
        (count,) = _U32.unpack_from(raw, pos)
        pos += 4
        names = []
        for _ in range(count):
            pos += -(pos - 4) % 4
            (n,) = _U32.unpack_from(raw, pos)
            pos += 4
            if n == 0 or pos + n > end or raw[pos + n - 1] != 0:
                return None
            names.append(bytes(raw[pos:pos + n - 1]).decode("utf-8"))
            pos += n
        arrays = []
        start = pos
        for _ in range(3):  # position, velocity, effort
            got = _f64s(raw, pos, end)
            if got is None:
                return None
            a, pos = got
            arrays.append(a)
        if end - pos > 3:  # at most the padding of the last element
            return None
    except (struct.error, UnicodeDecodeError, ValueError, IndexError):
        return None
    return (sec * 1_000_000_000 + nsec, names, arrays[0], arrays[1]), (start, names, [len(a) for a in arrays])
