"""Muscle fibre force-length properties: how much force a line can add at its current length.

A line's maximal force ``k PCSA`` is its strength at the optimal fibre length. Away from it the
active force a fibre can develop falls (active force-length curve) and a fibre stretched past
its optimal length pulls by itself (passive force-length curve). With a rigid tendon the
fibre length follows from the muscle-tendon length ``L``:

    l_M cos(alpha) = L - l_TS,   l_M sin(alpha) = l_opt sin(alpha_opt)   (constant-height pennation)

``l_opt`` the optimal fibre length, ``l_TS`` the tendon slack length, ``alpha_opt`` the pennation
at the optimal length (the reference model's values, per reference line). The curves are those
of Thelen (2003, J Biomech Eng 125:70), the defaults of OpenSim's ``Thelen2003Muscle``
(``KshapeActive`` 0.45, ``KshapePassive`` 5, ``FmaxMuscleStrain`` 0.6):

    f_L(l) = exp(-(l - 1)^2 / 0.45)
    f_PE(l) = (exp(5 (l - 1) / 0.6) - 1) / (exp(5) - 1)  for l > 1, else 0

with ``l = l_M / l_opt``, or the reference model's own curves (``millard_2012``: OpenSim's
ActiveForceLengthCurve and FiberForceLengthCurve of Millard et al. 2013, J Biomech Eng
135:021005, with the reference model's properties: active force from 0.4441 to 1.8123 optimal
lengths, passive force 0 at the optimal length and 1 at 70 % strain, linear beyond), sampled
every 0.005 optimal lengths by ``tools/derive_fibres.py`` and interpolated linearly (the
passive curve extrapolated with its last slope). Both act along the tendon (times ``cos(alpha)``).

Muscle-tendon lengths, per reference line, one of two ways (the data file says which):

* ``path_length_fit``: the reference model's own path length (OpenSim, every via point and wrap
  surface), fitted by least squares as a quadratic polynomial in the nine entries of the
  glenohumeral rotation ``R_scapula_humerus`` (ISB frames; 55 coefficients, the
  monomials of :func:`rotation_features`) over a grid of OpenSim's glenohumeral coordinates.
  Used for the lines from the scapula to the humerus, whose length depends on that rotation
  only (the rotator cuff, deltoid, teres major, coracobrachialis). Bounded for every rotation.
* ``path_length_offset_m``: the project's path length of the line's element plus the constant
  that makes it equal to OpenSim's length at the reference model's default coordinates (the
  lines from the thorax or clavicle, whose length also moves with the girdle, and the
  biarticular ones).

The straight effective lines over the head sphere reproduce the moment arms but not the
lengths of the multi-line cuff elements well enough for an exponential passive curve (one line
stands for two or three reference lines: normalised fibre lengths up to 0.6 off for the
infraspinatus over 18 test poses, 0.25 for the subscapularis at 90 deg of abduction and 90 deg
of external rotation), which
is why the fit is used there. The data file (``config/muscle_fibres_default.yaml``) is derived
by ``tools/derive_fibres.py`` for the default anatomy; an element's active factor is the mean
over its reference lines weighted by their maximal isometric forces, its passive force the sum
of theirs scaled to the element's maximal force. This module never imports OpenSim.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .compiled import fibre_factors
from .validation import ConfigError, as_float, quote, read_yaml, require

__all__ = ["FIBRES_SCHEMA", "CURVES", "THELEN_GAMMA", "THELEN_K_PE", "THELEN_E0", "active_force_length",
           "passive_force_length", "fibre_length", "rotation_features", "N_FEATURES", "MuscleFibres", "load_fibres",
           "default_fibres_file"]

FIBRES_SCHEMA = "shoulder_ros.fibres/1"
#: force-length curve sets: Thelen 2003 (closed form), the reference model's Millard 2012 curves (table)
CURVES = ("thelen_2003", "millard_2012")
#: Thelen (2003) active force-length shape factor (OpenSim Thelen2003Muscle KshapeActive)
THELEN_GAMMA = 0.45
#: Thelen (2003) passive exponential shape factor (OpenSim Thelen2003Muscle KshapePassive)
THELEN_K_PE = 5.0
#: Thelen (2003) passive muscle strain at one maximal isometric force (FmaxMuscleStrain, young adults)
THELEN_E0 = 0.6
_LINE_KEYS = ("name", "max_isometric_force_n", "optimal_fibre_length_m", "tendon_slack_length_m",
              "pennation_deg", "path_length_offset_m", "path_length_fit", "fit_rms_m", "fit_max_m")
_IU = np.triu_indices(9)
#: number of monomials of :func:`rotation_features` (1, the 9 entries, their 45 products)
N_FEATURES = 1 + 9 + len(_IU[0])


def rotation_features(R):
    """Monomials [1, r_k, r_k r_l (k <= l)] of the row-major entries r of R, (..., 55)."""
    r = np.asarray(R, dtype=float).reshape(np.shape(R)[:-2] + (9,))
    quad = (r[..., :, None] * r[..., None, :])[..., _IU[0], _IU[1]]
    return np.concatenate([np.ones(r.shape[:-1] + (1,)), r, quad], axis=-1)


def active_force_length(l):
    """Thelen (2003) active force-length factor at normalised fibre length ``l`` (array or float)."""
    l = np.asarray(l, dtype=float)
    return np.exp(-(l - 1.0) ** 2 / THELEN_GAMMA)


def passive_force_length(l):
    """Thelen (2003) passive force [fraction of the maximal isometric force]; zero at and below 1."""
    l = np.asarray(l, dtype=float)
    x = np.maximum(l - 1.0, 0.0)
    return np.expm1(THELEN_K_PE * x / THELEN_E0) / math.expm1(THELEN_K_PE)


def fibre_length(L, optimal, slack, pennation):
    """(normalised fibre length, cos of the pennation) of a rigid-tendon line of length ``L`` [m].

    Constant-height pennation ``l_M sin(alpha) = l_opt sin(alpha_opt)``. A muscle-tendon length at
    or below the tendon slack length leaves the fibre at its height (``cos(alpha)`` 0 for a
    pennated line; fibre length 0 for one without pennation), so both are continuous in ``L``.
    """
    L = np.asarray(L, dtype=float)
    c = np.maximum(L - slack, 0.0)
    h = optimal * np.sin(pennation)
    lm = np.hypot(c, h)
    cos_a = np.where(h > 0.0, c / np.where(lm > 0.0, lm, 1.0), 1.0)
    return lm / optimal, cos_a


@dataclass(frozen=True)
class MuscleFibres:
    """Reference lines of each muscle element, as flat arrays (one entry per reference line)."""

    element: np.ndarray  # (R,) index of the model muscle the line belongs to
    names: tuple  # (R,) reference line names
    weight: np.ndarray  # (R,) the line's share of its element's maximal isometric force
    optimal: np.ndarray  # (R,) optimal fibre length [m]
    slack: np.ndarray  # (R,) tendon slack length [m]
    pennation: np.ndarray  # (R,) pennation at the optimal length [rad]
    offset: np.ndarray  # (R,) muscle-tendon length minus the element's path length [m] (lines without a fit)
    n_muscles: int
    source: str = ""
    fit_lines: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))  # (F,) lines with the fit
    fit_coef: np.ndarray = field(default_factory=lambda: np.zeros((N_FEATURES, 0)))  # (55, F) [m], scaled
    curves: str = "thelen_2003"  # one of CURVES
    table: tuple = ()  # millard_2012: (normalised lengths, active, passive) arrays

    def curve_values(self, l):
        """(active, passive) force-length factors at normalised fibre lengths ``l`` (the set's curves)."""
        if self.curves == "thelen_2003":
            return active_force_length(l), passive_force_length(l)
        x, a, p = self.table
        l = np.asarray(l, dtype=float)
        pas = np.interp(l, x, p, left=0.0)
        beyond = l > x[-1]
        if np.any(beyond):  # the passive curve is linear beyond its table
            pas = np.where(beyond, p[-1] + (l - x[-1]) * ((p[-1] - p[-2]) / (x[-1] - x[-2])), pas)
        return np.interp(l, x, a, left=0.0, right=0.0), pas

    @property
    def membership(self) -> np.ndarray:
        """(R, n_muscles) 0/1 matrix: line r belongs to muscle j."""
        M = np.zeros((len(self.element), self.n_muscles))
        M[np.arange(len(self.element)), self.element] = 1.0
        return M

    def line_lengths(self, lengths, R_scapula_humerus=None):
        """Muscle-tendon length [m] of every reference line, (..., R).

        ``lengths``: the elements' path lengths [m], (..., n_muscles); ``R_scapula_humerus``
        (..., 3, 3): needed when some lines use the fit.
        """
        L = np.asarray(lengths, dtype=float)[..., self.element] + self.offset
        if len(self.fit_lines):
            if R_scapula_humerus is None:
                raise ValueError("the glenohumeral rotation is needed for the fitted path lengths")
            L[..., self.fit_lines] = rotation_features(R_scapula_humerus) @ self.fit_coef
        return L

    def normalised_lengths(self, lengths, R_scapula_humerus=None):
        """Normalised fibre length and cos(pennation) of every reference line, (..., R)."""
        return fibre_length(self.line_lengths(lengths, R_scapula_humerus), self.optimal, self.slack, self.pennation)

    def factors(self, lengths, R_scapula_humerus=None):
        """(active factor, passive force / maximal force) per muscle, each (..., n_muscles).

        ``lengths``: the elements' path lengths [m], (..., n_muscles); ``R_scapula_humerus``:
        the glenohumeral rotation (..., 3, 3), for the fitted lines. The active factor is the
        force-weighted mean of ``f_L cos(alpha)`` over the element's lines (1 at the optimal
        length without pennation); the passive force is ``sum w f_PE cos(alpha)`` (a fraction of
        the element's maximal force ``k PCSA``). Compiled (:func:`.compiled.fibre_factors`); the
        same as :meth:`curve_values` of :meth:`normalised_lengths` to rounding (tested).
        """
        k = self._constants()
        if k["fit"] and R_scapula_humerus is None:
            raise ValueError("the glenohumeral rotation is needed for the fitted path lengths")
        L = np.asarray(lengths, dtype=float)
        flat = np.ascontiguousarray(L.reshape(-1, L.shape[-1]))
        R = np.zeros((len(flat), 3, 3)) if R_scapula_humerus is None else \
            np.ascontiguousarray(np.broadcast_to(np.asarray(R_scapula_humerus, dtype=float), L.shape[:-1] + (3, 3))
                                 ).reshape(-1, 3, 3)
        fa, fp = self.factors_rows(flat, R)
        return fa.reshape(L.shape), fp.reshape(L.shape)

    def factors_rows(self, lengths, R):
        """:meth:`factors` of N samples given as the compiled stages hold them: ``lengths`` (N, M)
        and ``R`` (N, 3, 3) contiguous arrays; returns (N, M) each."""
        k = self._constants()
        fa, fp = np.zeros(lengths.shape), np.zeros(lengths.shape)
        fibre_factors(lengths, R, k["Gi"], k["Gv"], self.slack, k["h2"], k["straight"], self.weight, k["inv_opt"],
                      k["M"], self.curves == "millard_2012", k["x"], k["a"], k["x_p"], k["p"], k["thelen"], fa, fp)
        return fa, fp

    def _constants(self) -> dict:
        """Constants of :meth:`factors` (:func:`.compiled.fibre_factors`), computed once (cached on the instance).

        ``G``: one matrix mapping [element lengths, 1, r, r r^T] (r the row-major glenohumeral
        rotation) to every line's muscle-tendon length: the element's length plus the offset for
        the lines without a fit, the polynomial (the products r_k r_l for k <= l) for the others;
        kept as each line's nonzero coefficients (``Gi`` indices, ``Gv`` values, in the features'
        order): a line without a fit has two.
        """
        k = self.__dict__.get("_k")
        if k is None:
            n, R = self.n_muscles, len(self.element)
            G = np.zeros((n + 1 + 9 + 81, R))
            G[self.element, np.arange(R)] = 1.0
            G[n] = self.offset
            for c, r in enumerate(self.fit_lines):
                G[:, r] = 0.0
                G[n:n + 10, r] = self.fit_coef[:10, c]
                G[n + 10 + _IU[0] * 9 + _IU[1], r] = self.fit_coef[10:, c]
            h = self.optimal * np.sin(self.pennation)
            K = max(1, int((G != 0.0).sum(axis=0).max()))
            Gi, Gv = np.zeros((R, K), dtype=np.int64), np.zeros((R, K))
            for r in range(R):  # each line's nonzero coefficients, in the features' order
                nz = np.flatnonzero(G[:, r])
                Gi[r, :len(nz)], Gv[r, :len(nz)] = nz, G[nz, r]
            k = {"M": np.ascontiguousarray(self.membership, dtype=float), "Gi": Gi, "Gv": Gv, "h2": h * h,
                 "straight": (h == 0.0).astype(float), "inv_opt": 1.0 / self.optimal, "fit": bool(len(self.fit_lines)),
                 "thelen": np.array([THELEN_GAMMA, THELEN_K_PE / THELEN_E0, math.expm1(THELEN_K_PE)]),
                 "x": np.zeros(2), "a": np.zeros(2), "x_p": np.zeros(2), "p": np.zeros(2)}
            if self.curves == "millard_2012":  # the passive curve's last slope, carried far out
                x, a, p = self.table
                far = x[-1] + 1e3
                k["x"], k["a"] = np.ascontiguousarray(x, dtype=float), np.ascontiguousarray(a, dtype=float)
                k["x_p"] = np.r_[x, far]
                k["p"] = np.r_[p, p[-1] + 1e3 * (p[-1] - p[-2]) / (x[-1] - x[-2])]
            object.__setattr__(self, "_k", k)
        return k


def default_fibres_file() -> Path:
    from .config import config_dir  # noqa: PLC0415

    return config_dir() / "muscle_fibres_default.yaml"


def _curve_table(data, src) -> tuple:
    """(x, active, passive) of ``curve_tables.millard_2012``, checked."""
    f = "curve_tables.millard_2012"
    tables = data.get("curve_tables")
    table = tables.get("millard_2012") if isinstance(tables, dict) else None
    if not isinstance(table, dict):
        raise ConfigError(f"{f} (in {src}) is missing: the millard_2012 curves need their table")
    extra = sorted(set(table) - {"source", "normalised_length", "active", "passive"})
    if extra:
        raise ConfigError(f"unknown key {extra[0]!r} in {f} (in {src})")
    cols = []
    for key in ("normalised_length", "active", "passive"):
        v = require(table, key, f"{f}.{key}", src)
        if not isinstance(v, list) or not 2 <= len(v) <= 10000:
            raise ConfigError(f"{f}.{key} (in {src}) must be a list of 2 to 10000 numbers, got {quote(v)}")
        cols.append(np.array([as_float(x, f"{f}.{key}[{i}]", source=src, minimum=0.0, maximum=100.0)
                              for i, x in enumerate(v)]))
    x, a, p = cols
    if not (len(x) == len(a) == len(p)):
        raise ConfigError(f"{f} (in {src}): normalised_length, active and passive must have the same length")
    if np.any(np.diff(x) <= 0.0):
        raise ConfigError(f"{f}.normalised_length (in {src}) must increase strictly")
    if np.any(np.diff(p) < 0.0):
        raise ConfigError(f"{f}.passive (in {src}) must not decrease (a passive force grows with stretch)")
    if a.max() > 1.5:
        raise ConfigError(f"{f}.active (in {src}) must stay within 0 to 1.5, got up to {a.max():g}")
    return x, a, p


def load_fibres(path, muscle_names, anatomy_name=None, geometry_scale: float = 1.0,
                curves: str = "thelen_2003") -> MuscleFibres:
    """Fibre data for the muscles ``muscle_names`` from a ``shoulder_ros.fibres/1`` file.

    Every muscle must be listed with at least one line; lengths are multiplied by
    ``geometry_scale``. A left shoulder needs nothing more: in the ISB mirrored frames its
    glenohumeral rotation has the right side's numbers for the same motion. ``anatomy_name``:
    when given, it must equal the file's ``anatomy`` (the offsets belong to that anatomy's
    lines). Raises ConfigError naming the file and field.
    """
    path = Path(path)
    src = str(path)
    data = read_yaml(path, "muscle fibre file")
    if not isinstance(data, dict):
        raise ConfigError(f"muscle fibre file {src} must hold a mapping, got {quote(data)}")
    if data.get("schema") != FIBRES_SCHEMA:
        raise ConfigError(f"schema (in {src}) must be {FIBRES_SCHEMA!r}, got {quote(data.get('schema'))}")
    unknown = sorted(set(data) - {"schema", "anatomy", "source", "curve_tables", "muscles"})
    if unknown:
        raise ConfigError(f"unknown key(s) {', '.join(map(str, unknown))} (in {src})")
    if curves not in CURVES:
        raise ConfigError(f"force-length curves must be one of {', '.join(CURVES)}, got {quote(curves)}")
    table = _curve_table(data, src) if curves == "millard_2012" else ()
    if anatomy_name is not None and data.get("anatomy") != anatomy_name:
        raise ConfigError(f"anatomy (in {src}) is {quote(data.get('anatomy'))}: the path-length offsets belong to "
                          f"that anatomy's lines, not to {anatomy_name!r}")
    muscles = require(data, "muscles", "muscles", src)
    if not isinstance(muscles, dict):
        raise ConfigError(f"muscles (in {src}) must be a mapping, got {quote(muscles)}")
    scale = float(geometry_scale)
    rows = []
    for j, name in enumerate(muscle_names):
        f = f"muscles.{name}"
        entry = require(muscles, name, f, src)
        lines = entry.get("lines") if isinstance(entry, dict) else None
        if not isinstance(lines, list) or not lines:
            raise ConfigError(f"{f}.lines (in {src}) must be a non-empty list, got {quote(lines)}")
        for k, line in enumerate(lines):
            g = f"{f}.lines[{k}]"
            if not isinstance(line, dict):
                raise ConfigError(f"{g} (in {src}) must be a mapping, got {quote(line)}")
            extra = sorted(set(line) - set(_LINE_KEYS))
            if extra:
                raise ConfigError(f"unknown key {extra[0]!r} in {g} (in {src})")
            lname = require(line, "name", g + ".name", src)
            if not isinstance(lname, str) or not lname:
                raise ConfigError(f"{g}.name (in {src}) must be a name, got {quote(lname)}")
            fmax = as_float(require(line, "max_isometric_force_n", g + ".max_isometric_force_n", src),
                            g + ".max_isometric_force_n", source=src, minimum=0.0, maximum=1e5, strict_min=True)
            lopt = as_float(require(line, "optimal_fibre_length_m", g + ".optimal_fibre_length_m", src),
                            g + ".optimal_fibre_length_m", source=src, minimum=0.0, maximum=1.0, strict_min=True)
            lts = as_float(require(line, "tendon_slack_length_m", g + ".tendon_slack_length_m", src),
                           g + ".tendon_slack_length_m", source=src, minimum=0.0, maximum=2.0)
            pen = as_float(require(line, "pennation_deg", g + ".pennation_deg", src), g + ".pennation_deg",
                           source=src, minimum=0.0, maximum=60.0)
            if ("path_length_offset_m" in line) == ("path_length_fit" in line):
                raise ConfigError(f"{g} (in {src}) must give exactly one of path_length_offset_m and path_length_fit")
            fit = None
            if "path_length_fit" in line:
                fit = line["path_length_fit"]
                if not isinstance(fit, list) or len(fit) != N_FEATURES:
                    raise ConfigError(f"{g}.path_length_fit (in {src}) must be a list of {N_FEATURES} numbers, "
                                      f"got {quote(fit)}")
                fit = np.array([as_float(v, f"{g}.path_length_fit[{i}]", source=src, minimum=-100.0, maximum=100.0)
                                for i, v in enumerate(fit)])
                off = 0.0
            else:
                off = as_float(line["path_length_offset_m"], g + ".path_length_offset_m", source=src, minimum=-1.0,
                               maximum=1.0)
            for key in ("fit_rms_m", "fit_max_m"):
                if key in line:
                    as_float(line[key], f"{g}.{key}", source=src, minimum=0.0, maximum=1.0)
            rows.append((j, lname, fmax, lopt * scale, lts * scale, math.radians(pen), off * scale,
                         None if fit is None else fit * scale))
    extra = sorted(set(muscles) - set(muscle_names))
    del extra  # a file may describe more lines than the muscle set uses (the paper's six of the 17)
    el = np.array([r[0] for r in rows], dtype=int)
    fmax = np.array([r[2] for r in rows])
    total = np.zeros(len(muscle_names))
    np.add.at(total, el, fmax)
    fit_lines = np.array([k for k, r in enumerate(rows) if r[7] is not None], dtype=int)
    fit_coef = np.stack([rows[k][7] for k in fit_lines], 1) if len(fit_lines) else np.zeros((N_FEATURES, 0))
    return MuscleFibres(element=el, names=tuple(r[1] for r in rows), weight=fmax / total[el],
                        optimal=np.array([r[3] for r in rows]), slack=np.array([r[4] for r in rows]),
                        pennation=np.array([r[5] for r in rows]), offset=np.array([r[6] for r in rows]),
                        n_muscles=len(muscle_names), source=src, fit_lines=fit_lines, fit_coef=fit_coef,
                        curves=curves, table=table)
