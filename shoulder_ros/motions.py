"""Built-in motions (humerothoracic angles over time) and reading a user's motion from CSV.

Motions are arrays: ``t`` (N,) [s] and ``q`` (N, 3) [rad], columns plane of elevation,
elevation, axial rotation (ISB YXY, see :mod:`shoulder_ros.model.rotations`). No ROS import.

Built-in motions:

* ``abduction``: slow abduction of the straight arm in a plane of elevation (default 0, the
  coronal plane), elevation from 0 to 150 deg on a raised-cosine profile
  ``s(t) = (1 - cos(pi t / T)) / 2`` over ``T`` = 10 s, axial rotation 0.
* ``abduction_external_rotation``: the same, with axial rotation going from 0 to 35 deg of
  external rotation (psi = -35 deg) on the same profile: the paper's end-range motion.

:func:`varied_motion` is a long motion through the whole working range (random smooth sweeps),
for the benchmarks, the soak run and tests that need every pose and solve status.

CSV input (:class:`MotionCsv`, :func:`read_motion_csv`): UTF-8 text (a byte-order mark, as
Excel writes it, is accepted), a header row, then one row per sample with a time column and the
three angles. Column names are matched case-insensitively:

* time: ``time``, ``t`` or ``stamp``; angles: ``plane_of_elevation`` (``plane``, ``phi``),
  ``elevation`` (``theta``), ``axial_rotation`` (``axial``, ``psi``); each may carry the prefix
  ``ht_`` (humerothoracic), so the table that ``simulate --csv`` writes is itself an input.
* A unit suffix decides the unit of its column: ``_s``, ``_ms`` (or `` [s]``, ``(ms)``, ...)
  for the time, ``_deg``, ``_rad`` (or `` [deg]``, ``(rad)``, `` [°]``) for an angle. Columns
  without one are in seconds and in degrees, or in radians with ``degrees=False``; an explicit
  ``degrees`` that contradicts a suffix is an error, as is a unit that does not fit the column.
* Optional: the elbow flexion, ``elbow_flexion`` (or ``elbow``, ``elbow_angle``; 0 extended,
  positive flexion, the unit as for the angles), read with ``elbow="auto"`` (the default) when
  present, required with ``elbow="input"``, ignored with ``elbow="extended"``. Its values must
  lie within :data:`~shoulder_ros.model.core.ELBOW_FLEXION_RANGE_DEG` (-10 to 160 deg).
* Other columns are ignored. Two columns with the same name, or two that give the same
  quantity (``elevation`` and ``theta``), are refused.
* Every row must have as many fields as the header; empty lines are skipped. Values must be
  finite numbers, angles within one turn (360 deg, 2 pi rad), and times must increase strictly.

Every error names the file, the line and, for a value, the column. The file is read in chunks
(:meth:`MotionCsv.chunks`), so a long recording needs memory for one chunk only.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

__all__ = ["MOTIONS", "builtin_motion", "varied_motion", "read_motion_csv", "read_motion", "raised_cosine",
           "MotionError", "MotionCsv", "CHUNK_ROWS", "ELBOW_MODES", "ELBOW_COLUMNS"]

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


def varied_motion(n: int, rate_hz: float = 1000.0, seed: int = 0):
    """A long varied motion: (t, q) of ``n`` samples with smooth random sweeps over the whole working range.

    Plane of elevation -30..120 deg, elevation 0..160 deg (through the hanging pose),
    axial rotation -70..70 deg, each a sum of incommensurate sinusoids of 0.05-0.8 Hz
    (frequencies and phases drawn from ``seed``).
    """
    if isinstance(n, bool) or not (isinstance(n, int) and n >= 1):
        raise MotionError(f"n must be a positive number of samples, got {n!r}")
    if isinstance(rate_hz, bool) or not (isinstance(rate_hz, (int, float)) and math.isfinite(rate_hz) and rate_hz > 0):
        raise MotionError(f"rate_hz must be a positive number, got {rate_hz!r}")
    rng = np.random.default_rng(seed)
    t = np.arange(n) / rate_hz
    q = np.empty((n, 3))
    for i, (lo, hi) in enumerate(((-30.0, 120.0), (0.0, 160.0), (-70.0, 70.0))):
        f = rng.uniform(0.05, 0.8, 3)
        ph = rng.uniform(0, 2 * math.pi, 3)
        s = sum(np.sin(2 * math.pi * fk * t + pk) for fk, pk in zip(f, ph)) / 3.0  # in [-1, 1]
        q[:, i] = np.radians(lo + (hi - lo) * 0.5 * (1.0 + s))
    return t, q


#: quantity -> accepted base names (after an optional ``ht_`` prefix and the unit suffix)
_COLUMNS = {"time": ("time", "t", "stamp"),
            "plane_of_elevation": ("plane_of_elevation", "plane", "phi"),
            "elevation": ("elevation", "theta"),
            "axial_rotation": ("axial_rotation", "axial", "psi")}
_ANGLES = ("plane_of_elevation", "elevation", "axial_rotation")
#: accepted base names of the optional elbow-flexion column (no ht_ prefix; a unit suffix as for the angles)
ELBOW_COLUMNS = ("elbow_flexion", "elbow", "elbow_angle")
#: how a reader treats an elbow angle: ``auto`` (used when the file has one), ``input`` (required),
#: ``extended`` (ignored: the elbow extended)
ELBOW_MODES = ("auto", "input", "extended")
#: unit suffixes (lower case) -> unit
_SUFFIXES = {}
for _unit, _spellings in (("s", ("s", "sec")), ("ms", ("ms",)), ("deg", ("deg", "degrees", "°")),
                          ("rad", ("rad", "radians"))):
    for _sp in _spellings:
        for _form in ("_{}", " [{}]", "[{}]", " ({})", "({})", " {}"):
            _SUFFIXES[_form.format(_sp)] = _unit
_SUFFIX_ORDER = sorted(_SUFFIXES, key=len, reverse=True)
_TIME_UNITS = {"s": 1.0, "ms": 1e-3}
_ANGLE_UNITS = {"deg": math.pi / 180.0, "rad": 1.0}
#: largest accepted angle magnitude, one turn, per unit
_TURN = {"deg": 360.0, "rad": 2.0 * math.pi}
#: rows per chunk of :meth:`MotionCsv.chunks`
CHUNK_ROWS = 20_000
_SHOW = 40  # characters of a cell or name quoted in an error


def _quote(text) -> str:
    text = str(text)
    return repr(text if len(text) <= _SHOW else text[:_SHOW] + "...")


def _split_name(raw: str):
    """(quantity or None, unit or None) of a header cell."""
    n = raw.strip().lower()
    unit = None
    for suffix in _SUFFIX_ORDER:
        if n.endswith(suffix) and n[: -len(suffix)].strip():
            unit, n = _SUFFIXES[suffix], n[: -len(suffix)].strip()
            break
    if n in ELBOW_COLUMNS:
        return "elbow_flexion", unit
    if n.startswith("ht_"):
        n = n[3:]
    for key, aliases in _COLUMNS.items():
        if n in aliases:
            return key, unit
    return None, unit


class MotionCsv:
    """A motion CSV file opened for reading: the header is checked on opening.

    ``degrees``: None (the default) for degrees where a column has no unit suffix; False for
    radians there (``--radians``); True to state degrees. A suffix always decides its column;
    a stated ``degrees`` that contradicts one raises :class:`MotionError`. Use as a context
    manager, or call :meth:`close`. ``elbow``: one of :data:`ELBOW_MODES` (the elbow-flexion
    column: used when present, required, or ignored).

    Attributes after opening: ``columns`` (quantity -> (0-based index, header name)),
    ``units`` (quantity -> ``"s"``, ``"ms"``, ``"deg"`` or ``"rad"``), ``unit_source``
    (quantity -> ``"suffix"``, ``"option"`` or ``"default"``), ``rows_estimate`` (lines
    after the header, for progress), ``has_elbow`` (an elbow-flexion column is read).
    """

    def __init__(self, path, *, degrees: bool | None = None, elbow: str = "auto"):
        if degrees is not None and not isinstance(degrees, bool):
            raise MotionError(f"degrees must be True, False or None, got {degrees!r}")
        if elbow not in ELBOW_MODES:
            raise MotionError(f"elbow must be one of {', '.join(ELBOW_MODES)}, got {_quote(elbow)}")
        self.elbow_mode = elbow
        self.path = Path(path)
        self._f = None
        self._reader = None
        self._last_t = None
        self._last_line = None
        self.rows_read = 0
        self.max_abs = None
        self.elbow_max_abs = None
        try:
            raw = self.path.open("rb")
        except OSError as err:
            raise MotionError(f"cannot read motion file {self.path}: {err.strerror or err}") from err
        try:
            head = raw.read(4)
            if head[:2] in (b"\xff\xfe", b"\xfe\xff"):
                raise MotionError(f"motion file {self.path} is UTF-16 text; save it as CSV in UTF-8 (Excel: 'CSV "
                                  "UTF-8 (comma delimited)')")
            self.rows_estimate = self._count_lines(raw)
        except OSError as err:
            raw.close()
            raise MotionError(f"cannot read motion file {self.path}: {err.strerror or err}") from err
        except MotionError:
            raw.close()
            raise
        raw.close()
        try:
            self._f = self.path.open(newline="", encoding="utf-8-sig", errors="strict")
            first = self._f.readline()
        except UnicodeDecodeError as err:
            self.close()
            raise self._decode_error(err, 1) from err
        except OSError as err:
            self.close()
            raise MotionError(f"cannot read motion file {self.path}: {err.strerror or err}") from err
        try:
            self._open(first, degrees)
        except BaseException:
            self.close()
            raise

    @staticmethod
    def _count_lines(raw) -> int:
        raw.seek(0)
        n, last = 0, b"\n"
        while True:
            block = raw.read(1 << 20)
            if not block:
                break
            n += block.count(b"\n")
            last = block[-1:]
        return max(0, n + (last != b"\n") - 1)

    def _decode_error(self, err: UnicodeDecodeError, line) -> MotionError:
        bad = err.object[err.start:err.start + 1].hex() if isinstance(err.object, (bytes, bytearray)) else "?"
        return MotionError(f"motion file {self.path}, line {line}: not UTF-8 text (byte 0x{bad}); save it as CSV in "
                           "UTF-8")

    def _open(self, first: str, degrees):
        p = self.path
        if not first.strip():
            raise MotionError(f"motion file {p} is empty or its first line is blank; the first line must be the header "
                              "(time, plane_of_elevation, elevation, axial_rotation)")
        line = first.rstrip("\r\n")
        delim = ","
        if "," not in line:
            for d in (";", "\t"):
                if d in line:
                    delim = d
                    break
        header = next(csv.reader([line], delimiter=delim))
        self.header = header
        self.delimiter = delim
        seen = {}
        for j, h in enumerate(header):
            name = h.strip().lower()
            if not name:
                continue
            if name in seen:
                raise MotionError(f"motion file {p}, line 1: columns {seen[name] + 1} and {j + 1} are both named "
                                  f"{_quote(h.strip())}; column names must be unique")
            seen[name] = j
        cols, units = {}, {}
        for j, h in enumerate(header):
            key, unit = _split_name(h)
            if key is None or (key == "elbow_flexion" and self.elbow_mode == "extended"):
                continue
            if key in cols:
                i0, h0 = cols[key]
                raise MotionError(f"motion file {p}, line 1: columns {i0 + 1} ({_quote(h0)}) and {j + 1} ({_quote(h)}) "
                                  f"both give the {key.replace('_', ' ')}; keep one")
            allowed = _TIME_UNITS if key == "time" else _ANGLE_UNITS
            if unit is not None and unit not in allowed:
                raise MotionError(f"motion file {p}, line 1, column {j + 1} ({_quote(h)}): unit {unit!r} does not fit "
                                  f"the {key.replace('_', ' ')}; use {' or '.join(allowed)}")
            cols[key] = (j, h)
            units[key] = unit
        missing = [k for k in _COLUMNS if k not in cols]
        if missing:
            raise MotionError(f"motion file {p}, line 1: no column for {', '.join(missing)} (accepted names: "
                              + "; ".join(f"{k}: {', '.join(a)}" for k, a in _COLUMNS.items() if k in missing)
                              + "; optionally with the prefix ht_ and a unit suffix); header: "
                              + _quote(",".join(header)))
        self.has_elbow = "elbow_flexion" in cols
        if self.elbow_mode == "input" and not self.has_elbow:
            raise MotionError(f"motion file {p}, line 1: no elbow-flexion column, and the elbow angle was asked for "
                              f"(--elbow input); accepted names: {', '.join(ELBOW_COLUMNS)}, with a unit suffix "
                              f"(_deg, _rad) or in the angles' unit; header: {_quote(','.join(header))}")
        angles = _ANGLES + (("elbow_flexion",) if self.has_elbow else ())
        source = {}
        for key in angles:
            j, h = cols[key]
            if units[key] is not None:
                if degrees is not None and (units[key] == "deg") != degrees:
                    raise MotionError(
                        f"motion file {p}, line 1, column {j + 1} ({_quote(h)}): the name says {units[key]}, but "
                        + ("--radians (degrees=False) says rad" if degrees is False else "degrees=True says deg")
                        + "; the suffix decides, so drop the option or rename the column")
                source[key] = "suffix"
            else:
                units[key] = "rad" if degrees is False else "deg"
                source[key] = "option" if degrees is not None else "default"
        if units["time"] is None:
            units["time"] = "s"
            source["time"] = "default"
        else:
            source["time"] = "suffix"
        self.columns, self.units, self.unit_source = cols, units, source
        self._index = [cols[k][0] for k in _COLUMNS]
        self._scale = [_TIME_UNITS[units["time"]]] + [_ANGLE_UNITS[units[k]] for k in _ANGLES]
        self._turn = [math.inf] + [_TURN[units[k]] for k in _ANGLES]
        if self.has_elbow:
            from .model.core import ELBOW_FLEXION_RANGE_DEG  # noqa: PLC0415 - only when there is one

            self._index.append(cols["elbow_flexion"][0])
            self._scale.append(_ANGLE_UNITS[units["elbow_flexion"]])
            self._turn.append(math.inf)
            self._elbow_range = tuple(x * math.pi / 180.0 / self._scale[-1] for x in ELBOW_FLEXION_RANGE_DEG)
            self._elbow_range_deg = ELBOW_FLEXION_RANGE_DEG
        self._reader = csv.reader(self._f, delimiter=delim)
        self._line = 1

    def describe_units(self) -> str:
        """E.g. ``time in s; angles in deg (column suffixes)``."""
        a = {self.units[k] for k in _ANGLES}
        src = {self.unit_source[k] for k in _ANGLES}
        how = ("column suffixes" if src == {"suffix"} else "--radians" if src == {"option"} and a == {"rad"}
               else "the default" if src == {"default"} else "column suffixes and the default")
        angles = f"angles in {a.pop()}" if len(a) == 1 else "angles in " + ", ".join(
            f"{k} {self.units[k]}" for k in _ANGLES)
        elbow = (f"; elbow flexion from column {_quote(self.columns['elbow_flexion'][1].strip())} in "
                 f"{self.units['elbow_flexion']}" if self.has_elbow else "")
        return f"time in {self.units['time']}; {angles} ({how}){elbow}"

    def _bad(self, line, j, text, why, hint="") -> MotionError:
        name = self.header[j].strip() if j < len(self.header) else "?"
        return MotionError(f"motion file {self.path}, line {line}, column {j + 1} ({_quote(name)}): {why}, got "
                           f"{_quote(text)}{hint}")

    def chunks(self, size: int = CHUNK_ROWS, *, with_elbow: bool = False):
        """Yield ``(t, q)`` arrays of up to ``size`` samples: t [s], q (n, 3) [rad].

        ``with_elbow``: yield ``(t, q, elbow)`` instead, elbow (n,) [rad] or None without an
        elbow column.
        """
        if isinstance(size, bool) or not isinstance(size, int) or size < 1:
            raise MotionError(f"chunk size must be a positive integer, got {size!r}")
        if self._reader is None:
            raise MotionError(f"motion file {self.path} is closed")
        ncol = len(self.header)
        idx, scale, turn = self._index, self._scale, self._turn
        ej = idx[4] if self.has_elbow else -1
        rows, lines = [], []
        reader = self._reader
        while True:
            try:
                row = next(reader)
            except StopIteration:
                break
            except UnicodeDecodeError as err:
                raise self._decode_error(err, reader.line_num + 2) from err
            except csv.Error as err:
                raise MotionError(f"motion file {self.path}, line {reader.line_num + 1}: {err}") from err
            line = reader.line_num + 1  # the header was read before the reader started
            if not row or all(not c.strip() for c in row):
                continue
            if len(row) != ncol:
                what = "truncated row?" if len(row) < ncol else "a stray delimiter?"
                raise MotionError(f"motion file {self.path}, line {line}: {len(row)} fields, the header has {ncol} "
                                  f"({what})")
            vals = []
            for j, s, lim in zip(idx, scale, turn):
                text = row[j]
                try:
                    v = float(text)
                except ValueError:
                    hint = " (a decimal comma? use a point)" if "," in text else ""
                    raise self._bad(line, j, text, "not a number", hint) from None
                if not math.isfinite(v):
                    raise self._bad(line, j, text, "values must be finite")
                if j == ej and not self._elbow_range[0] - 1e-12 <= v <= self._elbow_range[1] + 1e-12:
                    unit = self.units["elbow_flexion"]
                    lo, hi = self._elbow_range_deg
                    raise self._bad(line, j, text, f"the elbow flexion must lie within {lo:g} to {hi:g} deg "
                                    f"({self._elbow_range[0]:.4g} to {self._elbow_range[1]:.4g} {unit}; 0 extended, "
                                    "positive flexion)",
                                    "; is the column in degrees?" if unit == "rad" else
                                    "; an included angle (180 deg with the arm straight) is 180 deg minus the "
                                    "flexion")
                if abs(v) > lim * (1.0 + 1e-9):
                    unit = self.units[next(k for k in _ANGLES if self.columns[k][0] == j)]
                    other = "degrees" if unit == "rad" else "a different unit"
                    raise self._bad(line, j, text, f"an angle must lie within one turn (+/-{lim:.6g} {unit})",
                                    f"; is the column in {other}?")
                vals.append(v * s)
            rows.append(vals)
            lines.append(line)
            if len(rows) >= size:
                yield self._emit(rows, lines, with_elbow)
                rows, lines = [], []
        if rows:
            yield self._emit(rows, lines, with_elbow)

    def _emit(self, rows, lines, with_elbow=False):
        a = np.array(rows, dtype=float)
        t = a[:, 0]
        prev = np.concatenate([[self._last_t], t[:-1]]) if self._last_t is not None else None
        d = t - prev if prev is not None else np.diff(t)
        bad = np.flatnonzero(d <= 0)
        if len(bad):
            k = int(bad[0]) + (0 if prev is not None else 1)
            before = self._last_line if (prev is not None and k == 0) else lines[k - 1]
            tj = self.columns["time"][0]
            raise MotionError(f"motion file {self.path}, line {lines[k]}, column {tj + 1} "
                              f"({_quote(self.header[tj].strip())}): time must increase strictly, got "
                              f"{t[k] / _TIME_UNITS[self.units['time']]:.9g} after "
                              f"{(t[k - 1] if k else self._last_t) / _TIME_UNITS[self.units['time']]:.9g} "
                              f"(line {before})")
        self._last_t, self._last_line = float(t[-1]), lines[-1]
        self.rows_read += len(t)
        q = a[:, 1:4]
        # largest magnitude of each angle column so far, in the column's own unit
        big = np.max(np.abs(q), axis=0) / np.array(self._scale[1:4])
        self.max_abs = big if self.max_abs is None else np.maximum(self.max_abs, big)
        if self.has_elbow:
            e_big = float(np.max(np.abs(a[:, 4]))) / self._scale[4]
            self.elbow_max_abs = e_big if self.elbow_max_abs is None else max(self.elbow_max_abs, e_big)
        if with_elbow:
            return t, q, (a[:, 4].copy() if self.has_elbow else None)
        return t, q

    def unit_warning(self) -> str | None:
        """A warning when columns read as degrees by default hold only values within +/-pi (radians?)."""
        out = []
        keys = [k for k in _ANGLES if self.unit_source[k] == "default"]
        if keys and self.max_abs is not None:
            big = {k: float(self.max_abs[_ANGLES.index(k)]) for k in keys}
            if 0.0 < max(big.values()) <= math.pi:
                out.append(f"motion file {self.path}: the angle columns "
                           f"{', '.join(self.columns[k][1].strip() for k in keys)} have no unit suffix and were read "
                           f"as degrees, but every value lies within +/-pi (largest {max(big.values()):.4g}); if they "
                           "are radians, give --radians or name them with _rad")
        if self.has_elbow and self.unit_source["elbow_flexion"] == "default" and self.elbow_max_abs is not None \
                and 0.0 < self.elbow_max_abs <= math.pi:
            out.append(f"motion file {self.path}: the elbow column "
                       f"{self.columns['elbow_flexion'][1].strip()} has no unit suffix and was read as degrees, but "
                       f"every value lies within +/-pi (largest {self.elbow_max_abs:.4g}: an almost straight arm); "
                       "if it is in radians, give --radians or name it elbow_flexion_rad")
        return "; ".join(out) or None

    def close(self):
        if self._f is not None:
            self._f.close()
            self._f = None
        self._reader = None

    def __enter__(self) -> "MotionCsv":
        return self

    def __exit__(self, *exc):
        self.close()
        return False


def read_motion_csv(path, *, degrees: bool | None = None):
    """(t, q) from a motion CSV file: t (N,) [s], q (N, 3) [rad] (format: :class:`MotionCsv`)."""
    with MotionCsv(path, degrees=degrees) as m:
        parts = list(m.chunks())
    n = sum(len(t) for t, _ in parts)
    if n < 2:
        raise MotionError(f"motion file {path} needs a header row and at least two samples, got {n}")
    return np.concatenate([t for t, _ in parts]), np.concatenate([q for _, q in parts])


def read_motion(path, *, degrees: bool | None = None, markers=None, side: str = "right", elbow: str = "auto"):
    """A motion file of any supported format, chosen by its extension (.csv, .mot, .sto, .c3d, .trc).

    Returns a :class:`shoulder_ros.motion_files.MotionFile` (``t``, ``q``, for a tracked
    scapula ``scapula``, and ``elbow`` when the file has an elbow angle and ``elbow`` is not
    ``"extended"``); a CSV is read by :class:`MotionCsv`.
    """
    from .motion_files import read_motion_file  # noqa: PLC0415 - it imports this module

    return read_motion_file(path, degrees=degrees, markers=markers, side=side, elbow=elbow)
