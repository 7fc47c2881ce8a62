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
           "MessageBuildError", "use_compiled", "CDR_ENV", "TemplateWriter", "LearnedWriter", "changing_leaves"]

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
        info = np.iinfo(_DTYPES[basetype])
        lo, hi = int(info.min), int(info.max)

        def conv(v, where, finite):
            if type(v) is not int:
                if not isinstance(v, (int, np.integer)) or isinstance(v, (bool, np.bool_)):
                    raise MessageBuildError(f"{where} must be an integer ({basetype}), got {v!r}")
                v = int(v)
            if not lo <= v <= hi:
                raise MessageBuildError(f"{where} must be an integer in [{lo}, {hi}] ({basetype}), got {v}")
            return v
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
            self.check_scalar(basetype, v, depth)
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
        _emit_scalar_check(self.emit, basetype, v, depth, "finite and not isfinite")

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


# -- template writer: messages of one layout, of which only a few fields change ---------------------
# For messages that keep their strings and sequence lengths from one message to the next (the
# markers of one anatomy and frame), the bytes of a template message are copied and only the
# changing numbers written into them; a changing string must be the last field whose length
# changes (its value moves only the bytes after it, which then depend on their alignment alone).
# Every other value is compared with the template's (==): a message that differs elsewhere, or
# whose changing values are not what the fast writer takes as they are, goes through serialize().

_VAR = object()  # marks a changing leaf in the tree of changing paths


def _emit_scalar_check(emit, basetype: str, v: str, depth: int, not_finite: str):
    """Emit the generated writers' check of one scalar ``v``: leave the fast path (``raise _Slow``)
    unless it has exactly its type (and, for floats, ``not_finite`` of it is false: e.g. ``not
    isfinite``, or ``finite and not isfinite`` where non-finite values may be asked for)."""
    if basetype == "string":
        emit(f"if type({v}) is not str:", depth)
    elif basetype in _FLOATS:
        emit(f"if type({v}) is not float or ({not_finite}({v})):", depth)
    elif basetype == "bool":
        emit(f"if {v} is not True and {v} is not False:", depth)
    else:
        emit(f"if type({v}) is not int:", depth)
    emit("    raise _Slow", depth)


class TemplateWriter:
    """``write(fields) -> bytes``: :func:`serialize` of messages shaped like ``template``, faster.

    ``template``: a plain dict of ``typename`` (as :func:`serialize` takes it); ``variable``: the
    paths (tuples of keys and list indices) of the leaves that change from message to message:
    numbers and bools, and at most one string, which must come after every other changing
    leaf and be the last field of the message whose length changes. :meth:`write` returns the
    bytes :func:`serialize` returns for the same dict: copied from the template with the
    changing values written in when every other value equals the template's (compared with
    ``==``, so an equal value of another type, or -0.0 for 0.0, counts as the template's) and
    the changing values are plain Python values the compiled writer takes as they are (finite
    floats, ints in range, bools, str); through :func:`serialize` otherwise (``slow`` counts
    those). The first ``check`` messages are also serialised and compared byte for byte; a
    difference turns the fast path off (``mismatches``). Raises :class:`MessageBuildError` or
    ValueError for a template that does not fit the type or a layout it cannot learn.
    """

    def __init__(self, typename: str, template: dict, variable, store=None, *, check: int = 1):
        self.typename = typename
        self.store = typestore() if store is None else store
        self.check = int(check)
        self.fast = 0
        self.slow = 0
        self.mismatches = 0
        self.enabled = True
        variable = [tuple(p) for p in variable]
        if len(set(variable)) != len(variable) or not variable:
            raise ValueError(f"{typename}: the changing paths must be distinct and not empty, got {variable!r}")
        tree: dict = {}
        leaves = {}  # path -> base type
        text = None
        for path in variable:
            value = _at(template, path, typename)
            base = _leaf_base(self.store, typename, path)
            if base == "string":
                if text is not None:
                    raise ValueError(f"{typename}: at most one changing string, got {text} and {path}")
                if not isinstance(value, str):
                    raise ValueError(f"{typename} {path}: the template's value must be a str, got {value!r}")
                text = path
            elif base in _PRIMITIVES:
                if base in _FLOATS:
                    if base != "float64" or type(value) is not float:
                        raise ValueError(f"{typename} {path}: a changing float must be a float64 given as a float")
                elif base == "bool":
                    if value is not True and value is not False:
                        raise ValueError(f"{typename} {path}: the template's value must be a bool, got {value!r}")
                elif type(value) is not int:
                    raise ValueError(f"{typename} {path}: the template's value must be an int, got {value!r}")
            else:
                raise ValueError(f"{typename} {path}: unsupported changing field of type {base}")
            leaves[path] = base
            node = tree
            for key in path[:-1]:
                node = node.setdefault(key, {})
                if node is _VAR:
                    raise ValueError(f"{typename}: {path} lies inside another changing path")
            if path[-1] in node:
                raise ValueError(f"{typename}: {path} holds another changing path")
            node[path[-1]] = _VAR
        base = _copy_plain(template)
        if text is not None:
            _put(base, text, "")
        self._base = base
        raw = serialize(typename, base, self.store, finite=True)
        fields = []
        for path in variable:
            if path == text:
                continue
            code, size = _PRIMITIVES[leaves[path]]
            st = struct.Struct("<" + code)
            t_bytes = st.pack(_at(base, path, typename))
            off = None
            for probe in _probes(leaves[path], st, t_bytes):
                d = _copy_plain(base)
                _put(d, path, probe)
                got = serialize(typename, d, self.store, finite=True)
                diff = [i for i in range(min(len(got), len(raw))) if got[i] != raw[i]]
                if len(got) == len(raw) and diff and diff[0] + size - 1 == diff[-1] and \
                        got[diff[0]:diff[0] + size] == st.pack(probe) and len(diff) == size:
                    off = diff[0]
                    break
            if off is None:
                raise ValueError(f"{typename} {path}: its bytes in the message could not be found")
            fields.append((off, code, size, path))
        self._prefix_end = len(raw)
        self._tails: dict = {}
        if text is not None:
            a = _copy_plain(base)
            _put(a, text, "x")
            got = serialize(typename, a, self.store, finite=True)
            diff = [i for i in range(min(len(got), len(raw))) if got[i] != raw[i]]
            off = diff[0] if diff else -1
            if off < 0 or raw[off:off + 4] != b"\x01\x00\x00\x00" or got[off:off + 6] != b"\x02\x00\x00\x00x\x00":
                raise ValueError(f"{typename} {text}: the string's bytes in the message could not be found")
            if any(f[0] >= off for f in fields):
                raise ValueError(f"{typename}: the changing string {text} must come after every changing number")
            self._prefix_end = off
            self._tails[(off + 5) % 8] = raw[off + 5:]  # after an empty string: its length field and NUL
        self._text = text
        self._prefix = raw[:self._prefix_end]
        # runs of adjacent fields, each written by one struct call
        fields.sort()
        runs = []
        for off, code, size, path in fields:
            if runs and runs[-1][0] + runs[-1][1] == off:
                runs[-1][1] += size
                runs[-1][2] += code
                runs[-1][3].append(path)
            else:
                runs.append([off, size, code, [path]])
        self._write = self._compile(template, tree, leaves, runs)
        tries = [template] + [_replaced(template, text, "a" * k) for k in range(1, 9) if text is not None]
        for d in tries:  # the template itself, and texts of every alignment of the bytes after them
            if self._write(d) != serialize(typename, d, self.store):
                raise ValueError(f"{typename}: the template writer does not give the bytes of serialize()")

    def _tail(self, end: int, length: int) -> bytes:
        """The bytes after a string whose NUL ends at ``end`` (``length`` bytes of text): they depend on end % 8."""
        tail = self._tails.get(end % 8)
        if tail is None:
            d = _copy_plain(self._base)
            _put(d, self._text, "a" * length)
            raw = serialize(self.typename, d, self.store, finite=True)
            tail = self._tails[end % 8] = raw[end:]
        return tail

    def _compile(self, template, tree, leaves, runs):
        gen = _TemplateCodegen(template, tree, leaves)
        gen.walk("d", template, tree, (), 2)
        lines = ["def write(d):", "    try:"] + gen.lines
        ns = gen.ns
        ns.update({"_Slow": _Slow, "isfinite": math.isfinite, "bytearray": bytearray, "bytes": bytes,
                   "type": type, "dict": dict, "list": list, "len": len, "PREFIX": self._prefix,
                   "LEN": struct.Struct("<I"), "TAIL": self._tail, "END0": self._prefix_end + 5})
        lines.append("        buf = bytearray(PREFIX)")
        for k, (off, _, codes, paths) in enumerate(runs):
            ns[f"R{k}"] = struct.Struct("<" + codes)
            lines.append(f"        R{k}.pack_into(buf, {off}, {', '.join(gen.local[p] for p in paths)})")
        if self._text is not None:
            t = gen.local[self._text]
            lines += [f"        b = {t}.encode()",
                      "        n = len(b)",
                      "        buf += LEN.pack(n + 1)",
                      "        buf += b",
                      "        buf += b'\\x00'",
                      "        buf += TAIL(END0 + n, n)"]
        lines += ["    except (_Slow, struct.error, OverflowError, UnicodeError, ValueError, TypeError):",
                  "        return None",
                  "    return bytes(buf)"]
        ns["struct"] = struct
        source = "\n".join(lines) + "\n"
        exec(compile(source, f"<template writer of {self.typename}>", "exec"), ns)  # noqa: S102 - generated here
        write = ns["write"]
        write.source = source
        return write

    def write(self, fields) -> bytes:
        """The CDR bytes of ``fields`` (those :func:`serialize` gives)."""
        raw = self._write(fields) if self.enabled else None
        if raw is None:
            self.slow += 1
            return serialize(self.typename, fields, self.store)
        self.fast += 1
        if self.check > 0:
            self.check -= 1
            if raw != serialize(self.typename, fields, self.store):
                self.mismatches += 1
                self.enabled = False
                return serialize(self.typename, fields, self.store)
        return raw

    __call__ = write


def changing_leaves(fields, path=()) -> list:
    """The paths (keys and list indices) of every number and bool of the plain message ``fields``:
    what changes from one sample to the next when the strings and sequence lengths stay."""
    if isinstance(fields, dict):
        return [p for k, v in fields.items() for p in changing_leaves(v, path + (k,))]
    if isinstance(fields, (list, tuple)):
        return [p for i, v in enumerate(fields) for p in changing_leaves(v, path + (i,))]
    return [] if isinstance(fields, (str, bytes)) else [path]


class LearnedWriter:
    """``write(fields) -> bytes``: :func:`serialize`, through a :class:`TemplateWriter` learned
    from the first message written, with the changing paths ``variable`` (default: every number
    and bool of that message, :func:`changing_leaves`).

    For a stream's messages of one layout (the same strings and sequence lengths: one model, one
    frame), about twice as fast as the compiled writer for the large ones. A message of another
    layout goes through :func:`serialize`; after :data:`RELEARN_AFTER` of those in a row the
    template is learned again from the current one (a setting changed a string). A message that
    does not fit the type raises as :func:`serialize` does; a layout the template writer cannot
    learn leaves :func:`serialize` in place. The bytes are always those of :func:`serialize`.
    """

    #: consecutive messages of another layout after which the template is learned again
    RELEARN_AFTER = 100

    def __init__(self, typename: str, store=None, variable=None):
        self.typename = typename
        self.store = typestore() if store is None else store
        self.variable = None if variable is None else tuple(tuple(p) for p in variable)
        self.template: TemplateWriter | None = None
        self.learned = 0  # templates learned
        self._unlearnable = False
        self._misses = 0

    def _learn(self, fields) -> None:
        try:
            paths = changing_leaves(fields) if self.variable is None else self.variable
            self.template = TemplateWriter(self.typename, fields, paths, self.store)
            self.learned += 1
        except ValueError:  # a layout it cannot learn (the message itself was serialised)
            self.template, self._unlearnable = None, True

    def write(self, fields) -> bytes:
        t = self.template
        if t is None:
            raw = serialize(self.typename, fields, self.store)  # a message that does not fit raises here
            if not self._unlearnable:
                self._learn(fields)
            return raw
        slow = t.slow
        raw = t.write(fields)
        if t.slow == slow:
            self._misses = 0
        else:
            self._misses += 1
            if self._misses >= self.RELEARN_AFTER and t.enabled:
                self._misses = 0
                self._learn(fields)
        return raw

    __call__ = write


class _TemplateCodegen:
    """Source of the check-and-read part of a template writer: locals for the changing leaves."""

    def __init__(self, template, tree, leaves):
        self.leaves = leaves
        self.lines: list[str] = []
        self.ns: dict = {}
        self.local: dict = {}
        self.count = 0

    def name(self, prefix):
        self.count += 1
        return f"{prefix}{self.count}"

    def emit(self, line, depth):
        self.lines.append("    " * depth + line)

    def walk(self, expr, t, tree, path, depth):
        if type(t) is dict:
            keys = self.name("K")
            self.ns[keys] = frozenset(t)
            self.emit(f"if type({expr}) is not dict or {expr}.keys() != {keys}:", depth)
            self.emit("    raise _Slow", depth)
            items = list(t.items())
        elif type(t) in (list, tuple):
            self.emit(f"if type({expr}) is not {type(t).__name__} or len({expr}) != {len(t)}:", depth)
            self.emit("    raise _Slow", depth)
            items = list(enumerate(t))
        else:
            raise ValueError(f"{path}: a changing path runs through a value that is not a dict or list")
        same = []
        for key, value in items:
            sub = tree.get(key)
            if sub is None:
                c = self.name("C")
                self.ns[c] = value
                same.append(f"{expr}[{key!r}] != {c}")
                continue
            v = self.name("v")
            self.emit(f"{v} = {expr}[{key!r}]", depth)
            if sub is _VAR:
                self.local[path + (key,)] = v
                _emit_scalar_check(self.emit, self.leaves[path + (key,)], v, depth, "not isfinite")
            else:
                self.walk(v, value, sub, path + (key,), depth)
        if same:
            self.emit(f"if {' or '.join(same)}:", depth)
            self.emit("    raise _Slow", depth)


def _at(d, path, where):
    for key in path:
        try:
            d = d[key]
        except (KeyError, IndexError, TypeError):
            raise ValueError(f"{where}: the template has no field {path}") from None
    return d


def _replaced(d, path, value):
    d = _copy_plain(d)
    _put(d, path, value)
    return d


def _put(d, path, value):
    for key in path[:-1]:
        d = d[key]
    d[path[-1]] = value


def _copy_plain(d):
    if isinstance(d, dict):
        return {k: _copy_plain(v) for k, v in d.items()}
    if isinstance(d, (list, tuple)):
        return [_copy_plain(v) for v in d]
    return d


def _leaf_base(store, typename, path) -> str:
    """The base type (``float64``, ``string``, ...) of the field at ``path`` of ``typename``."""
    node = (Nodetype.NAME, typename)
    for key in path:
        kind, detail = node
        if kind == Nodetype.NAME and isinstance(key, str):
            fields = dict(store.fielddefs[detail][1])
            if key not in fields:
                raise ValueError(f"{typename} {path}: {detail} has no field {key!r}")
            node = fields[key]
        elif kind in (Nodetype.ARRAY, Nodetype.SEQUENCE) and isinstance(key, int):
            node = detail[0]
        else:
            raise ValueError(f"{typename} {path}: {key!r} does not name a field or an element")
    kind, detail = node
    if kind != Nodetype.BASE:
        raise ValueError(f"{typename} {path}: a changing field must be a number, bool or string")
    return detail[0]


def _probes(base, st, t_bytes):
    """Values of ``base`` whose bytes differ from the template's in every byte."""
    if base == "bool":
        yield t_bytes == b"\x00"
        return
    for mask in (0x55, 0xAA, 0x5A, 0xA5, 0x3C):
        value = st.unpack(bytes(b ^ mask for b in t_bytes))[0]
        if base in _FLOATS and not math.isfinite(value):
            continue
        yield value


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
