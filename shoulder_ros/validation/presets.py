"""The default preset against the paper preset: contact force, direction, recruitment, flags.

The paper preset reproduces the paper's method (six lines, 2:1 rhythm, minimum squared
stress, the margin state). The default preset is the one built to be trusted: every line that
crosses the joint, the 3-D rhythm, stability-aware load sharing and the capacity state. This
module runs both through the same motions and measures what changes:

* the contact force (%BW) and its direction (anterior and superior angles from the glenoid
  centre line) against elevation, in the coronal plane, the plane of the scapula and the
  sagittal plane (forward flexion), unloaded and with 2 kg in the hand;
* which muscles are recruited (the share of samples between 30 and 120 deg of elevation on
  which a line carries more than 1 N and, separately, its mean activation);
* the paper's seven findings, under both presets;
* the anterior-instability scenarios of :mod:`.instability`.

Nothing here is tuned: the motions are the built-in straight-arm elevations and every threshold
is stated where it is used.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.stability import StabilityState
from . import findings, instability
from .runs import PURE, at_elevation, elevation_window, run_motion, validation_model

__all__ = ["PRESET_NAMES", "TASK_PLANES", "ELEVATIONS_DEG", "HAND_LOADS_KG", "ContactCurve", "Recruitment",
           "PresetComparison", "compare", "task_planes", "preset_model"]

PRESET_NAMES = ("paper", "default")
ELEVATIONS_DEG = (30.0, 60.0, 90.0, 120.0, 150.0)
HAND_LOADS_KG = (0.0, 2.0)
#: recruitment window [deg] and criteria: a line is recruited when it carries more than
#: RECRUITED_N on at least RECRUITED_FRACTION of the samples of the window (as in .findings)
WINDOW_DEG = (30.0, 120.0)


def task_planes(model) -> dict:
    """Task name -> plane of elevation [deg]: coronal abduction, the plane of the scapula, flexion."""
    planes = instability.motion_planes(model)
    return {"coronal abduction": planes["coronal"], "scapular-plane abduction": planes["scapular"],
            "forward flexion": planes["sagittal"]}


TASK_PLANES = ("coronal abduction", "scapular-plane abduction", "forward flexion")


def preset_model(name: str, **overrides):
    """The validation model of preset ``name`` (see :func:`.runs.validation_model`)."""
    return validation_model(preset=name, **overrides)


@dataclass(frozen=True)
class ContactCurve:
    preset: str
    task: str
    plane_deg: float
    hand_load_kg: float
    pct_bw: tuple  # at ELEVATIONS_DEG
    anterior_deg: tuple  # anterior angle of the contact force at ELEVATIONS_DEG
    superior_deg: tuple  # superior angle at ELEVATIONS_DEG
    peak_pct_bw: float  # over balanced samples
    peak_at_deg: float
    best_effort_share: float  # share of samples whose moment balance could not be met


@dataclass(frozen=True)
class Recruitment:
    preset: str
    task: str
    names: tuple
    recruited_share: tuple  # per muscle, share of the window's samples with F > RECRUITED_N
    mean_activation: tuple  # per muscle, mean F / F_max over the window
    force_share: tuple  # per muscle, share of the summed muscle force over the window


@dataclass
class PresetComparison:
    contact: list
    recruitment: list
    findings: dict  # preset -> list of Finding (coronal plane, the paper's motions)
    ordinary: dict  # preset -> list of instability.OrdinaryMotion
    push: dict  # preset -> {er_deg: push [N] or None}
    er_sweep: dict  # preset -> dict of arrays
    muscle_names: dict  # preset -> tuple


def _curve(preset, task, plane, hl, run) -> ContactCurve:
    r = run.result
    bw = np.asarray(r.contact_force_bw, dtype=float) * 100.0
    balanced = np.asarray(r.status) <= 1
    ap = np.degrees(np.asarray(r.anterior_angle, dtype=float))
    si = np.degrees(np.asarray(r.superior_angle, dtype=float))
    el = run.elevation_deg
    k = int(np.argmax(np.where(balanced, bw, -np.inf)))
    return ContactCurve(
        preset=preset, task=task, plane_deg=plane, hand_load_kg=hl,
        pct_bw=tuple(float(at_elevation(run, bw, e)) for e in ELEVATIONS_DEG),
        anterior_deg=tuple(float(at_elevation(run, ap, e)) for e in ELEVATIONS_DEG),
        superior_deg=tuple(float(at_elevation(run, si, e)) for e in ELEVATIONS_DEG),
        peak_pct_bw=float(bw[k]), peak_at_deg=float(el[k]), best_effort_share=float(np.mean(~balanced)))


def _recruitment(preset, task, names, run) -> Recruitment:
    w = elevation_window(run, *WINDOW_DEG)
    f = np.asarray(run.result.muscle_forces, dtype=float)[w]
    a = np.asarray(run.result.activations, dtype=float)[w]
    total = f.sum()
    return Recruitment(preset=preset, task=task, names=tuple(names),
                       recruited_share=tuple(float(x) for x in np.mean(f > findings.RECRUITED_N, axis=0)),
                       mean_activation=tuple(float(x) for x in a.mean(axis=0)),
                       force_share=tuple(float(x) for x in (f.sum(axis=0) / total if total > 0 else f.sum(axis=0))))


def compare(presets=PRESET_NAMES, rate_hz: float = 100.0) -> PresetComparison:
    """Every number of the preset comparison."""
    contact, recruitment = [], []
    fnd, ordinary, push, sweep, names = {}, {}, {}, {}, {}
    for p in presets:
        model = preset_model(p)
        names[p] = tuple(model.muscle_names)
        for task, plane in task_planes(model).items():
            for hl in HAND_LOADS_KG:
                run = run_motion(model, PURE, hand_load_kg=hl, plane_deg=plane, rate_hz=rate_hz)
                contact.append(_curve(p, task, plane, hl, run))
                if hl == 0.0:
                    recruitment.append(_recruitment(p, task, model.muscle_names, run))
        fnd[p] = findings.preset_findings(p, rate_hz)
        ordinary[p] = instability.ordinary_motions(model, rate_hz=rate_hz)
        push[p] = {er: instability.apprehension_push(model, er) for er in instability.ER_DEG}
        sweep[p] = instability.external_rotation_sweep(model)
    return PresetComparison(contact=contact, recruitment=recruitment, findings=fnd, ordinary=ordinary, push=push,
                            er_sweep=sweep, muscle_names=names)


# -- recruitment against the EMG references ------------------------------------------------------
#: model line -> the muscle name the EMG references use
EMG_NAME = {"AD": "anterior deltoid", "MD": "middle deltoid", "PD": "posterior deltoid", "SS": "supraspinatus",
            "IS": "infraspinatus", "SC": "subscapularis", "PMC": "pectoralis major", "PMM": "pectoralis major",
            "PMI": "pectoralis major", "LDS": "latissimus dorsi", "LDM": "latissimus dorsi",
            "LDI": "latissimus dorsi", "TMJ": "teres major", "CB": "coracobrachialis", "TRL": "triceps brachii",
            "BBL": "biceps brachii", "BBS": "biceps brachii"}
#: EMG activity classes that mean "this muscle works in this motion"
ACTIVE_CLASSES = ("prime mover", "moderate", "active", "stabiliser", "highest")
#: task of the comparison -> the EMG motion it is compared with
EMG_MOTION = {"coronal abduction": "abduction", "scapular-plane abduction": "scapular_plane_abduction",
              "forward flexion": "flexion"}


def emg_expectation(task: str, line: str):
    """('active' | 'low' | None, source keys) from the EMG references for a model line in a task."""
    from .reference_data import EMG_PATTERNS  # noqa: PLC0415

    motion, name = EMG_MOTION[task], EMG_NAME.get(line)
    hits = [e for e in EMG_PATTERNS if e.motion == motion and e.muscle == name]
    if any(e.activity in ACTIVE_CLASSES for e in hits):
        return "active", sorted({e.source for e in hits if e.activity in ACTIVE_CLASSES})
    if any(e.activity == "low" for e in hits):
        return "low", sorted({e.source for e in hits})
    return None, sorted({e.source for e in hits})


def recruitment_agreement(rec: Recruitment) -> tuple:
    """(agreeing, compared) lines: EMG 'active' and the line recruited on at least half the window."""
    agree = compared = 0
    for name, share in zip(rec.names, rec.recruited_share):
        exp, _ = emg_expectation(rec.task, name)
        if exp != "active":
            continue
        compared += 1
        agree += share >= findings.RECRUITED_FRACTION
    return agree, compared


#: free settings of the default preset and the values tried (one at a time); the defaults are
#: in config/model.yaml and are cited or criterion-based there
SENSITIVITY = {
    "capacity_threshold": (0.5, 0.75, 1.0),
    "capacity_hysteresis": (0.0, 0.05, 0.2),
    "max_stress": (2.5e5, 5.0e5, 9.0e5, 1.0e6),
    "region_sides": (8, 16, 32),
    "min_compression_bw": (0.0, 0.02, 0.05),
    "muscle_force_length": (False, True),
    "force_length_curves": ("millard_2012", "thelen_2003"),
}


@dataclass(frozen=True)
class SensitivityRow:
    setting: str
    value: float | bool | str
    is_default: bool
    pct_bw_90: float  # coronal abduction, unloaded, at 90 deg
    peak_pct_bw: float  # coronal abduction, unloaded
    peak_pct_bw_2kg: float
    flagged_2kg: float  # share of coronal abduction with 2 kg flagged
    push_er0_n: float | None  # push raising the flag at 90 deg abduction, neutral rotation


def _is_default(default, value) -> bool:
    if isinstance(value, (bool, str)):
        return default == value
    return bool(np.isclose(float(default), value))


def sensitivity(settings=SENSITIVITY, rate_hz: float = 50.0) -> list:
    """Rows of :class:`SensitivityRow`: each setting of ``settings`` varied alone from the default."""
    base = preset_model("default")
    rows = []
    for name, values in settings.items():
        for v in values:
            model = preset_model("default", **{name: v})
            r0 = run_motion(model, PURE, rate_hz=rate_hz)
            r2 = run_motion(model, PURE, hand_load_kg=2.0, rate_hz=rate_hz)
            bw0 = 100.0 * np.asarray(r0.result.contact_force_bw)
            bw2 = 100.0 * np.asarray(r2.result.contact_force_bw)
            ok0, ok2 = np.asarray(r0.result.status) <= 1, np.asarray(r2.result.status) <= 1
            rows.append(SensitivityRow(
                setting=name, value=v if isinstance(v, (bool, str)) else float(v),
                is_default=_is_default(getattr(base.settings, name), v),
                pct_bw_90=float(at_elevation(r0, bw0, 90.0)), peak_pct_bw=float(np.max(np.where(ok0, bw0, 0.0))),
                peak_pct_bw_2kg=float(np.max(np.where(ok2, bw2, 0.0))),
                flagged_2kg=float(np.mean(np.asarray(r2.result.state) == StabilityState.UNSTABLE)),
                push_er0_n=instability.apprehension_push(model, 0.0)))
    return rows
