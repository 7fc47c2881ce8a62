"""Message types and CDR (de)serialisation for the bag tools, with rosbags (no ROS import).

The type store holds the ROS 2 Jazzy standard messages of rosbags plus the shoulder_msgs
types, registered from the ``.msg`` text of the package (:mod:`shoulder_ros.interfaces`).
:func:`build` turns the plain nested dictionaries of :mod:`shoulder_ros.outputs` into typed
rosbags messages by walking the store's field definitions: fields missing from the dictionary
take their default (zero, false, empty), unknown keys and wrong lengths are errors naming the
field, so a mismatch between the dictionaries and the message definitions cannot pass unseen.
"""

from __future__ import annotations

import functools
import math
import weakref
from typing import Any

import numpy as np
from rosbags.interfaces import Nodetype

__all__ = ["typestore", "build", "serialize", "deserialize", "plain", "known_type", "ensure_type", "MessageBuildError"]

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

    from ..interfaces import register_rosbags_types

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
    """CDR bytes (little endian, as rosbag2 stores them) of a message given as a plain dict."""
    store = typestore() if store is None else store
    return bytes(store.serialize_cdr(build(typename, fields, store, finite=finite), typename))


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
