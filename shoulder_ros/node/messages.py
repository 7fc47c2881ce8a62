"""rclpy messages from the plain dictionaries of :mod:`shoulder_ros.outputs`.

:mod:`shoulder_ros.outputs` describes every output message as nested dictionaries whose keys
are the field names of the ROS definitions (a list of nested messages is a list of
dictionaries, ``byte`` fields are ints). :func:`to_message` turns such a dictionary into an
instance of the generated rclpy class, so the live node publishes exactly what the bag tools
write. A key that the message does not have raises :class:`MessageFieldError` naming the type
and the key: a drift between the dictionaries and the ``.msg`` definitions shows at once.

The field plan of each message class (which fields are nested messages, sequences of
messages or bytes) is worked out once from ``get_fields_and_field_types()`` and cached.

The per-sample topics take a faster path: :func:`cdr_serializer` gives the CDR bytes of a
dictionary directly (the writer the bag tools use, :func:`shoulder_ros.codec.serialize`),
which rclpy publishes as they are (``Publisher.publish(bytes)``), so the live node sends the
very bytes that ``bag process`` writes. Before a type is published this way its bytes are
checked once against this installation's ROS type support (a probe message with every field
set must decode to what a subscriber decodes from the message :func:`to_message` builds); a
type that fails the check keeps the :func:`to_message` path.
"""

from __future__ import annotations

import importlib
import re
from typing import Any

__all__ = ['MessageFieldError', 'message_class', 'to_message', 'fill_message', 'cdr_serializer', 'probe_fields']

# kinds of field in a plan
_VALUE, _MESSAGE, _MESSAGE_SEQUENCE, _OCTET, _OCTETS = range(5)
_SEQUENCE_RE = re.compile(r'^sequence<(?P<elem>[^,>]+)(?:, \d+)?>$')
_ARRAY_RE = re.compile(r'^(?P<elem>.+)\[\d+\]$')

_classes: dict[str, type] = {}
_plans: dict[type, dict[str, tuple[int, Any]]] = {}


class MessageFieldError(KeyError):
    """A dictionary holds a key that its message type does not define."""

    def __str__(self) -> str:
        return str(self.args[0])


def message_class(type_name: str) -> type:
    """The rclpy class of ``'pkg/msg/Name'`` (or ``'pkg/Name'``); ImportError when unavailable."""
    cls = _classes.get(type_name)
    if cls is None:
        parts = type_name.split('/')
        if len(parts) == 2:
            parts = [parts[0], 'msg', parts[1]]
        if len(parts) != 3 or not all(parts):
            raise ValueError(f"message type must look like 'pkg/msg/Name', got {type_name!r}")
        module = importlib.import_module(f'{parts[0]}.{parts[1]}')
        try:
            cls = getattr(module, parts[2])
        except AttributeError as err:
            raise ImportError(f'{parts[0]}.{parts[1]} has no message {parts[2]!r}') from err
        _classes[type_name] = cls
    return cls


def _plan(cls: type) -> dict[str, tuple[int, Any]]:
    plan = _plans.get(cls)
    if plan is not None:
        return plan
    plan = {}
    for name, text in cls.get_fields_and_field_types().items():
        seq = _SEQUENCE_RE.match(text) or _ARRAY_RE.match(text)
        if text == 'octet':
            plan[name] = (_OCTET, None)
        elif seq is not None and seq.group('elem') == 'octet':
            plan[name] = (_OCTETS, None)
        elif seq is not None and '/' in seq.group('elem'):
            plan[name] = (_MESSAGE_SEQUENCE, message_class(seq.group('elem')))
        elif seq is None and '/' in text:
            plan[name] = (_MESSAGE, message_class(text))
        else:
            plan[name] = (_VALUE, None)
    _plans[cls] = plan
    return plan


def fill_message(msg: Any, fields: dict) -> Any:
    """Set the fields of the rclpy message ``msg`` from ``fields`` (nested dicts); returns ``msg``."""
    plan = _plan(type(msg))
    for name, value in fields.items():
        try:
            kind, sub = plan[name]
        except KeyError:
            raise MessageFieldError(
                f'{type(msg).__module__.split(".")[0]}/{type(msg).__name__} has no field {name!r} '
                f'(fields: {", ".join(plan)})') from None
        if kind == _VALUE:
            setattr(msg, name, value)
        elif kind == _MESSAGE:
            fill_message(getattr(msg, name), value)
        elif kind == _MESSAGE_SEQUENCE:
            setattr(msg, name, [fill_message(sub(), item) for item in value])
        elif kind == _OCTET:
            setattr(msg, name, value if isinstance(value, bytes) else bytes((int(value),)))
        else:
            setattr(msg, name, bytes(value))
    return msg


def to_message(type_name: str, fields: dict) -> Any:
    """A new rclpy message of ``type_name`` (``'pkg/msg/Name'``) filled from ``fields``."""
    return fill_message(message_class(type_name)(), fields)


# -- CDR bytes for the publishers ----------------------------------------------------------------
_serializers: dict[str, Any] = {}


def probe_fields(type_name: str, store=None) -> dict:
    """A dictionary of ``type_name`` with every field set to a non-default value.

    Floats 1.25 + k, integers 3, bools True, strings of two characters (one non-ASCII), two
    elements in every unbounded sequence; used to check a serialiser against the type support.
    """
    from rosbags.interfaces import Nodetype

    from ..codec import typestore

    store = typestore() if store is None else store
    counter = [0]

    def value(node):
        kind, detail = node
        if kind == Nodetype.NAME:
            return {name: value(sub) for name, sub in store.fielddefs[detail][1]}
        if kind == Nodetype.BASE:
            base = detail[0]
            counter[0] += 1
            if base in ('string', 'wstring'):
                return 'a\u00e9'
            if base == 'bool':
                return True
            if base in ('float32', 'float64'):
                return 1.25 + counter[0]
            return 3
        (elem_kind, elem_detail), length = detail
        n = length if kind == Nodetype.ARRAY else min(2, length) if length else 2
        return [value((elem_kind, elem_detail)) for _ in range(n)]

    return value((Nodetype.NAME, type_name))


def cdr_serializer(type_name: str):
    """``fields -> bytes`` for ``'pkg/msg/Name'``, or None when its bytes fail the type-support check.

    The function raises :class:`shoulder_ros.codec.MessageBuildError` (a ValueError) naming
    the field for a dictionary that does not fit the definition, as :func:`to_message` raises
    :class:`MessageFieldError`. Checked and cached once per type (see the module docstring).
    """
    if type_name in _serializers:
        return _serializers[type_name]
    from rclpy.serialization import deserialize_message, serialize_message

    from ..codec import known_type, serialize, typestore, use_compiled

    store = typestore()
    ok = False
    if use_compiled() and known_type(type_name, store):  # SHOULDER_ROS_CDR=rosbags: rclpy messages
        probe = probe_fields(type_name, store)
        try:
            cls = message_class(type_name)
            # what a subscriber decodes from these bytes, and from the rclpy message
            ok = deserialize_message(serialize(type_name, probe, store), cls) == \
                deserialize_message(serialize_message(to_message(type_name, probe)), cls)
        except Exception:  # noqa: BLE001 - any disagreement means: keep the checked rclpy path
            ok = False

    def fn(fields, _type=type_name, _store=store):
        return serialize(_type, fields, _store)

    _serializers[type_name] = fn if ok else None
    return _serializers[type_name]
