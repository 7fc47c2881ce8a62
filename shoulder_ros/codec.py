"""Message types and CDR (de)serialisation, with rosbags (no ROS import): the bag tools and the node.

The type store holds the ROS 2 Jazzy standard messages of rosbags plus the shoulder_msgs
types, registered from the ``.msg`` text of the package (:mod:`shoulder_ros.interfaces`).
:func:`build` turns the plain nested dictionaries of :mod:`shoulder_ros.outputs` into typed
rosbags messages by walking the store's field definitions: fields missing from the dictionary
take their default (zero, false, empty), unknown keys and wrong lengths are errors naming the
field, so a mismatch between the dictionaries and the message definitions cannot pass unseen.
:func:`serialize` writes the CDR bytes of such a dictionary with a writer compiled once per
type (:func:`cdr_writer`), the very bytes rosbags writes, and falls back to :func:`build` for
anything it does not take as it is. It takes every field of the shoulder_msgs types, sequences of
nested messages (MuscleForces, the group wrenches and loci) included.

Why it is kept (one run on a shared 2-core machine, the default 17-line muscle set, the seven
per-sample topics): 287 us per sample against 1351 us for rosbags' build and serialiser and
608 us for filling rclpy messages (whose serialisation rclpy then adds); ``bag process`` of
3001 samples took 3.9-4.1 s of CPU with it, 5.5-5.9 s without; the live node (with a feeder
and a subscriber in the same process) 0.96-1.14 ms of CPU per sample with it, 1.33-2.03 ms
publishing rclpy messages.

The switch: the environment variable ``SHOULDER_ROS_CDR`` (read once, when this module is
imported) is ``compiled`` (the default: the generated writer) or ``rosbags`` (every message
through :func:`build` and rosbags' serialiser; the live node then publishes rclpy messages, see
:func:`shoulder_ros.node.messages.cdr_serializer`). :func:`use_compiled` reads or changes it
within a process (a node takes it when it creates its publishers). Both give the same bytes.
"""

from __future__ import annotations

import functools
import math
import os
import struct
import weakref
from typing import Any

import numpy as np
from rosbags.interfaces import Nodetype

__all__ = ["typestore", "build", "serialize", "cdr_writer", "deserialize", "plain", "known_type", "ensure_type",
           "MessageBuildError", "use_compiled", "CDR_ENV"]

#: the environment variable of the switch: ``compiled`` (default) or ``rosbags``
CDR_ENV = "SHOULDER_ROS_CDR"
_CDR_CHOICES = ("compiled", "rosbags")


def _compiled_from_env() -> bool:
    value = os.environ.get(CDR_ENV, "").strip() or "compiled"
    if value not in _CDR_CHOICES:
        raise ValueError(f"{CDR_ENV} must be one of {', '.join(_CDR_CHOICES)} (or unset: compiled), got {value!r}")
    return value == "compiled"


_COMPILED = [_compiled_from_env()]  # read once, at import


def use_compiled(flag: bool | None = None) -> bool:
    """Whether :func:`serialize` uses the generated writer; ``flag`` (a bool) changes it. Returns the setting.

    Starts from ``SHOULDER_ROS_CDR`` (see the module docstring); False: rosbags' serialiser only.
    """
    if flag is not None:
        if not isinstance(flag, bool):
            raise ValueError(f"use_compiled takes True, False or None, got {flag!r}")
        _COMPILED[0] = flag
    return _COMPILED[0]

#: numpy dtypes of the numeric ROS base types (arrays of these are numpy arrays in rosbags)
_DTYPES = {
    "bool": np.bool_, "byte": np.uint8, "char": np.uint8, "octet": np.uint8,
    "int8": np.int8, "uint8": np.uint8, "int16": np.int16, "uint16": np.uint16,
    "int32": np.int32, "uint32": np.uint32, "int64": np.int64, "uint64": np.uint64,
    "float32": np.float32, "float64": np.float64,
}
_INTS = {"byte", "char", "octet", "int8", "uint8", "int16", "uint16", "int32", "uint32", "int64", "uint64"}
_FLOATS = {"float32", "float64"}


class MessageBuildError(ValueError):
    """A plain dictionary does not fit the message definition (the message names the field)."""


@functools.lru_cache(maxsize=1)
def typestore():
    """The rosbags type store used by every bag tool: ROS 2 Jazzy types plus shoulder_msgs."""
    from rosbags.typesys import Stores, get_typestore

    from .interfaces import register_rosbags_types

    store = get_typestore(Stores.ROS2_JAZZY)
    register_rosbags_types(store)
    return store


def known_type(typename: str, store=None) -> bool:
    """Whether ``typename`` (``pkg/msg/Name``) is in the type store."""
    store = typestore() if store is None else store
    return typename in store.fielddefs


# -- the builder: one compiled plan per message type and type store ------------------------------
_PLANS: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()  # store -> {typename: _Plan}


class _Plan:
    __slots__ = ("typename", "cls", "fields", "names")

    def __init__(self, typename, cls, fields):
        self.typename = typename
        self.cls = cls
        self.fields = fields  # [(name, convert(value, where, finite), default())]
        self.names = frozenset(name for name, _, _ in fields)


def _plan(store, typename: str, where: str) -> _Plan:
    plans = _PLANS.get(store)
    if plans is None:
        plans = _PLANS[store] = {}
    plan = plans.get(typename)
    if plan is None:
        try:
            _, fielddefs = store.fielddefs[typename]
        except KeyError:
            raise MessageBuildError(f"{where}: unknown message type {typename!r}") from None
        plan = _Plan(typename, store.types[typename],
                     [(name, _converter(node, store), _default_factory(node, store)) for name, node in fielddefs])
        plans[typename] = plan
    return plan


def _scalar(basetype: str):
    """Converter of one value of a base type (strict: a bool is not a number, a float not an int)."""
    if basetype in ("string", "wstring"):
        def conv(v, where, finite):
            if isinstance(v, str):
                return v
            raise MessageBuildError(f"{where} must be a string, got {v!r}")
    elif basetype == "bool":
        def conv(v, where, finite):
            if v is True or v is False:
                return v
            if isinstance(v, np.bool_):
                return bool(v)
            raise MessageBuildError(f"{where} must be a bool, got {v!r}")
    elif basetype in _INTS:
        def conv(v, where, finite):
            if type(v) is int:
                return v
            if isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_)):
                return int(v)
            raise MessageBuildError(f"{where} must be an integer ({basetype}), got {v!r}")
    elif basetype in _FLOATS:
        def conv(v, where, finite):
            if type(v) is not float:
                if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, float, np.integer, np.floating)):
                    raise MessageBuildError(f"{where} must be a number ({basetype}), got {v!r}")
                v = float(v)
            if finite and not math.isfinite(v):
                raise MessageBuildError(f"{where} must be finite, got {v!r}")
            return v
    else:
        def conv(v, where, finite):
            raise MessageBuildError(f"{where}: unsupported base type {basetype!r}")
    return conv


_KINDS = {"bool": "b", "float32": "fiu", "float64": "fiu"}  # accepted numpy kinds; ints: "iu"


def _numeric_array(basetype: str, length: int, fixed: bool):
    dtype = _DTYPES[basetype]
    kinds = _KINDS.get(basetype, "iu")
    is_float = basetype in _FLOATS

    def conv(v, where, finite):
        if isinstance(v, (str, bytes, dict)) or not hasattr(v, "__len__"):
            raise MessageBuildError(f"{where} must be a list, got {type(v).__name__}")
        a = np.asarray(v)
        n = len(v)
        if a.ndim != 1 or (n and a.dtype.kind not in kinds):
            raise MessageBuildError(f"{where} must be a list of {basetype} values, got {list(v)!r:.80}")
        if fixed and n != length:
            raise MessageBuildError(f"{where} must have {length} elements, got {n}")
        if not fixed and length and n > length:
            raise MessageBuildError(f"{where} must have at most {length} elements, got {n}")
        out = np.array(a, dtype=dtype)
        if is_float and finite and n and not np.isfinite(out).all():
            i = int(np.flatnonzero(~np.isfinite(out))[0])
            raise MessageBuildError(f"{where}[{i}] must be finite, got {out[i]!r}")
        return out
    return conv


def _converter(node, store):
    kind, detail = node
    if kind == Nodetype.BASE:
        return _scalar(detail[0])
    if kind == Nodetype.NAME:
        sub = detail

        def conv(v, where, finite):
            if not isinstance(v, dict):
                raise MessageBuildError(f"{where} must be a dict of {sub} fields, got {type(v).__name__}")
            return _build(_plan(store, sub, where), v, where, finite)
        return conv
    (elem_kind, elem_detail), length = detail
    fixed = kind == Nodetype.ARRAY
    if elem_kind == Nodetype.BASE and elem_detail[0] in _DTYPES:
        return _numeric_array(elem_detail[0], length, fixed)
    elem = _converter((elem_kind, elem_detail), store)

    def conv(v, where, finite):
        if isinstance(v, (str, bytes, dict)) or not hasattr(v, "__len__"):
            raise MessageBuildError(f"{where} must be a list, got {type(v).__name__}")
        n = len(v)
        if fixed and n != length:
            raise MessageBuildError(f"{where} must have {length} elements, got {n}")
        if not fixed and length and n > length:
            raise MessageBuildError(f"{where} must have at most {length} elements, got {n}")
        return [elem(item, f"{where}[{i}]", finite) for i, item in enumerate(v)]
    return conv


def _default_factory(node, store):
    kind, detail = node
    if kind == Nodetype.BASE:
        basetype = detail[0]
        value = "" if basetype in ("string", "wstring") else False if basetype == "bool" else \
            0 if basetype in _INTS else 0.0
        return lambda: value
    if kind == Nodetype.NAME:
        return lambda: _build(_plan(store, detail, detail), {}, detail, True)
    (elem_kind, elem_detail), length = detail
    if elem_kind == Nodetype.BASE and elem_detail[0] in _DTYPES:
        dtype = _DTYPES[elem_detail[0]]
        n = length if kind == Nodetype.ARRAY else 0
        return lambda: np.zeros(n, dtype=dtype)
    if kind == Nodetype.ARRAY:
        elem = _default_factory((elem_kind, elem_detail), store)
        return lambda: [elem() for _ in range(length)]
    return list


def _build(plan: _Plan, fields: dict, where: str, finite: bool):
    if not plan.names.issuperset(fields):
        unknown = sorted(set(fields) - plan.names)
        raise MessageBuildError(f"{where}: unknown field(s) {', '.join(map(str, unknown))} of {plan.typename}")
    kwargs = {}
    for name, conv, default in plan.fields:
        if name in fields:
            kwargs[name] = conv(fields[name], f"{where}.{name}", finite)
        else:
            kwargs[name] = default()
    return plan.cls(**kwargs)


def build(typename: str, fields: dict, store=None, where: str | None = None, *, finite: bool = True):
    """The rosbags message ``typename`` filled from a plain nested dictionary.

    Nested messages are dicts, lists of nested messages lists of dicts; numeric arrays may be
    lists or numpy arrays. Missing fields take their defaults. Raises
    :class:`MessageBuildError` naming the field for an unknown key, a wrong type or length, or
    a non-finite float (unless ``finite`` is False: for writing test inputs, never outputs).
    """
    store = typestore() if store is None else store
    where = typename if where is None else where
    plan = _plan(store, typename, where)
    if not isinstance(fields, dict):
        raise MessageBuildError(f"{where} must be a dict, got {type(fields).__name__}")
    return _build(plan, fields, where, finite)


def serialize(typename: str, fields: dict, store=None, *, finite: bool = True) -> bytes:
    """CDR bytes (little endian, as rosbag2 stores them) of a message given as a plain dict.

    Plain Python values (float, int, bool, str, lists, nested dicts) go through a writer
    compiled once per type (:func:`cdr_writer`); anything else (numpy values, a value that
    needs converting, an invalid field) takes the path of :func:`build` and rosbags'
    serialiser, which gives the same bytes or the error naming the field. With the switch
    off (:func:`use_compiled`) every message takes that path.
    """
    store = typestore() if store is None else store
    if _COMPILED[0]:
        try:
            return cdr_writer(typename, store)(fields, finite)
        except _Slow:
            pass
    return bytes(store.serialize_cdr(build(typename, fields, store, finite=finite), typename))


# -- fast CDR writer ---------------------------------------------------------------------------
# Byte for byte what rosbags' serialize_cdr writes for the message build() makes (tests compare
# both): little-endian classic CDR after the 4-byte encapsulation header, each primitive aligned
# to its size (8 at most) relative to the end of the header, strings and sequences prefixed by
# a uint32 (string length including the terminating NUL), no padding after the last field.
#
# The writer of a type is Python source generated once from the type store's field
# definitions: nested messages are inlined, and runs of fixed-size fields whose alignment is
# known when the code is generated are packed by one struct call. A value the fast path does not
# take as it is (not exactly a Python float where a float is expected, a numpy array, a
# non-finite float, an unknown key, a wrong length, an integer out of range) raises _Slow, and
# serialize() then takes the checked path.

_HEADER_LE = b"\x00\x01\x00\x00"
_PAD = tuple(bytes(k) for k in range(8))
_PRIMITIVES = {  # base type -> (struct code, size)
    "bool": ("?", 1), "byte": ("B", 1), "char": ("B", 1), "octet": ("B", 1), "int8": ("b", 1), "uint8": ("B", 1),
    "int16": ("h", 2), "uint16": ("H", 2), "int32": ("i", 4), "uint32": ("I", 4), "int64": ("q", 8),
    "uint64": ("Q", 8), "float32": ("f", 4), "float64": ("d", 8),
}
_WRITERS: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()  # store -> {typename: writer}


class _Slow(Exception):
    """The fast writer does not take this value: use the checked path."""


def cdr_writer(typename: str, store=None):
    """The compiled writer of ``typename``: ``write(fields, finite=True) -> bytes``.

    It raises an internal exception for values it does not take as they are, which
    :func:`serialize` answers with the checked path. Compiled once per type and type store.
    """
    store = typestore() if store is None else store
    writers = _WRITERS.get(store)
    if writers is None:
        writers = _WRITERS[store] = {}
    write = writers.get(typename)
    if write is None:
        if typename not in store.fielddefs:
            raise MessageBuildError(f"{typename}: unknown message type {typename!r}")
        write = writers[typename] = _CdrCodegen(store).compile(typename)
    return write


def _array_struct(cache: dict, code: str, n: int) -> struct.Struct:
    s = cache.get(n)
    if s is None:
        s = cache[n] = struct.Struct(f"<{n}{code}")
    return s


class _CdrCodegen:
    """Generates the source of one type's writer (see the comment above)."""

    def __init__(self, store):
        self.store = store
        self.lines: list[str] = []
        self.ns = {"_Slow": _Slow, "PAD": _PAD, "isfinite": math.isfinite, "bytearray": bytearray,
                   "bytes": bytes, "len": len, "type": type, "float": float, "int": int, "str": str, "dict": dict,
                   "list": list, "tuple": tuple, "_array_struct": _array_struct, "struct": struct}
        self.count = 0
        self.modulus, self.residue = 8, 0  # offset after the header, as far as known: residue mod modulus
        self.pending: list[tuple[str, str]] = []  # (struct codes, expression) of the current fixed run

    # -- helpers --------------------------------------------------------------------------------
    def name(self, prefix: str) -> str:
        self.count += 1
        return f"{prefix}{self.count}"

    def const(self, prefix: str, value) -> str:
        n = self.name(prefix)
        self.ns[n] = value
        return n

    def emit(self, line: str, depth: int):
        self.lines.append("    " * depth + line)

    def flush(self, depth: int):
        if not self.pending:
            return
        fmt = "<" + "".join(c for c, _ in self.pending)
        args = ", ".join(e for _, e in self.pending if e)
        self.emit(f"buf += {self.const('S', struct.Struct(fmt))}.pack({args})", depth)
        self.pending = []

    def align(self, size: int, depth: int):
        """Pad for a value of ``size`` bytes: statically when the offset is known well enough."""
        if size == 1:
            return
        if size <= self.modulus:
            pad = (-self.residue) % size
            if pad:
                self.pending.append(("x" * pad, ""))
                self.residue = (self.residue + pad) % self.modulus
        else:
            self.flush(depth)
            self.emit(f"p = (4 - len(buf)) & {size - 1}", depth)
            self.emit("if p:", depth)
            self.emit("buf += PAD[p]", depth + 1)
            self.modulus, self.residue = size, 0

    def fixed(self, code: str, size: int, expr: str, depth: int):
        self.align(size, depth)
        self.pending.append((code, expr))
        self.residue = (self.residue + size) % self.modulus

    def unknown_offset(self, modulus: int = 1):
        self.modulus, self.residue = modulus, 0

    # -- generation -----------------------------------------------------------------------------
    def compile(self, typename: str):
        self.emit("def write(d, finite=True):", 0)
        self.emit("buf = bytearray(HEADER)", 1)
        self.ns["HEADER"] = _HEADER_LE
        self.emit("try:", 1)
        self.message(typename, "d", 2)
        self.flush(2)
        self.emit("except (struct.error, OverflowError):", 1)
        self.emit("    raise _Slow from None", 1)
        self.emit("return bytes(buf)", 1)
        source = "\n".join(self.lines) + "\n"
        exec(compile(source, f"<cdr writer of {typename}>", "exec"), self.ns)  # noqa: S102 - generated here
        write = self.ns["write"]
        write.source = source
        return write

    def message(self, typename: str, d: str, depth: int):
        fields = self.store.fielddefs[typename][1]
        names = self.const("N", frozenset(name for name, _ in fields))
        self.emit(f"if type({d}) is not dict or not {names}.issuperset({d}):", depth)
        self.emit("    raise _Slow", depth)
        for name, node in fields:
            v = self.name("v")
            default = self.const("D", _default_plain(self.store, node))
            self.emit(f"{v} = {d}.get({name!r}, {default})", depth)
            self.value(node, v, depth)

    def value(self, node, v: str, depth: int):
        kind, detail = node
        if kind == Nodetype.NAME:
            self.message(detail, v, depth)
        elif kind == Nodetype.BASE:
            self.base(detail[0], v, depth)
        else:
            (elem_kind, elem_detail), length = detail
            fixed = kind == Nodetype.ARRAY
            self.emit(f"if (type({v}) is not list and type({v}) is not tuple) or "
                      + (f"len({v}) != {length}:" if fixed else f"len({v}) > {length}:" if length else "False:"),
                      depth)
            self.emit("    raise _Slow", depth)
            if elem_kind == Nodetype.BASE and elem_detail[0] in _PRIMITIVES:
                self.primitive_array(elem_detail[0], v, length if fixed else None, depth)
            else:
                if not fixed:
                    self.fixed("I", 4, f"len({v})", depth)
                self.flush(depth)
                item = self.name("i")
                self.emit(f"for {item} in {v}:", depth)
                self.unknown_offset()
                self.value((elem_kind, elem_detail), item, depth + 1)
                self.flush(depth + 1)
                self.unknown_offset()

    def base(self, basetype: str, v: str, depth: int):
        if basetype == "string":
            b = self.name("b")
            self.emit(f"if type({v}) is not str:", depth)
            self.emit("    raise _Slow", depth)
            self.emit(f"{b} = {v}.encode()", depth)
            self.fixed("I", 4, f"len({b}) + 1", depth)
            self.flush(depth)
            self.emit(f"buf += {b}", depth)
            self.emit("buf += PAD[1]", depth)
            self.unknown_offset()
        elif basetype not in _PRIMITIVES:
            self.emit("raise _Slow", depth)
        else:
            code, size = _PRIMITIVES[basetype]
            self.check_scalar(basetype, v, depth)
            self.fixed(code, size, v, depth)

    def check_scalar(self, basetype: str, v: str, depth: int):
        if basetype in _FLOATS:
            self.emit(f"if type({v}) is not float or (finite and not isfinite({v})):", depth)
        elif basetype == "bool":
            self.emit(f"if {v} is not True and {v} is not False:", depth)
        else:
            self.emit(f"if type({v}) is not int:", depth)
        self.emit("    raise _Slow", depth)

    def primitive_array(self, basetype: str, v: str, length, depth: int):
        code, size = _PRIMITIVES[basetype]
        x = self.name("x")
        self.emit(f"for {x} in {v}:", depth)
        self.check_scalar(basetype, x, depth + 1)
        if length is not None:  # fixed length: part of the current run
            if length:
                self.align(size, depth)
                self.pending.append((f"{length}{code}", f"*{v}"))
                self.residue = (self.residue + size * length) % self.modulus
            return
        self.fixed("I", 4, f"len({v})", depth)
        self.flush(depth)
        self.emit(f"if {v}:", depth)
        if size > 1:
            self.emit(f"    p = (4 - len(buf)) & {size - 1}", depth)
            self.emit("    if p:", depth)
            self.emit("        buf += PAD[p]", depth)
        cache = self.const("C", {})
        self.emit(f"    buf += _array_struct({cache}, {code!r}, len({v})).pack(*{v})", depth)
        self.unknown_offset(min(4, size))


def _default_plain(store, node):
    """The default value of a field as the plain (immutable) value the fast writer takes."""
    kind, detail = node
    if kind == Nodetype.BASE:
        basetype = detail[0]
        return "" if basetype in ("string", "wstring") else False if basetype == "bool" else \
            0 if basetype in _INTS else 0.0
    if kind == Nodetype.NAME:
        return {}
    (elem_kind, elem_detail), length = detail
    if kind == Nodetype.ARRAY:
        return (_default_plain(store, (elem_kind, elem_detail)),) * length
    return ()


def deserialize(raw, typename: str, store=None):
    """The rosbags message of CDR bytes ``raw``."""
    store = typestore() if store is None else store
    return store.deserialize_cdr(raw, typename)


def plain(value: Any) -> Any:
    """Plain nested dict/list form of a rosbags message (numpy values become Python values)."""
    if hasattr(value, "__msgtype__"):
        return {name: plain(getattr(value, name)) for name in value.__dataclass_fields__
                if name != "__msgtype__" and not name.isupper()}
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (list, tuple)):
        return [plain(item) for item in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


def _msg_file(typename: str):
    """The installed ``.msg`` file of ``pkg/msg/Name`` (ament share folders), or None."""
    import os
    import sys
    from pathlib import Path

    parts = typename.split("/")
    if len(parts) != 3:
        return None
    pkg, kind, name = parts
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p] + [sys.prefix]
    for prefix in prefixes:
        candidate = Path(prefix) / "share" / pkg / kind / f"{name}.msg"
        if candidate.is_file():
            return candidate
    return None


def ensure_type(typename: str, store=None) -> bool:
    """Make ``typename`` and the types it uses known to the store, from installed ``.msg`` files.

    Returns False when a definition cannot be found (the type stays unknown).
    """
    from rosbags.typesys import get_types_from_msg

    store = typestore() if store is None else store
    todo, seen = [typename], set()
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        seen.add(name)
        if name in store.fielddefs:
            _, fields = store.fielddefs[name]
        else:
            path = _msg_file(name)
            if path is None:
                return False
            try:
                types = get_types_from_msg(path.read_text(encoding="utf-8"), name)
            except Exception:  # noqa: BLE001 - an unparsable definition is as good as none
                return False
            _, fields = types[name]
            pending = {name: types[name]}
            try:
                store.register(pending)
            except Exception:  # noqa: BLE001 - conflicting definitions already registered
                return False
        for _, (kind, detail) in fields:
            if kind == Nodetype.NAME:
                todo.append(detail)
            elif kind in (Nodetype.ARRAY, Nodetype.SEQUENCE) and detail[0][0] == Nodetype.NAME:
                todo.append(detail[0][1])
    return True
