"""Checks for values entering the model from files, parameters or callers.

Every failure raises :class:`ConfigError` (a ``ValueError``) with a message that names the
field and the offending value, e.g. ``muscles.SS.pcsa_m2 must be > 0, got -0.002``. A value
quoted in a message goes through :func:`quote`, which bounds its length (a huge list or string
gives a short message, never megabytes).

:func:`read_yaml` is the one reader of model, anatomy, configuration and parameters files. It
bounds what it reads before anything is expanded: the file size (:data:`YAML_MAX_BYTES`), the
nesting depth (:data:`YAML_MAX_DEPTH`), the number of aliases (:data:`YAML_MAX_ALIASES`) and
the number of values once every alias is expanded (:data:`YAML_MAX_NODES`), so that a file of
nested anchors (a "billion laughs") is refused in milliseconds instead of filling the memory.
"""

from __future__ import annotations

import math
import reprlib
from collections.abc import Mapping
from pathlib import Path

import numpy as np

__all__ = [
    "read_yaml",
    "load_yaml_text",
    "quote",
    "YAML_MAX_BYTES",
    "YAML_MAX_DEPTH",
    "YAML_MAX_ALIASES",
    "YAML_MAX_NODES",
    "ConfigError",
    "AnatomyError",
    "require",
    "as_float",
    "as_vector",
    "as_rotation",
    "as_bool",
    "as_choice",
]


class ConfigError(ValueError):
    """A configuration value is missing, of the wrong type or out of range."""


class AnatomyError(ConfigError):
    """An anatomy field is missing, of the wrong type or physically impossible."""


#: largest YAML file read [bytes] (the default anatomy is 14 kB)
YAML_MAX_BYTES = 4 * 1024 * 1024
#: deepest nesting of mappings and sequences in a YAML file
YAML_MAX_DEPTH = 64
#: most aliases (``*name``) in a YAML file
YAML_MAX_ALIASES = 1000
#: most values (scalars, mappings, sequences) in a YAML file with every alias expanded
YAML_MAX_NODES = 200_000
#: longest quoted value in an error message [characters]
QUOTE_MAX_CHARS = 200

_repr = reprlib.Repr()
_repr.maxlevel = 3
_repr.maxlist = _repr.maxtuple = _repr.maxdict = _repr.maxset = _repr.maxarray = 8
_repr.maxstring = 80
_repr.maxlong = 40
_repr.maxother = 80


def quote(value, limit: int = QUOTE_MAX_CHARS) -> str:
    """``repr(value)`` for an error message, bounded to about ``limit`` characters.

    Nested containers are abbreviated before they are formatted (``[1, 2, ...]``), so the cost
    does not grow with the size of the value; a longer result is cut with its full length noted.
    """
    try:
        text = _repr.repr(value)
    except Exception:  # noqa: BLE001 - a value whose repr fails still gets a message
        text = f"<{type(value).__name__}>"
    if len(text) > limit:
        text = f"{text[:limit]}... ({len(text)} characters)"
    return text


def _check_yaml_events(loader, label, error):
    """Depth and alias count from the parser's events, before anything is composed."""
    import yaml  # noqa: PLC0415

    depth = aliases = 0
    while loader.check_event():
        event = loader.get_event()
        if isinstance(event, (yaml.MappingStartEvent, yaml.SequenceStartEvent)):
            depth += 1
            if depth > YAML_MAX_DEPTH:
                line = event.start_mark.line + 1 if event.start_mark else "?"
                raise error(f"{label} is nested more than {YAML_MAX_DEPTH} levels deep (line {line})")
        elif isinstance(event, (yaml.MappingEndEvent, yaml.SequenceEndEvent)):
            depth -= 1
        elif isinstance(event, yaml.AliasEvent):
            aliases += 1
            if aliases > YAML_MAX_ALIASES:
                line = event.start_mark.line + 1 if event.start_mark else "?"
                raise error(f"{label} has more than {YAML_MAX_ALIASES} aliases (line {line})")


def _expanded_size(node, label, error) -> int:
    """Number of values of a composed YAML node with its aliases expanded (bounded, no expansion)."""
    import yaml  # noqa: PLC0415

    sizes: dict[int, int] = {}
    busy: set[int] = set()

    def size(n) -> int:
        key = id(n)
        if key in sizes:
            return sizes[key]
        if key in busy:
            line = n.start_mark.line + 1 if n.start_mark else "?"
            raise error(f"{label} holds a recursive alias (line {line})")
        busy.add(key)
        total = 1
        if isinstance(n, yaml.MappingNode):
            for k, v in n.value:
                total += size(k) + size(v)
                if total > YAML_MAX_NODES:
                    break
        elif isinstance(n, yaml.SequenceNode):
            for v in n.value:
                total += size(v)
                if total > YAML_MAX_NODES:
                    break
        busy.discard(key)
        sizes[key] = total
        return total

    n = size(node)  # depth is bounded by YAML_MAX_DEPTH: the recursion is shallow
    if n > YAML_MAX_NODES:
        raise error(f"{label} expands to more than {YAML_MAX_NODES} values "
                    "(nested anchors and aliases?)")
    return n


def read_yaml(path, what: str, error=None):
    """The parsed content of a YAML file; ``error`` (default ConfigError) names ``what`` and the path.

    Refuses, with that error, a file larger than :data:`YAML_MAX_BYTES`, nested deeper than
    :data:`YAML_MAX_DEPTH`, with more than :data:`YAML_MAX_ALIASES` aliases, or expanding to
    more than :data:`YAML_MAX_NODES` values; each is checked before the next step expands more.
    """
    error = error or ConfigError
    path = Path(path)
    try:
        with open(path, "rb") as f:
            raw = f.read(YAML_MAX_BYTES + 1)
    except OSError as err:
        raise error(f"cannot read {what} {path}: {err.strerror or err}") from err
    if len(raw) > YAML_MAX_BYTES:
        raise error(f"{what} {path} is larger than {YAML_MAX_BYTES // (1024 * 1024)} MiB: not a configuration file")
    try:
        text = raw.decode("utf-8-sig")  # a byte-order mark (as some editors write) is not content
    except UnicodeDecodeError as err:
        raise error(f"{what} {path} is not UTF-8 text (byte {err.start}: {err.reason})") from err
    return load_yaml_text(text, f"{what} {path}", error)


def load_yaml_text(text: str, label: str, error=None):
    """YAML ``text`` parsed with the bounds of :func:`read_yaml`; errors start with ``label``.

    For values that do not come from a file (a ``--set NAME=VALUE`` on a command line).
    """
    import yaml  # noqa: PLC0415

    error = error or ConfigError
    if len(text) > YAML_MAX_BYTES:
        raise error(f"{label} is longer than {YAML_MAX_BYTES // (1024 * 1024)} MiB")
    # libyaml's parser when PyYAML has it (its wheels do): the same documents, several times faster
    safe = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
    try:
        _check_yaml_events(safe(text), label, error)
        loader = safe(text)
        try:
            node = loader.get_single_node()
            if node is None:
                return None
            _expanded_size(node, label, error)
            return loader.construct_document(node)
        finally:
            loader.dispose()
    except yaml.YAMLError as err:
        text = str(err)
        if len(text) > 600:
            text = text[:600] + "..."
        raise error(f"{label} is not valid YAML: {text}") from err
    except RecursionError as err:
        raise error(f"{label} is nested too deeply") from err


def _where(field: str, source: str | None) -> str:
    return f"{field} (in {source})" if source else field


def require(mapping, key: str, field: str, source: str | None = None, error=ConfigError):
    """``mapping[key]``; raises when ``mapping`` is not a mapping or the key is missing."""
    if not isinstance(mapping, Mapping):
        raise error(f"{_where(field.rsplit('.', 1)[0] or field, source)} must be a mapping, "
                    f"got {type(mapping).__name__} {quote(mapping)}")
    if key not in mapping:
        raise error(f"{_where(field, source)} is missing")
    return mapping[key]


def as_float(value, field: str, *, source: str | None = None, minimum=None, maximum=None,
             strict_min: bool = False, strict_max: bool = False, error=ConfigError) -> float:
    """A finite float within the given bounds (bool and str are refused)."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise error(f"{_where(field, source)} must be a number, got {type(value).__name__} {quote(value)}")
    v = float(value)
    if not math.isfinite(v):
        raise error(f"{_where(field, source)} must be finite, got {v!r}")
    if minimum is not None:
        if strict_min and not v > minimum:
            raise error(f"{_where(field, source)} must be > {minimum:g}, got {v!r}")
        if not strict_min and not v >= minimum:
            raise error(f"{_where(field, source)} must be >= {minimum:g}, got {v!r}")
    if maximum is not None:
        if strict_max and not v < maximum:
            raise error(f"{_where(field, source)} must be < {maximum:g}, got {v!r}")
        if not strict_max and not v <= maximum:
            raise error(f"{_where(field, source)} must be <= {maximum:g}, got {v!r}")
    return v


def as_vector(value, field: str, *, size: int = 3, source: str | None = None, nonzero: bool = False,
              error=ConfigError) -> np.ndarray:
    """A finite float vector of the given size."""
    if isinstance(value, (str, bytes, Mapping)) or not hasattr(value, "__len__"):
        raise error(f"{_where(field, source)} must be a list of {size} numbers, got {quote(value)}")
    if len(value) != size:
        raise error(f"{_where(field, source)} must have {size} elements, got {len(value)}: {quote(value)}")
    out = np.array([as_float(v, f"{field}[{i}]", source=source, error=error) for i, v in enumerate(value)])
    if nonzero and not np.linalg.norm(out) > 0.0:
        raise error(f"{_where(field, source)} must not be the zero vector, got {quote(value)}")
    return out


def as_rotation(value, field: str, *, source: str | None = None, tol: float = 1e-6,
                error=ConfigError) -> np.ndarray:
    """A 3x3 rotation matrix (list of rows), orthonormal with det +1 to ``tol``."""
    if isinstance(value, (str, bytes, Mapping)) or not hasattr(value, "__len__") or len(value) != 3:
        raise error(f"{_where(field, source)} must be a 3x3 matrix (three rows), got {quote(value)}")
    R = np.stack([as_vector(row, f"{field}[{i}]", source=source, error=error) for i, row in enumerate(value)])
    err = float(np.abs(R.T @ R - np.eye(3)).max())
    if err > tol:
        raise error(f"{_where(field, source)} must be orthonormal (|R^T R - I| <= {tol:g}), "
                    f"got deviation {err:.3g} for {quote(R.tolist())}")
    det = float(np.linalg.det(R))
    if abs(det - 1.0) > tol:
        raise error(f"{_where(field, source)} must be a proper rotation (det = +1), got det = {det:.6g}")
    return R


def as_bool(value, field: str, *, source: str | None = None, error=ConfigError) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise error(f"{_where(field, source)} must be true or false, got {type(value).__name__} {quote(value)}")
    return bool(value)


def as_choice(value, field: str, choices, *, source: str | None = None, error=ConfigError) -> str:
    if not isinstance(value, str) or value not in choices:
        raise error(f"{_where(field, source)} must be one of {', '.join(map(repr, choices))}, got {quote(value)}")
    return value
