"""Built-in motions (humerothoracic angles over time) and reading a user's motion from CSV.

Motions are arrays: ``t`` (N,) [s] and ``q`` (N, 3) [rad], columns plane of elevation,
elevation, axial rotation (ISB YXY, see :mod:`shoulder_ros.model.rotations`). No ROS import.

Built-in motions:

* ``abduction``: slow abduction of the straight arm in a plane of elevation (default 0, the
  coronal plane), elevation from 0 to 150 deg on a raised-cosine profile
  ``s(t) = (1 - cos(pi t / T)) / 2`` over ``T`` = 10 s, axial rotation 0.
* ``abduction_external_rotation``: the same, with axial rotation going from 0 to 35 deg of
  external rotation (psi = -35 deg) on the same profile: the paper's end-range motion.

CSV input: a header row, then one row per sample with the columns ``time`` [s] and
``plane_of_elevation``, ``elevation``, ``axial_rotation`` in degrees (default) or radians
(``degrees=False``). Column names are matched case-insensitively; a unit suffix such as
``elevation_deg`` is accepted. Times must increase strictly.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

__all__ = ["MOTIONS", "builtin_motion", "read_motion_csv", "raised_cosine", "MotionError"]

MOTIONS = ("abduction", "abduction_external_rotation")


class MotionError(ValueError):
    """A motion cannot be built or read."""


def raised_cosine(t, duration):
    """Profile rising smoothly from 0 to 1 over ``duration`` (zero rate at both ends)."""
    s = np.clip(np.asarray(t, dtype=float) / duration, 0.0, 1.0)
    return 0.5 * (1.0 - np.cos(math.pi * s))


def builtin_motion(name: str, *, duration: float = 10.0, rate_hz: float = 100.0, plane_deg: float = 0.0,
                   max_elevation_deg: float = 150.0, external_rotation_deg: float = 35.0):
    """(t, q) of a built-in motion sampled at ``rate_hz`` from 0 to ``duration`` inclusive."""
    if name not in MOTIONS:
        raise MotionError(f"unknown motion {name!r}; built-in motions: {', '.join(MOTIONS)}")
    for label, v, lo, hi in (("duration", duration, 0.0, 3600.0), ("rate_hz", rate_hz, 0.0, 100000.0)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and lo < v <= hi):
            raise MotionError(f"{label} must be a number in ({lo:g}, {hi:g}], got {v!r}")
    for label, v in (("plane_deg", plane_deg), ("max_elevation_deg", max_elevation_deg),
                     ("external_rotation_deg", external_rotation_deg)):
        if not (isinstance(v, (int, float)) and math.isfinite(v)):
            raise MotionError(f"{label} must be a finite number, got {v!r}")
    n = int(math.floor(duration * rate_hz + 1e-9)) + 1
    t = np.arange(n) / rate_hz
    s = raised_cosine(t, duration)
    q = np.zeros((n, 3))
    q[:, 0] = math.radians(plane_deg)
    q[:, 1] = math.radians(max_elevation_deg) * s
    if name == "abduction_external_rotation":
        q[:, 2] = -math.radians(external_rotation_deg) * s
    return t, q


_COLUMNS = {"time": ("time", "t", "time_s"),
            "plane_of_elevation": ("plane_of_elevation", "plane", "phi"),
            "elevation": ("elevation", "theta"),
            "axial_rotation": ("axial_rotation", "axial", "psi")}


def _strip_unit(name: str) -> str:
    n = name.strip().lower()
    for suffix in ("_deg", "_rad", "_s", " [deg]", " [rad]", " [s]", "(deg)", "(rad)", "(s)"):
        if n.endswith(suffix) and n[: -len(suffix)].strip():
            return n[: -len(suffix)].strip()
    return n


def read_motion_csv(path, *, degrees: bool = True):
    """(t, q) from a CSV file with time [s] and the three humerothoracic angles."""
    path = Path(path)
    try:
        with path.open(newline="") as f:
            rows = list(csv.reader(f))
    except OSError as err:
        raise MotionError(f"cannot read motion file {path}: {err.strerror or err}") from err
    if len(rows) < 3:
        raise MotionError(f"motion file {path} needs a header row and at least two samples")
    header = [_strip_unit(h) for h in rows[0]]
    idx = {}
    for key, aliases in _COLUMNS.items():
        found = [i for i, h in enumerate(header) if h in aliases or (key == "time" and h == "time_s")]
        if not found:
            raise MotionError(f"motion file {path} has no column {key!r} (header: {rows[0]!r})")
        idx[key] = found[0]
    data = []
    for lineno, row in enumerate(rows[1:], start=2):
        if not row or all(not c.strip() for c in row):
            continue
        try:
            data.append([float(row[idx[k]]) for k in _COLUMNS])
        except (ValueError, IndexError) as err:
            raise MotionError(f"motion file {path}, line {lineno}: cannot read the numbers in {row!r}") from err
    a = np.array(data, dtype=float)
    if not np.all(np.isfinite(a)):
        bad = int(np.flatnonzero(~np.all(np.isfinite(a), axis=1))[0]) + 2
        raise MotionError(f"motion file {path}, line {bad}: values must be finite")
    t, q = a[:, 0], a[:, 1:]
    if np.any(np.diff(t) <= 0):
        bad = int(np.flatnonzero(np.diff(t) <= 0)[0]) + 3
        raise MotionError(f"motion file {path}, line {bad}: time must increase strictly")
    return t, (np.radians(q) if degrees else q)
