"""Model settings: one validated object, loaded from the same YAML by the node and the tools.

A model file (schema ``shoulder_ros.model/1``, see ``config/model.yaml``) names an anatomy file
and holds the settings below, grouped in sections. Every setting can be overridden by its flat
name (``ShoulderModel.from_config(path, body_mass_kg=80, side="left")``).

==================  ===================  =========================================================
flat name           file key             meaning
==================  ===================  =========================================================
side                side                 shoulder computed: right or left (ISB mirrored frames)
body_mass_kg        subject.body_mass_kg subject mass [kg]; null: the anatomy's
sex                 subject.sex          male or female (de Leva tables); null: the anatomy's
arm_length_m        subject.arm_length_m shoulder to hand end [m]; null: de Leva mean for the sex
max_stress          muscles.max_stress_pa  maximum muscle stress k [Pa]; null: the anatomy's
geometry_scale      anatomy_scale        multiplies the joint geometry; null: the anatomy's
head_radius_m       humeral_head_radius_m  head sphere radius [m]; null: the anatomy's
muscle_set          muscles.set          named set of muscle lines of the anatomy (paper, extended); null: the anatomy's default
rhythm_model        rhythm.model         scapulohumeral rhythm: inman_2to1 (the paper's) or de_groot_brand_2001 (3-D)
rhythm_ratio        rhythm.ratio         inman_2to1: glenohumeral : scapular elevation above the onset (2)
rhythm_onset_deg    rhythm.onset_deg     inman_2to1: elevation where the scapula starts to rotate (30)
gravity_direction   gravity.direction    gravity direction in the thorax frame (normalised)
gravity_mps2        gravity.acceleration_mps2  magnitude [m/s^2]
hand_load_kg        loads.hand_load_kg   mass held in the hand [kg]
threshold_deg       stability.threshold_deg   anterior margin below which the state is UNSTABLE
min_compression_bw  stability.min_compression_bw  compression below which there is no valid estimate
hysteresis_deg      stability.hysteresis_deg  margin above threshold needed to return to STABLE
stability_measure   stability.measure    what the state judges: margin (the paper's angle) or capacity (see below)
capacity_threshold  stability.capacity_threshold  capacity measure: capacity used above which the state is UNSTABLE
capacity_hysteresis stability.capacity_hysteresis capacity measure: how far below the threshold to return to STABLE
muscle_force_length stability.muscle_force_length capacity measure: maximal forces at the fibre length, passive forces (see below)
force_length_curves stability.force_length_curves muscle_force_length: millard_2012 (the reference model's) or thelen_2003
cutoff_hz           differentiation.cutoff_hz  rate estimator bandwidth [Hz]
max_gap_s           differentiation.max_gap_s  a longer stamp gap restarts the estimator [s]
session_gap_s       stream.session_gap_s  a longer stamp gap is a pause between sessions, not loss [s]
load_sharing_mode   load_sharing.mode    paper (the paper's method), constrained or penalty
penalty_weight      load_sharing.penalty_weight  penalty mode: weight of the squared violation
region_sides        load_sharing.region_sides    sides of the polygon approximating the region
stability_demand    load_sharing.stability_demand  compute the stability demand (extra solve)
==================  ===================  =========================================================

Load-sharing modes: ``paper`` minimises the sum of squared muscle stresses under the moment
balance and the bounds (the paper's method). ``constrained`` also keeps the contact-force
direction inside the glenoid's stability region, approximated by an inscribed polygon of
``region_sides`` linear constraints (a QP). ``penalty`` adds ``penalty_weight`` times the
squared distance of the force outside that polygon (in body weights, through slack variables)
to the cost: zero cost inside. The stability demand is the extra effort (sum of squared
stresses) of the constrained solution over the paper solution.

Stability measures: ``margin`` judges the anterior stability margin of the contact force (its
anterior balance stability angle minus its anterior angle) against ``threshold_deg``, the
paper's reading. ``capacity`` judges the anterior stability capacity used: the least fraction
of every muscle's maximal force that muscle forces need to balance the arm and keep the contact
force inside the anterior limit of the stability region (see ``docs/model.md``); the state is
UNSTABLE above ``capacity_threshold`` (1: the muscles cannot do it at all). With
``muscle_force_length`` (capacity measure only) each line's maximal force in that problem is
scaled by its active force-length factor at its current fibre length and stretched lines add
their passive force (``force_length_curves``: the reference model's Millard 2012 curves or
Thelen's 2003; the reference model's fibre data: ``shoulder_ros.model.fibres``,
``config/muscle_fibres_default.yaml``).

Presets are model files shipped in the config directory (:data:`PRESETS`): ``default`` (the
validated model) and ``paper`` (the paper's six lines, 2:1 rhythm and minimum squared stress).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .validation import ConfigError, as_bool, as_choice, as_float, as_vector, quote, read_yaml

__all__ = ["Settings", "load_model_file", "DEFAULT_MODEL_FILE", "config_dir", "LOAD_SHARING_MODES", "PRESETS",
           "preset_file", "RHYTHM_MODELS", "STABILITY_MEASURES", "Bound", "BOUNDS"]

LOAD_SHARING_MODES = ("paper", "constrained", "penalty")
RHYTHM_MODELS = ("inman_2to1", "de_groot_brand_2001")
STABILITY_MEASURES = ("margin", "capacity")
#: force-length curve sets of muscle_force_length (see .fibres.CURVES)
FORCE_LENGTH_CURVES = ("millard_2012", "thelen_2003")
#: preset name -> model file in the config directory
PRESETS = {"default": "model.yaml", "paper": "model_paper.yaml"}
MODEL_SCHEMA = "shoulder_ros.model/1"
#: shortest session gap [s]: a pause must be longer than any dropout counted as loss
SESSION_GAP_MIN_S = 0.5


@dataclass(frozen=True)
class Bound:
    """The range of a numeric setting: [minimum, maximum], or (minimum, maximum] with ``strict_min``.

    ``integer``: a whole number (otherwise a float); ``unit``: its unit, as the parameters show it.
    ``ranged``: False when the value has a further bound that depends on another setting, so the
    fixed range alone does not say what is accepted (not shown as a parameter range).
    """

    minimum: float
    maximum: float
    strict_min: bool = False
    integer: bool = False
    unit: str = ""
    ranged: bool = True


#: flat name -> bounds of every numeric setting: the one declaration, checked by
#: :meth:`Settings.validated` and shown as the ranges of the node's parameters (shoulder_ros.runtime)
BOUNDS = {
    "body_mass_kg": Bound(1.0, 500.0, unit="kg"),
    "arm_length_m": Bound(0.2, 1.5, unit="m"),
    "max_stress": Bound(1e4, 1e7, unit="Pa"),
    "geometry_scale": Bound(0.3, 3.0),
    "head_radius_m": Bound(0.005, 0.06, unit="m"),
    "rhythm_ratio": Bound(0.1, 100.0),
    "rhythm_onset_deg": Bound(0.0, 180.0, unit="deg"),
    "gravity_mps2": Bound(0.0, 100.0, unit="m/s^2"),
    "hand_load_kg": Bound(0.0, 200.0, unit="kg"),
    "threshold_deg": Bound(-90.0, 90.0, unit="deg"),
    "min_compression_bw": Bound(0.0, 10.0, unit="BW"),
    "hysteresis_deg": Bound(0.0, 45.0, unit="deg"),
    "capacity_threshold": Bound(0.0, 5.0, strict_min=True),
    "capacity_hysteresis": Bound(0.0, 1.0, ranged=False),  # and below capacity_threshold
    "cutoff_hz": Bound(0.0, 1000.0, strict_min=True, unit="Hz"),
    "max_gap_s": Bound(0.0, 60.0, strict_min=True, unit="s"),
    "session_gap_s": Bound(SESSION_GAP_MIN_S, 86400.0, unit="s"),
    "penalty_weight": Bound(0.0, 1e9),
    "region_sides": Bound(4, 256, integer=True),
}


def config_dir() -> Path:
    """The directory holding the default model and anatomy files."""
    import os  # noqa: PLC0415
    import sys  # noqa: PLC0415

    here = Path(__file__).resolve().parent
    # source tree (editable install), then a pip install's data files, then an ament install
    candidates = [here.parents[1] / "config", Path(sys.prefix) / "share" / "shoulder_ros" / "config"]
    # installed by colcon/ament: share/shoulder_ros/config of the prefix whose ament resource index
    # lists the package (what ament_index_python looks up, read here without importing ROS)
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        share = Path(prefix) / "share"
        if prefix and (share / "ament_index" / "resource_index" / "packages" / "shoulder_ros").is_file():
            candidates.append(share / "shoulder_ros" / "config")
            break
    for c in candidates:
        if (c / "model.yaml").is_file():
            return c
    raise ConfigError("cannot find the default model file model.yaml (looked in "
                      + ", ".join(str(c) for c in candidates) + ")")


def DEFAULT_MODEL_FILE() -> Path:  # noqa: N802 - reads like a constant at call sites
    return config_dir() / PRESETS["default"]


def preset_file(name) -> Path:
    """The model file of preset ``name`` (a key of :data:`PRESETS`)."""
    if not isinstance(name, str) or name not in PRESETS:
        shown = repr(name) if len(repr(name)) <= 80 else repr(name)[:77] + "..."
        raise ConfigError(f"preset must be one of {', '.join(PRESETS)}, got {shown}")
    return config_dir() / PRESETS[name]


@dataclass(frozen=True)
class Settings:
    """Validated model settings (SI units inside; degrees only in the names that say so)."""

    side: str = "right"
    body_mass_kg: float | None = None
    sex: str | None = None
    arm_length_m: float | None = None
    max_stress: float | None = None
    geometry_scale: float | None = None
    head_radius_m: float | None = None
    muscle_set: str | None = None
    rhythm_model: str = "inman_2to1"
    rhythm_ratio: float = 2.0
    rhythm_onset_deg: float = 30.0
    gravity_direction: tuple = (0.0, -1.0, 0.0)
    gravity_mps2: float = 9.80665
    hand_load_kg: float = 0.0
    threshold_deg: float = 0.0
    min_compression_bw: float = 0.02
    hysteresis_deg: float = 2.0
    stability_measure: str = "margin"
    capacity_threshold: float = 1.0
    capacity_hysteresis: float = 0.05
    muscle_force_length: bool = False
    force_length_curves: str = "millard_2012"
    cutoff_hz: float = 10.0
    max_gap_s: float = 0.25
    session_gap_s: float = 2.0
    load_sharing_mode: str = "paper"
    penalty_weight: float = 1.0
    region_sides: int = 16
    stability_demand: bool = True
    extra: dict = field(default_factory=dict, compare=False, repr=False)

    @property
    def gravity_thorax(self) -> np.ndarray:
        """Gravitational acceleration vector in the thorax frame [m/s^2]."""
        d = np.asarray(self.gravity_direction, dtype=float)
        return self.gravity_mps2 * d / np.linalg.norm(d)

    def validated(self, source: str = "settings") -> "Settings":
        """A copy with every value checked and normalised; raises ConfigError naming the field.

        Numeric values are checked against :data:`BOUNDS`.
        """
        s = source

        def num(name):
            b = BOUNDS[name]
            return as_float(getattr(self, name), name, source=s, minimum=b.minimum, maximum=b.maximum,
                            strict_min=b.strict_min)

        opt = lambda name: None if getattr(self, name) is None else num(name)  # noqa: E731
        out = {}
        out["side"] = as_choice(self.side, "side", ("right", "left"), source=s)
        out["body_mass_kg"] = opt("body_mass_kg")
        out["sex"] = None if self.sex is None else as_choice(self.sex, "sex", ("male", "female"), source=s)
        out["arm_length_m"] = opt("arm_length_m")
        out["max_stress"] = opt("max_stress")
        out["geometry_scale"] = opt("geometry_scale")
        out["head_radius_m"] = opt("head_radius_m")
        if self.muscle_set is not None and (not isinstance(self.muscle_set, str) or not self.muscle_set
                                            or len(self.muscle_set) > 64):
            raise ConfigError(f"muscle_set (in {s}) must be a muscle-set name, got {str(self.muscle_set)[:80]!r}")
        out["rhythm_model"] = as_choice(self.rhythm_model, "rhythm_model", RHYTHM_MODELS, source=s)
        out["rhythm_ratio"] = num("rhythm_ratio")
        out["rhythm_onset_deg"] = num("rhythm_onset_deg")
        g = as_vector(self.gravity_direction, "gravity_direction", source=s, nonzero=True)
        out["gravity_direction"] = tuple((g / np.linalg.norm(g)).tolist())
        for name in ("gravity_mps2", "hand_load_kg", "threshold_deg", "min_compression_bw", "hysteresis_deg"):
            out[name] = num(name)
        out["stability_measure"] = as_choice(self.stability_measure, "stability_measure", STABILITY_MEASURES, source=s)
        out["capacity_threshold"] = num("capacity_threshold")
        out["capacity_hysteresis"] = num("capacity_hysteresis")
        if out["capacity_hysteresis"] >= out["capacity_threshold"]:
            raise ConfigError(f"capacity_hysteresis (in {s}) must be smaller than capacity_threshold "
                              f"({out['capacity_threshold']:g}), got {out['capacity_hysteresis']:g}")
        out["muscle_force_length"] = as_bool(self.muscle_force_length, "muscle_force_length", source=s)
        if out["muscle_force_length"] and out["stability_measure"] != "capacity":
            raise ConfigError(f"muscle_force_length (in {s}) acts on the capacity measure only: it needs "
                              f"stability_measure capacity, got {out['stability_measure']!r}")
        out["force_length_curves"] = as_choice(self.force_length_curves, "force_length_curves", FORCE_LENGTH_CURVES,
                                               source=s)
        for name in ("cutoff_hz", "max_gap_s", "session_gap_s"):
            out[name] = num(name)
        out["load_sharing_mode"] = as_choice(self.load_sharing_mode, "load_sharing_mode", LOAD_SHARING_MODES, source=s)
        out["penalty_weight"] = num("penalty_weight")
        sides, b = self.region_sides, BOUNDS["region_sides"]
        if isinstance(sides, bool) or not isinstance(sides, (int, np.integer)) or not (
                b.minimum <= int(sides) <= b.maximum):
            raise ConfigError(f"region_sides (in {s}) must be an integer from {b.minimum} to {b.maximum}, "
                              f"got {quote(sides)}")
        out["region_sides"] = int(sides)
        out["stability_demand"] = as_bool(self.stability_demand, "stability_demand", source=s)
        return dataclasses.replace(self, **out)

    @property
    def threshold(self) -> float:
        return math.radians(self.threshold_deg)

    @property
    def hysteresis(self) -> float:
        return math.radians(self.hysteresis_deg)

    def with_overrides(self, source: str = "overrides", **overrides) -> "Settings":
        names = {f.name for f in dataclasses.fields(self)} - {"extra"}
        unknown = sorted(set(overrides) - names)
        if unknown:
            raise ConfigError(f"unknown setting(s) {', '.join(unknown)} (in {source}); known: {', '.join(sorted(names))}")
        return dataclasses.replace(self, **overrides).validated(source)


# file section/key -> flat name
_FILE_KEYS = {
    ("side",): "side",
    ("subject", "body_mass_kg"): "body_mass_kg",
    ("subject", "sex"): "sex",
    ("subject", "arm_length_m"): "arm_length_m",
    ("muscles", "max_stress_pa"): "max_stress",
    ("anatomy_scale",): "geometry_scale",
    ("humeral_head_radius_m",): "head_radius_m",
    ("muscles", "set"): "muscle_set",
    ("rhythm", "model"): "rhythm_model",
    ("rhythm", "ratio"): "rhythm_ratio",
    ("rhythm", "onset_deg"): "rhythm_onset_deg",
    ("gravity", "direction"): "gravity_direction",
    ("gravity", "acceleration_mps2"): "gravity_mps2",
    ("loads", "hand_load_kg"): "hand_load_kg",
    ("stability", "threshold_deg"): "threshold_deg",
    ("stability", "min_compression_bw"): "min_compression_bw",
    ("stability", "hysteresis_deg"): "hysteresis_deg",
    ("stability", "measure"): "stability_measure",
    ("stability", "capacity_threshold"): "capacity_threshold",
    ("stability", "capacity_hysteresis"): "capacity_hysteresis",
    ("stability", "muscle_force_length"): "muscle_force_length",
    ("stability", "force_length_curves"): "force_length_curves",
    ("differentiation", "cutoff_hz"): "cutoff_hz",
    ("differentiation", "max_gap_s"): "max_gap_s",
    ("stream", "session_gap_s"): "session_gap_s",
    ("load_sharing", "mode"): "load_sharing_mode",
    ("load_sharing", "penalty_weight"): "penalty_weight",
    ("load_sharing", "region_sides"): "region_sides",
    ("load_sharing", "stability_demand"): "stability_demand",
}


def load_model_file(path, data=None) -> tuple[Settings, Path | dict]:
    """Parse a model file: (settings, anatomy path or inline anatomy mapping).

    ``data``: the file's parsed content when the caller has read it already.
    """
    path = Path(path)
    if data is None:
        data = read_yaml(path, "model file")
    src = str(path)
    if not isinstance(data, dict):
        raise ConfigError(f"model file {path} must hold a mapping, got {type(data).__name__}")
    if data.get("schema", MODEL_SCHEMA) != MODEL_SCHEMA:
        raise ConfigError(f"schema (in {src}) must be {MODEL_SCHEMA!r}, got {quote(data.get('schema'))}")
    if "anatomy" not in data:
        raise ConfigError(f"anatomy (in {src}) is missing: name an anatomy file or give it inline")
    anatomy = data["anatomy"]
    if isinstance(anatomy, str):
        a_path = Path(anatomy)
        anatomy = a_path if a_path.is_absolute() else (path.parent / a_path)
    elif not isinstance(anatomy, dict):
        raise ConfigError(f"anatomy (in {src}) must be a file name or a mapping, got {quote(anatomy)}")
    known_sections = {k[0] for k in _FILE_KEYS} | {"schema", "anatomy", "name", "description"}
    unknown = sorted(set(data) - known_sections)
    if unknown:
        raise ConfigError(f"unknown key(s) {', '.join(unknown)} (in {src}); known: {', '.join(sorted(known_sections))}")
    values = {}
    for keys, flat in _FILE_KEYS.items():
        node = data
        for k in keys[:-1]:
            node = node.get(k, {}) if isinstance(node, dict) else {}
            if node is None:
                node = {}
            if not isinstance(node, dict):
                raise ConfigError(f"{'.'.join(keys[:-1])} (in {src}) must be a mapping, got {quote(node)}")
        if keys[-1] in node and node[keys[-1]] is not None:
            values[flat] = node[keys[-1]]
    for section in {k[0] for k in _FILE_KEYS if len(k) > 1}:
        sec = data.get(section)
        if isinstance(sec, dict):
            allowed = {k[1] for k in _FILE_KEYS if k[0] == section}
            extra = sorted(set(sec) - allowed)
            if extra:
                raise ConfigError(f"unknown key(s) {', '.join(f'{section}.{e}' for e in extra)} (in {src}); "
                                  f"known: {', '.join(sorted(allowed))}")
    if "gravity_direction" in values and isinstance(values["gravity_direction"], list):
        values["gravity_direction"] = tuple(values["gravity_direction"])
    return Settings(**values).validated(src), anatomy
