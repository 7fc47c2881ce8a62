"""Checks for values entering the model from files, parameters or callers.

Every failure raises :class:`ConfigError` (a ``ValueError``) with a message that names the
field and the offending value, e.g. ``muscles.SS.pcsa_m2 must be > 0, got -0.002``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path

import numpy as np

__all__ = [
    "read_yaml",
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


def read_yaml(path, what: str, error=None):
    """The parsed content of a YAML file; ``error`` (default ConfigError) names ``what`` and the path."""
    import yaml  # noqa: PLC0415

    error = error or ConfigError
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as err:
        raise error(f"cannot read {what} {path}: {err.strerror or err}") from err
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise error(f"{what} {path} is not valid YAML: {err}") from err


def _where(field: str, source: str | None) -> str:
    return f"{field} (in {source})" if source else field


def require(mapping, key: str, field: str, source: str | None = None, error=ConfigError):
    """``mapping[key]``; raises when ``mapping`` is not a mapping or the key is missing."""
    if not isinstance(mapping, Mapping):
        raise error(f"{_where(field.rsplit('.', 1)[0] or field, source)} must be a mapping, "
                    f"got {type(mapping).__name__} {mapping!r}")
    if key not in mapping:
        raise error(f"{_where(field, source)} is missing")
    return mapping[key]


def as_float(value, field: str, *, source: str | None = None, minimum=None, maximum=None,
             strict_min: bool = False, strict_max: bool = False, error=ConfigError) -> float:
    """A finite float within the given bounds (bool and str are refused)."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise error(f"{_where(field, source)} must be a number, got {type(value).__name__} {value!r}")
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
        raise error(f"{_where(field, source)} must be a list of {size} numbers, got {value!r}")
    if len(value) != size:
        raise error(f"{_where(field, source)} must have {size} elements, got {len(value)}: {value!r}")
    out = np.array([as_float(v, f"{field}[{i}]", source=source, error=error) for i, v in enumerate(value)])
    if nonzero and not np.linalg.norm(out) > 0.0:
        raise error(f"{_where(field, source)} must not be the zero vector, got {value!r}")
    return out


def as_rotation(value, field: str, *, source: str | None = None, tol: float = 1e-6,
                error=ConfigError) -> np.ndarray:
    """A 3x3 rotation matrix (list of rows), orthonormal with det +1 to ``tol``."""
    if isinstance(value, (str, bytes, Mapping)) or not hasattr(value, "__len__") or len(value) != 3:
        raise error(f"{_where(field, source)} must be a 3x3 matrix (three rows), got {value!r}")
    R = np.stack([as_vector(row, f"{field}[{i}]", source=source, error=error) for i, row in enumerate(value)])
    err = float(np.abs(R.T @ R - np.eye(3)).max())
    if err > tol:
        raise error(f"{_where(field, source)} must be orthonormal (|R^T R - I| <= {tol:g}), "
                    f"got deviation {err:.3g} for {R.tolist()!r}")
    det = float(np.linalg.det(R))
    if abs(det - 1.0) > tol:
        raise error(f"{_where(field, source)} must be a proper rotation (det = +1), got det = {det:.6g}")
    return R


def as_bool(value, field: str, *, source: str | None = None, error=ConfigError) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise error(f"{_where(field, source)} must be true or false, got {type(value).__name__} {value!r}")
    return bool(value)


def as_choice(value, field: str, choices, *, source: str | None = None, error=ConfigError) -> str:
    if not isinstance(value, str) or value not in choices:
        raise error(f"{_where(field, source)} must be one of {', '.join(map(repr, choices))}, got {value!r}")
    return value
