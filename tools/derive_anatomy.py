#!/usr/bin/env python3
"""Derive the default right-shoulder anatomy of shoulder_ros from the thoracoscapular model.

Reads the OpenSim thoracoscapular shoulder model (Seth, Dong, Matias, Delp 2019, Front.
Neurorobot. 13:90; muscle and joint parameters from the Delft shoulder and elbow model) and
writes ``config/anatomy_default.yaml`` (schema ``shoulder_ros.anatomy/2``): the six lines of the
paper (muscle set ``paper``) and the eleven further reference-model lines that cross the
glenohumeral joint (muscle set ``extended``, the default), the shoulder girdle at rest
(clavicle orientation, sternoclavicular and acromioclavicular joint centres), head, glenoid
and arm.

* Path points, markers, wrap objects, joint frames and maximum isometric forces are read from
  the XML with the standard library.
* OpenSim (``import opensim``) is used only to evaluate the rest pose of the bodies relative
  to the thorax (the scapulothoracic joint is an ellipsoid joint and is not re-implemented
  here) and the locations of the path points that move with a coordinate. The rest posture is
  the model's default coordinate values (elbow extended).

Usage::

    python tools/derive_anatomy.py [--osim data/reference/thoracoscapular_shoulder.osim]
                                   [-o config/anatomy_default.yaml] [--check] [--report]

``--check`` derives the anatomy again and compares it with the existing output file (parsed
values, tight tolerance); it exits with status 1 on any difference. ``--report`` prints, instead
of writing, the derivation tables used in docs/anatomy.md: frame axes, rest angles, attachment
points and their distances from the head sphere, and the moment arms of the reference model's
lines (OpenSim) next to those of the effective straight lines over the head sphere.

See docs/anatomy.md for the derivation and its consequences.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import xml.etree.ElementTree as ET

import numpy as np
import yaml

REPO_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if REPO_ROOT not in sys.path:  # run from a source checkout without installing shoulder_ros
    sys.path.insert(0, REPO_ROOT)

from shoulder_ros.model.rotations import matrix_from_yxz, yxz_angles  # noqa: E402

DEFAULT_OSIM = os.path.join(REPO_ROOT, "data", "reference", "thoracoscapular_shoulder.osim")
DEFAULT_OUTPUT = os.path.join(REPO_ROOT, "config", "anatomy_default.yaml")

SCHEMA = "shoulder_ros.anatomy/2"

#: Coordinates are rounded to this many decimals of a metre (0.01 mm).
COORD_DECIMALS = 5
#: Absolute and relative tolerance of ``--check``.
CHECK_ATOL = 1e-12
CHECK_RTOL = 1e-12
#: Orthonormality tolerance of every frame and rotation matrix.
ORTHO_TOL = 1e-12

MODEL_CITATION = (
    "thoracoscapular shoulder model (Seth, Dong, Matias, Delp 2019, Front. Neurorobot. 13:90; "
    "parameters from the Delft shoulder and elbow model, van der Helm 1994, Klein Breteler et "
    "al. 1999)"
)

# ---------------------------------------------------------------------------------------------
# The six muscle elements of the project and the reference-model lines they are made of.
# ---------------------------------------------------------------------------------------------
MUSCLES = [
    # key, name, reference-model lines, PCSA (cm^2), PCSA source text
    ("AD", "anterior deltoid", ["DeltoideusClavicle_A"], 8.41,
     "clavicular deltoid 8.41 cm^2"),
    ("MD", "middle deltoid", ["DeltoideusScapula_M"], 56.38,
     "acromial deltoid 56.38 cm^2"),
    ("PD", "posterior deltoid", ["DeltoideusScapula_P"], 17.19,
     "scapular deltoid 17.19 cm^2"),
    ("SS", "supraspinatus", ["Supraspinatus_A", "Supraspinatus_P"], 20.84,
     "supraspinatus 20.84 cm^2"),
    ("IS", "infraspinatus and teres minor", ["Infraspinatus_S", "Infraspinatus_I", "TeresMinor"],
     33.32 + 6.77, "infraspinatus 33.32 cm^2 + teres minor 6.77 cm^2 = 40.09 cm^2"),
    ("SC", "subscapularis", ["Subscapularis_S", "Subscapularis_M", "Subscapularis_I"], 35.69,
     "subscapularis 35.69 cm^2"),
]
PCSA_CITATION = (
    "in vivo PCSA estimate of Garner and Pandy 2001 (Comput Methods Biomech Biomed Engin 4:93; "
    "B.A. Garner, PhD thesis, University of Texas at Austin)"
)

#: Muscle groups of the six lines of the paper.
PAPER_GROUPS = {"AD": "deltoid", "MD": "deltoid", "PD": "deltoid",
                "SS": "rotator_cuff", "IS": "rotator_cuff", "SC": "rotator_cuff"}

# ---------------------------------------------------------------------------------------------
# The further reference-model lines that cross the glenohumeral joint (one line each).
# ---------------------------------------------------------------------------------------------
EXTENDED = [
    # key, name, group, reference-model line
    ("PMC", "pectoralis major, clavicular part", "pectoralis_major", "PectoralisMajorClavicle_S"),
    ("PMM", "pectoralis major, sternocostal part, middle", "pectoralis_major",
     "PectoralisMajorThorax_M"),
    ("PMI", "pectoralis major, sternocostal part, inferior", "pectoralis_major",
     "PectoralisMajorThorax_I"),
    ("LDS", "latissimus dorsi, superior", "latissimus_dorsi", "LatissimusDorsi_S"),
    ("LDM", "latissimus dorsi, middle", "latissimus_dorsi", "LatissimusDorsi_M"),
    ("LDI", "latissimus dorsi, inferior", "latissimus_dorsi", "LatissimusDorsi_I"),
    ("TMJ", "teres major", "teres_major", "TeresMajor"),
    ("CB", "coracobrachialis", "coracobrachialis", "Coracobrachialis"),
    ("TRL", "triceps brachii, long head", "triceps_brachii", "TRIlong"),
    ("BBL", "biceps brachii, long head", "biceps_brachii", "BIC_long"),
    ("BBS", "biceps brachii, short head", "biceps_brachii", "BIC_brevis"),
]
#: Lines whose effective origin is the point where OpenSim's path leaves a wrap surface fixed to
#: the proximal body towards the humerus, at the default pose (instead of the last path point):
#: the moment arms then follow OpenSim's more closely (docs/anatomy.md gives the comparison).
WRAP_TANGENT_ORIGINS = {"TeresMajor": "Tmajscapula"}
PROXIMAL_BODIES = ("thorax", "clavicle", "scapula")
FOREARM_BODIES = ("ulna", "radius")
PAPER_SET = [m[0] for m in MUSCLES]
EXTENDED_SET = PAPER_SET + [m[0] for m in EXTENDED]
#: The AC joint: the model's PointConstraint that holds the scapula to the clavicle.
AC_CONSTRAINT = "AC"
SC_JOINT = "sternoclavicular"
#: Largest accepted closure error of the girdle at rest [m] (the loader checks the same).
GIRDLE_CLOSURE_TOL_M = 1e-3

SPECIFIC_TENSION_CITATION = (
    "PCSA = max_isometric_force of the reference model / specific tension sigma, with sigma "
    "fitted in least squares so that the reference model's forces of the six lines of the "
    "paper map onto their Garner and Pandy 2001 PCSA (minimise sum (PCSA_GP - F/sigma)^2, "
    "1/sigma = sum(F PCSA_GP) / sum(F^2)); per-line Garner and Pandy values for these muscles "
    "were not available in a citable form")


def specific_tension(data: dict) -> dict:
    """Least-squares specific tension [Pa] mapping the six lines' osim forces onto their PCSA."""
    forces, pcsa = [], []
    for key, _label, lines, pcsa_cm2, _ in MUSCLES:
        forces.append(sum(data["muscles"][n]["max_isometric_force"] for n in lines))
        pcsa.append(pcsa_cm2 * 1e-4)
    F, P = np.array(forces), np.array(pcsa)
    sigma = float(F @ F / (F @ P))
    ratios = F / P
    return {"sigma_pa": sigma, "forces_n": F, "pcsa_m2": P, "ratios_pa": ratios,
            "ratio_of_sums_pa": float(F.sum() / P.sum())}


MAX_STRESS_PA = 9.0e5
MAX_STRESS_SOURCE = (
    "maximum muscle stress k = 90 N/cm^2 (9.0e5 Pa), the default of the AnyBody Modeling "
    "System shoulder model; published values range 25-100 N/cm^2. Sets only the upper bounds "
    "F <= k PCSA (the load-sharing weights are 1/PCSA^2)."
)

HEAD_WRAP = "hhead"
GLENOID_RADIUS_EXCESS_M = 0.0023  # Iannotti et al. 1992
GLENOID_RETROVERSION_DEG = 1.0  # Churchill et al. 2001: mean version about -1 deg
GLENOID_INCLINATION_DEG = 4.0  # Churchill et al. 2001: mean superior inclination about 4 deg
STABILITY_RATIOS = {"anterior": 0.305, "posterior": 0.305, "superior": 0.55, "inferior": 0.55}

# de Leva 1996, J Biomech 29:1223, Table 4 (values in percent and millimetres).
DE_LEVA = {
    "upper_arm": {"male": (2.71, 57.72, 281.7), "female": (2.55, 57.54, 275.1),
                  "gyration": (28.5, 26.9, 15.8)},
    "forearm": {"male": (1.62, 45.74, 268.9), "female": (1.38, 45.59, 264.3),
                "gyration": (27.6, 26.5, 12.1)},
    "hand": {"male": (0.61, 79.00, 86.2), "female": (0.56, 74.74, 78.0),
             "gyration": (62.8, 51.3, 40.1)},
}
DEFAULT_SEX = "male"
DEFAULT_BODY_MASS_KG = 75.0

THORAX_MARKERS = ("IJ", "C7", "PX", "T8")
SCAPULA_MARKERS = ("AA", "TS", "AI")
HUMERUS_MARKERS = ("GH", "EL", "EM")
GH_JOINT = "GlenoHumeral"
ELBOW_JOINT = "elbow"
ELBOW_COORDINATE = "elbow_flexion"
ST_JOINT = "scapulothoracic"


class DerivationError(RuntimeError):
    """The reference model does not have the structure the derivation relies on."""


# ---------------------------------------------------------------------------------------------
# XML parsing (standard library only)
# ---------------------------------------------------------------------------------------------
def _vec(text: str | None) -> np.ndarray:
    if text is None:
        raise DerivationError("missing vector")
    values = [float(v) for v in text.split()]
    if len(values) != 3:
        raise DerivationError(f"expected 3 numbers, got {text!r}")
    return np.array(values)


def _body_name(socket: str | None) -> str:
    """'/bodyset/scapula' -> 'scapula'."""
    if not socket:
        raise DerivationError("missing socket_parent_frame")
    return socket.strip().rstrip("/").split("/")[-1]


def parse_osim(path: str) -> dict:
    """Read the parts of the model file the derivation needs."""
    root = ET.parse(path).getroot()
    model = root.find("Model")
    if model is None:
        raise DerivationError(f"{path}: no <Model> element")
    out: dict = {"model_name": model.get("name"), "markers": {}, "muscles": {},
                 "wraps": {}, "joints": {}}

    marker_set = model.find("MarkerSet/objects")
    for m in marker_set if marker_set is not None else []:
        out["markers"][m.get("name")] = (_body_name(m.findtext("socket_parent_frame")),
                                         _vec(m.findtext("location")))

    for body in model.iterfind("BodySet/objects/Body"):
        for wrap in body.iterfind("WrapObjectSet/objects/*"):
            entry = {"body": body.get("name"), "type": wrap.tag,
                     "translation": _vec(wrap.findtext("translation")),
                     "rotation": _vec(wrap.findtext("xyz_body_rotation"))}
            if wrap.findtext("radius") is not None:
                entry["radius"] = float(wrap.findtext("radius"))
            out["wraps"][wrap.get("name")] = entry

    for joint in model.iterfind("JointSet/objects/*"):
        frames = {}
        for frame in joint.iterfind("frames/PhysicalOffsetFrame"):
            frames[frame.get("name")] = {
                "body": _body_name(frame.findtext("socket_parent")),
                "translation": _vec(frame.findtext("translation")),
                "orientation": _vec(frame.findtext("orientation")),
            }
        translations, rotations = [], []
        for axis in joint.iterfind("SpatialTransform/TransformAxis"):
            entry = {"coordinates": (axis.findtext("coordinates") or "").split(),
                     "constants": [float(c.text) for c in axis.iter("value")],
                     "axis": _vec(axis.findtext("axis"))}
            if axis.get("name", "").startswith("translation"):
                translations.append(entry)
            elif axis.get("name", "").startswith("rotation"):
                rotations.append(entry)
        coords = {c.get("name"): float(c.findtext("default_value"))
                  for c in joint.iterfind("coordinates/Coordinate")}
        ranges = {c.get("name"): tuple(float(x) for x in (c.findtext("range") or "0 0").split())
                  for c in joint.iterfind("coordinates/Coordinate")}
        out["joints"][joint.get("name")] = {
            "type": joint.tag, "parent": joint.findtext("socket_parent_frame"),
            "child": joint.findtext("socket_child_frame"), "frames": frames,
            "translations": translations, "rotations": rotations, "coordinates": coords,
            "ranges": ranges,
        }

    out["constraints"] = {}
    for con in model.iterfind("ConstraintSet/objects/PointConstraint"):
        out["constraints"][con.get("name")] = {
            "body_1": _body_name(con.findtext("socket_body_1")),
            "body_2": _body_name(con.findtext("socket_body_2")),
            "location_1": _vec(con.findtext("location_body_1")),
            "location_2": _vec(con.findtext("location_body_2")),
        }

    for muscle in model.iterfind("ForceSet/objects/*"):
        points = muscle.find("GeometryPath/PathPointSet/objects")
        if points is None:
            continue
        pts = []
        for p in points:
            loc = p.findtext("location")
            pts.append({"name": p.get("name"), "type": p.tag,
                        "body": _body_name(p.findtext("socket_parent_frame")),
                        "location": _vec(loc) if loc is not None else None})
        out["muscles"][muscle.get("name")] = {
            "type": muscle.tag,
            "max_isometric_force": float(muscle.findtext("max_isometric_force")),
            "points": pts,
            "wraps": [w.findtext("wrap_object")
                      for w in muscle.iterfind("GeometryPath/PathWrapSet/objects/PathWrap")],
        }
    return out


# ---------------------------------------------------------------------------------------------
# ISB frames (Wu et al. 2005, J Biomech 38:981)
# ---------------------------------------------------------------------------------------------
def _unit(v: np.ndarray) -> np.ndarray:
    n = float(np.linalg.norm(v))
    if n < 1e-12:
        raise DerivationError("degenerate axis")
    return v / n


def check_rotation(R: np.ndarray, what: str, tol: float = ORTHO_TOL) -> None:
    """Raise unless R is a proper rotation (orthonormal, det +1) to ``tol``."""
    R = np.asarray(R, dtype=float)
    err = float(np.max(np.abs(R.T @ R - np.eye(3))))
    det = float(np.linalg.det(R))
    if err > tol or abs(det - 1.0) > tol:
        raise DerivationError(f"{what} is not a rotation: |R^T R - I| = {err:.3e}, det = {det}")


def _frame(x: np.ndarray, y: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Columns x, y, z, re-orthonormalised (the inputs are orthogonal by construction)."""
    R = np.column_stack([x, y, z])
    u, _, vt = np.linalg.svd(R)
    R = u @ vt
    check_rotation(R, "frame")
    return R


def isb_thorax(markers: dict) -> np.ndarray:
    """ISB thorax axes (columns X, Y, Z) in the osim thorax body frame."""
    ij, c7, px, t8 = (markers[n][1] for n in THORAX_MARKERS)
    upper, lower = (ij + c7) / 2.0, (px + t8) / 2.0
    y = _unit(upper - lower)
    z = _unit(np.cross(c7 - ij, lower - ij))
    if z[2] < 0.0:  # pointing to the right (lateral for the right side): +Z of the osim body
        z = -z
    x = _unit(np.cross(y, z))
    return _frame(x, y, np.cross(x, y))


def isb_scapula(markers: dict) -> np.ndarray:
    """ISB scapula axes (columns X, Y, Z) in the osim scapula body frame."""
    aa, ts, ai = (markers[n][1] for n in SCAPULA_MARKERS)
    z = _unit(aa - ts)
    x = _unit(np.cross(ai - aa, ts - aa))
    if x[0] < 0.0:  # anterior: along +X of the osim body
        x = -x
    y = _unit(np.cross(z, x))
    return _frame(x, y, z)


def isb_humerus(markers: dict) -> np.ndarray:
    """ISB humerus axes (option 1; columns X, Y, Z) in the osim humerus body frame."""
    gh, el, em = (markers[n][1] for n in HUMERUS_MARKERS)
    y = _unit(gh - (el + em) / 2.0)
    x = _unit(np.cross(el - gh, em - gh))
    if x[0] < 0.0:  # anterior: along +X of the osim body
        x = -x
    z = _unit(np.cross(x, y))
    return _frame(x, y, z)


def _degrees(angles) -> tuple[float, float, float]:
    return tuple(math.degrees(float(x)) for x in angles)


# ---------------------------------------------------------------------------------------------
# Rest pose with OpenSim
# ---------------------------------------------------------------------------------------------
def import_opensim():
    """Import OpenSim with its console logging reduced to errors."""
    import opensim  # noqa: PLC0415  (optional heavy dependency, imported on demand)

    try:
        opensim.Logger.setLevelString("error")
    except AttributeError:  # older bindings
        pass
    return opensim


def _mat(rot) -> np.ndarray:
    return np.array([[rot.get(i, j) for j in range(3)] for i in range(3)])


def _v3(vec) -> np.ndarray:
    return np.array([vec.get(i) for i in range(3)])


def default_pose(osim_path: str) -> dict:
    """Relative transforms at the model's default coordinate values, evaluated by OpenSim.

    Returns R_thorax_scapula (osim bodies: v_thorax = R v_scapula), the clavicle-to-scapula
    transform, the coordinate values and the violation of the model's constraints (the
    coordinates are set to their defaults without assembling, so the constraints are not
    enforced: the rest posture is exactly the default coordinates).
    """
    osim = import_opensim()
    model = osim.Model(osim_path)
    state = model.initSystem()
    coords = model.getCoordinateSet()
    values = {}
    for i in range(coords.getSize()):
        c = coords.get(i)
        c.setValue(state, c.getDefaultValue(), False)
        values[c.getName()] = c.getDefaultValue()
    model.realizePosition(state)
    bodies = model.getBodySet()
    thorax, scapula, clavicle = (bodies.get(n) for n in ("thorax", "scapula", "clavicle"))
    x_ts = scapula.findTransformBetween(state, thorax)  # X_thorax_scapula
    x_sc = clavicle.findTransformBetween(state, scapula)  # X_scapula_clavicle
    violations = {}
    root = ET.parse(osim_path).getroot()
    for con in root.iterfind("Model/ConstraintSet/objects/PointConstraint"):
        ends = []
        for k in ("1", "2"):
            body = bodies.get(_body_name(con.findtext(f"socket_body_{k}")))
            loc = osim.Vec3(*_vec(con.findtext(f"location_body_{k}")))
            ends.append(_v3(body.findStationLocationInGround(state, loc)))
        violations[con.get("name")] = float(np.linalg.norm(ends[0] - ends[1]))
    # every body in the osim thorax frame, and the location of every path point at the default
    # coordinates (a MovingPathPoint's location is a function of a coordinate)
    in_thorax = {}
    for i in range(bodies.getSize()):
        b = bodies.get(i)
        x = b.findTransformBetween(state, thorax)
        in_thorax[b.getName()] = (_mat(x.R()), _v3(x.p()))
    path_points = {}
    muscles = model.getMuscles()
    for i in range(muscles.getSize()):
        mus = muscles.get(i)
        pps = mus.getGeometryPath().getPathPointSet()
        path_points[mus.getName()] = {
            pps.get(k).getName(): _v3(pps.get(k).getLocation(state)) for k in range(pps.getSize())}
    # the path as OpenSim wraps it at the default coordinates (with the wrap points)
    current_paths = {}
    for name in WRAP_TANGENT_ORIGINS:
        gp = muscles.get(name).getGeometryPath()
        gp.getLength(state)
        cur = gp.getCurrentPath(state)
        current_paths[name] = [(cur.get(k).getName(), cur.get(k).getParentFrame().getName(),
                                _v3(cur.get(k).getLocation(state))) for k in range(cur.getSize())]
    return {
        "in_thorax": in_thorax,
        "current_paths": current_paths,
        "path_points": path_points,
        "R_thorax_scapula": _mat(x_ts.R()),
        "p_thorax_scapula": _v3(x_ts.p()),
        "R_scapula_clavicle": _mat(x_sc.R()),
        "p_scapula_clavicle": _v3(x_sc.p()),
        "coordinates": values,
        "constraint_violation_m": violations,
        "opensim_version": getattr(osim, "__version__", "unknown"),
    }


# ---------------------------------------------------------------------------------------------
# Derivation
# ---------------------------------------------------------------------------------------------
def _round(v, decimals: int = COORD_DECIMALS):
    out = [round(float(x), decimals) + 0.0 for x in np.ravel(v)]  # + 0.0 turns -0.0 into 0.0
    return out if np.ndim(v) else out[0]


def _mm(v) -> str:
    return ", ".join(f"{1000.0 * x:.2f}" for x in v)


def effective_points(line: dict, name: str) -> tuple[dict, dict]:
    """(origin point, insertion point) of a reference-model line.

    Origin: the last path point on the scapula or clavicle before the first humerus point.
    Insertion: the last path point, which must lie on the humerus.
    """
    pts = line["points"]
    first_hum = next((i for i, p in enumerate(pts) if p["body"] == "humerus"), None)
    if first_hum is None or first_hum == 0:
        raise DerivationError(f"{name}: no humerus point after a scapula/clavicle point")
    origin = pts[first_hum - 1]
    insertion = pts[-1]
    if origin["body"] not in ("scapula", "clavicle"):
        raise DerivationError(f"{name}: point before the humerus is on {origin['body']}")
    if insertion["body"] != "humerus":
        raise DerivationError(f"{name}: last point is on {insertion['body']}, not the humerus")
    for p in (origin, insertion):
        if p["type"] != "PathPoint" or p["location"] is None:
            raise DerivationError(f"{name}: effective point {p['name']} is a {p['type']}")
    return origin, insertion


def _rel(path: str) -> str:
    """Path for the generated text: relative to the repository if inside it, else the name."""
    full = os.path.abspath(path)
    if full.startswith(REPO_ROOT + os.sep):
        return os.path.relpath(full, REPO_ROOT).replace(os.sep, "/")
    return os.path.basename(full)


def _in_thorax(pose: dict, body: str, loc: np.ndarray) -> np.ndarray:
    """A point of an osim body in the osim thorax body frame at the rest posture."""
    R, p = pose["in_thorax"][body]
    return R @ loc + p


def derive_girdle(data: dict, pose: dict, R_T, R_S, R_rest, c_scap, osim_name) -> tuple[dict, dict]:
    """The ``girdle`` block: clavicle orientation and the SC and AC joint centres at rest."""
    sc = data["joints"].get(SC_JOINT)
    if sc is None:
        raise DerivationError(f"joint {SC_JOINT} missing")
    parent, child = sc["frames"][sc["parent"]], sc["frames"][sc["child"]]
    if parent["body"] != "thorax" or child["body"] != "clavicle":
        raise DerivationError(f"{SC_JOINT} does not connect thorax to clavicle")
    for t in sc["translations"]:
        if t["coordinates"] or any(c != 0.0 for c in t["constants"]):
            raise DerivationError(f"{SC_JOINT} has a translation")
    con = data["constraints"].get(AC_CONSTRAINT)
    if con is None or (con["body_1"], con["body_2"]) != ("clavicle", "scapula"):
        raise DerivationError(f"PointConstraint {AC_CONSTRAINT} between clavicle and scapula missing")
    sc_clav = child["translation"]  # SC joint centre, osim clavicle body
    sc_t = _in_thorax(pose, "clavicle", sc_clav)  # osim thorax body
    if np.linalg.norm(sc_t - parent["translation"]) > 1e-9:
        raise DerivationError(f"{SC_JOINT}: the clavicle's joint frame is not at the thorax's")
    c_t = _in_thorax(pose, "scapula", c_scap)  # glenohumeral joint centre at rest
    ac_t = _in_thorax(pose, "clavicle", con["location_1"])
    ac_t_scap = _in_thorax(pose, "scapula", con["location_2"])
    # ISB clavicle frame, columns in the osim thorax body
    y_t = R_T[:, 1]
    z = _unit(ac_t - sc_t)
    x = _unit(np.cross(y_t, z))
    R_tc_osim = _frame(x, np.cross(z, x), z)
    R_tc = R_T.T @ R_tc_osim  # project thorax frame
    u, _, vt = np.linalg.svd(R_tc)
    R_tc = u @ vt
    check_rotation(R_tc, "R_thorax_clavicle_rest")
    R_C = pose["in_thorax"]["clavicle"][0].T @ R_tc_osim  # clavicle axes in the osim clavicle body
    sc_m = R_T.T @ (sc_t - c_t)
    ac_c = R_C.T @ (con["location_1"] - sc_clav)
    ac_s = R_S.T @ (con["location_2"] - c_scap)
    closure = float(np.linalg.norm(sc_m + R_tc @ ac_c - R_rest @ ac_s))
    rounded = (np.array(_round(sc_m)) + R_tc @ np.array(_round(ac_c))
               - R_rest @ np.array(_round(ac_s)))
    closure_rounded = float(np.linalg.norm(rounded))
    if closure_rounded > GIRDLE_CLOSURE_TOL_M:
        raise DerivationError(f"girdle does not close at rest: {closure_rounded * 1e3:.3f} mm")
    gap = float(np.linalg.norm(ac_t - ac_t_scap))
    clav_prot = sc["coordinates"]
    block = {
        "R_thorax_clavicle_rest": [[float(v) for v in row] for row in R_tc],
        "sc_joint_m": _round(sc_m),
        "ac_joint_clavicle_m": _round(ac_c),
        "ac_joint_scapula_m": _round(ac_s),
        "source": (
            f"{MODEL_CITATION}, file {osim_name}, evaluated with OpenSim at the model's default "
            f"coordinates (the rest posture; sternoclavicular joint: "
            + ", ".join(f"{n} {v:.6g}" for n, v in clav_prot.items()) + " rad). "
            f"R_thorax_clavicle_rest: rows, v_thorax = R v_clavicle, ISB clavicle frame with Z "
            f"from the SC to the AC joint centre. sc_joint_m: centre of the joint "
            f"'{SC_JOINT}' (the clavicle body origin), thorax frame, relative to the "
            f"glenohumeral joint centre at rest. ac_joint_clavicle_m, ac_joint_scapula_m: the "
            f"two ends of the PointConstraint '{AC_CONSTRAINT}' that holds the scapula to the "
            f"clavicle (the model's AC joint; the bony marker 'AC' lies "
            f"{1e3 * float(np.linalg.norm(data['markers']['AC'][1] - con['location_2'])):.1f} mm "
            f"from it), in the clavicle frame relative to the SC joint centre and in the scapula "
            f"frame relative to the glenohumeral joint centre. Closure at rest: "
            f"|sc + R_tc ac_c - R_ts ac_s| = {closure * 1e3:.2g} mm "
            f"({closure_rounded * 1e3:.3f} mm with the rounded values; the constraint's own gap "
            f"at the default coordinates is {gap * 1e3:.2g} mm)."),
    }
    report = {"R_C": R_C, "sc_clav": sc_clav, "sc_t": sc_t, "c_t": c_t, "closure": closure,
              "closure_rounded": closure_rounded, "constraint_gap": gap, "R_tc": R_tc}
    return block, report


def extended_points(line: dict, name: str) -> tuple[dict, dict, bool]:
    """(origin point, insertion point, reversed) of a further reference-model line.

    The path is taken from its proximal end (thorax, clavicle or scapula; a path listed from
    the forearm is reversed). Origin: the last point on a proximal body before the first point
    on the humerus or forearm. Insertion: the first point on the humerus; for a line with no
    humerus point, the first point on the forearm.
    """
    pts = list(line["points"])
    reverse = pts[0]["body"] not in PROXIMAL_BODIES
    if reverse:
        pts = pts[::-1]
    if pts[0]["body"] not in PROXIMAL_BODIES:
        raise DerivationError(f"{name}: neither end of the path is on the thorax, clavicle or scapula")
    first_distal = next((i for i, p in enumerate(pts) if p["body"] not in PROXIMAL_BODIES), None)
    if first_distal is None:
        raise DerivationError(f"{name}: no humerus or forearm point")
    origin = pts[first_distal - 1]
    distal = pts[first_distal:]
    if any(p["body"] in PROXIMAL_BODIES for p in distal):
        raise DerivationError(f"{name}: the path returns to a proximal body")
    insertion = next((p for p in distal if p["body"] == "humerus"), distal[0])
    if insertion["body"] not in ("humerus",) + FOREARM_BODIES:
        raise DerivationError(f"{name}: insertion on {insertion['body']}")
    return origin, insertion, reverse


def extended_line(data, pose, lname, girdle, R_S, R_H, c_scap, hum_origin, sigma, osim_name):
    """One further line: its YAML entry (without name and group) and its report row."""
    line = data["muscles"].get(lname)
    if line is None:
        raise DerivationError(f"muscle line {lname} missing")
    o, i, reverse = extended_points(line, lname)
    located = pose["path_points"][lname]

    def loc(p):
        return located[p["name"]] if p["type"] != "PathPoint" else p["location"]

    tangent = None
    if lname in WRAP_TANGENT_ORIGINS:
        wrap = WRAP_TANGENT_ORIGINS[lname]
        cur = pose["current_paths"][lname]
        k = next((j for j, q in enumerate(cur) if q[1] == "humerus"), None)
        names = {q["name"] for q in line["points"]}
        if k is None or k == 0 or cur[k - 1][0] in names or cur[k - 1][1] != o["body"]:
            raise DerivationError(f"{lname}: OpenSim's path at the default pose does not leave the wrap "
                                  f"surface {wrap} towards the humerus")
        if data["wraps"].get(wrap, {}).get("body") != o["body"] or wrap not in line["wraps"]:
            raise DerivationError(f"{lname}: wrap object {wrap} is not on the {o['body']} or not in its path")
        tangent = cur[k - 1]
        o = {"name": f"{tangent[0]} (tangent point on {wrap})", "type": "PathPoint",
             "body": tangent[1], "location": tangent[2]}

    body = o["body"]
    if body == "scapula":
        origin = R_S.T @ (loc(o) - c_scap)
        frame = "scapula frame, relative to the glenohumeral joint centre"
    elif body == "thorax":
        R_T = girdle_thorax_axes(data)
        origin = R_T.T @ (loc(o) - girdle["c_t"])
        frame = "thorax frame, relative to the glenohumeral joint centre at rest"
    else:
        origin = girdle["R_C"].T @ (loc(o) - girdle["sc_clav"])
        frame = "clavicle frame, relative to the sternoclavicular joint centre"
    if i["body"] == "humerus":
        insertion = R_H.T @ (loc(i) - hum_origin)
        ins_text = f"insertion {i['name']} on the humerus"
    else:
        # forearm point in the humerus body at the default coordinates (elbow extended)
        R_th, p_th = pose["in_thorax"]["humerus"]
        p_hum = R_th.T @ (_in_thorax(pose, i["body"], loc(i)) - p_th)
        insertion = R_H.T @ (p_hum - hum_origin)
        elbow = data["joints"]["elbow"]["coordinates"]
        ins_text = (f"insertion {i['name']} on the {i['body']}, expressed in the humerus frame "
                    f"with the elbow extended (the model's default elbow_flexion "
                    f"{elbow.get('elbow_flexion', 0.0):.3g} rad), as the paper's straight arm")
    moving = o["type"] != "PathPoint"
    dropped = [p["name"] for p in line["points"] if p is not o and p is not i]
    tangent_text = ""
    if tangent is not None:
        tangent_text = (f", the point where OpenSim's path leaves the wrap surface "
                        f"{WRAP_TANGENT_ORIGINS[lname]} towards the humerus at the default "
                        f"coordinates (fixed to the {body}), used instead of the last path point "
                        f"because its moment arms follow OpenSim's more closely")
    F = line["max_isometric_force"]
    pcsa = F / sigma
    geometry = (
        f"{MODEL_CITATION}, file {osim_name}: {lname} (origin {o['name']} on the {body}"
        + tangent_text
        + (f", a {o['type']} evaluated at the default coordinates (shoulder_elv 0)" if moving else "")
        + f", {ins_text}"
        + ("; path listed from the forearm, taken from its proximal end" if reverse else "")
        + (f"; path points not used: {', '.join(dropped)}" if dropped else "")
        + (f"; wrap objects not used: {', '.join(line['wraps'])}" if line["wraps"] else "")
        + f"). Origin in the {frame}, insertion in the humerus frame; straight line from "
        "origin to insertion, wrapping only over the humeral-head sphere.")
    entry = {
        "origin_body": body,
        "insertion_body": "humerus" if i["body"] == "humerus" else "forearm",
        "origin_m": _round(origin),
        "insertion_m": _round(insertion),
        "pcsa_m2": round(pcsa, 6),  # 0.01 cm^2, as the six lines
        "source": {
            "geometry": geometry,
            "pcsa": (f"{SPECIFIC_TENSION_CITATION}: sigma = {sigma / 1e4:.2f} N/cm^2; "
                     f"max_isometric_force {F:g} N -> {pcsa * 1e4:.2f} cm^2"),
        },
    }
    report = {"line": lname, "origin_point": o["name"], "origin_body": body,
              "insertion_point": i["name"], "insertion_body": i["body"], "weight": F,
              "origin": origin, "insertion": insertion, "wraps": line["wraps"],
              "dropped": dropped, "moving_origin": moving, "reversed": reverse}
    return entry, report


def derive_elbow(data: dict, R_H: np.ndarray, hum_origin: np.ndarray, osim_name: str) -> tuple[dict, dict]:
    """The elbow joint in the humerus frame: (YAML block, report).

    The reference model's CustomJoint 'elbow' (humerus to ulna) has one rotation, the
    coordinate elbow_flexion about a fixed axis of its parent frame, and no translation: the
    forearm turns about a fixed line of the humerus. Its centre is the parent frame's origin,
    its axis that rotation axis, both carried into the ISB humerus frame.
    """
    joint = data["joints"].get(ELBOW_JOINT)
    if joint is None:
        raise DerivationError(f"joint {ELBOW_JOINT} missing")
    parent, child = joint["frames"].get(joint["parent"]), joint["frames"].get(joint["child"])
    if parent is None or child is None or parent["body"] != "humerus" or child["body"] != "ulna":
        raise DerivationError(f"{ELBOW_JOINT} does not connect the humerus to the ulna")
    if np.any(parent["orientation"] != 0.0) or np.any(child["translation"] != 0.0) \
            or np.any(child["orientation"] != 0.0):
        raise DerivationError(f"{ELBOW_JOINT}: offset frames with orientations or a child offset")
    for t in joint["translations"]:
        if t["coordinates"] or any(c != 0.0 for c in t["constants"]):
            raise DerivationError(f"{ELBOW_JOINT} has a translation")
    rotations = joint["rotations"]
    moving = [r for r in rotations if r["coordinates"]]
    if len(moving) != 1 or moving[0]["coordinates"] != [ELBOW_COORDINATE] or any(
            any(c != 0.0 for c in r["constants"]) for r in rotations if not r["coordinates"]):
        raise DerivationError(f"{ELBOW_JOINT}: expected one rotation about a fixed axis driven by "
                              f"{ELBOW_COORDINATE}")
    axis_osim = _unit(moving[0]["axis"])
    centre = R_H.T @ (parent["translation"] - hum_origin)
    axis = R_H.T @ axis_osim
    coord = data["joints"][ELBOW_JOINT]["coordinates"]
    lo, hi = joint["ranges"][ELBOW_COORDINATE]
    block = {
        "centre_m": _round(centre),
        "flexion_axis": _round(axis, 6),
        "source": (f"{MODEL_CITATION}, file {osim_name}: CustomJoint '{ELBOW_JOINT}' (humerus to "
                   f"ulna): one rotation, coordinate {ELBOW_COORDINATE}, about the axis "
                   f"{', '.join(f'{x:.6g}' for x in axis_osim)} of its parent frame "
                   f"(humerus_offset, not rotated), no translation; centre = the parent frame's "
                   f"origin on the humerus, {np.linalg.norm(centre) * 1e3:.1f} mm from the "
                   f"glenohumeral joint centre. Both in the ISB humerus frame; positive flexion "
                   f"turns the forearm anteriorly. The reference model's range of "
                   f"{ELBOW_COORDINATE}: {math.degrees(lo):.0f} to {math.degrees(hi):.0f} deg "
                   f"(default {coord.get(ELBOW_COORDINATE, 0.0):.3g} rad). Forearm insertions "
                   f"(insertion_body forearm) turn about this axis with the elbow flexion."),
    }
    return block, {"centre": centre, "axis": axis, "axis_osim": axis_osim, "range": (lo, hi)}


def girdle_thorax_axes(data: dict) -> np.ndarray:
    return isb_thorax(data["markers"])


def derive(osim_path: str = DEFAULT_OSIM, pose: dict | None = None) -> tuple[dict, dict]:
    """Return (anatomy, report): the YAML content and the derivation details for the docs."""
    data = parse_osim(osim_path)
    if pose is None:
        pose = default_pose(osim_path)
    osim_name = _rel(osim_path)
    markers = data["markers"]
    for name in THORAX_MARKERS + SCAPULA_MARKERS + HUMERUS_MARKERS:
        if name not in markers:
            raise DerivationError(f"marker {name} missing")
    for names, body in ((THORAX_MARKERS, "thorax"), (SCAPULA_MARKERS, "scapula"),
                        (HUMERUS_MARKERS, "humerus")):
        for n in names:
            if markers[n][0] != body:
                raise DerivationError(f"marker {n} is on {markers[n][0]}, expected {body}")

    # Frames: columns are the project axes expressed in the osim body frame.
    R_T = isb_thorax(markers)
    R_S = isb_scapula(markers)
    R_H = isb_humerus(markers)

    # Joint centre: location of the glenohumeral joint's parent frame in the scapula body; the
    # joint's child frame is the humerus body origin and the joint has no translation.
    gh = data["joints"].get(GH_JOINT)
    if gh is None:
        raise DerivationError(f"joint {GH_JOINT} missing")
    parent, child = gh["frames"][gh["parent"]], gh["frames"][gh["child"]]
    if parent["body"] != "scapula" or child["body"] != "humerus":
        raise DerivationError(f"{GH_JOINT} does not connect scapula to humerus")
    if np.any(child["translation"] != 0.0):
        raise DerivationError(f"{GH_JOINT} child frame is not at the humerus origin")
    for t in gh["translations"]:
        if t["coordinates"] or any(c != 0.0 for c in t["constants"]):
            raise DerivationError(f"{GH_JOINT} has a translation")
    c_scap = parent["translation"]  # joint centre, osim scapula body frame
    gh_marker = markers["GH"][1]
    gh_offset = float(np.linalg.norm(gh_marker - child["translation"]))
    if gh_offset > 1e-9:
        raise DerivationError(f"marker GH is {gh_offset} m from the joint centre")

    # Humeral head sphere.
    head = data["wraps"].get(HEAD_WRAP)
    if head is None or head["type"] != "WrapSphere" or head["body"] != "humerus":
        raise DerivationError(f"WrapSphere {HEAD_WRAP} on the humerus missing")
    head_radius = head["radius"]
    head_centre = R_H.T @ (head["translation"] - child["translation"])
    head_offset = float(np.linalg.norm(head_centre))

    # Rest orientation of the scapula in the thorax (project frames).
    check_rotation(pose["R_thorax_scapula"], "R_thorax_scapula (osim)", 1e-9)
    R_rest = R_T.T @ pose["R_thorax_scapula"] @ R_S
    u, _, vt = np.linalg.svd(R_rest)
    R_rest = u @ vt
    check_rotation(R_rest, "R_thorax_scapula_rest")
    angles_isb = _degrees(yxz_angles(R_rest))  # ISB scapulothoracic sequence R = Ry(a) Rx(b) Rz(c)
    angles_osim = _degrees(yxz_angles(pose["R_thorax_scapula"] @ R_S))
    for ang, R in ((angles_isb, R_rest), (angles_osim, pose["R_thorax_scapula"] @ R_S)):
        a, b, c = (math.radians(x) for x in ang)
        Rc = matrix_from_yxz([a, b, c])
        if np.max(np.abs(Rc - R)) > 1e-9:
            raise DerivationError("YXZ decomposition failed")
    st_coords = data["joints"][ST_JOINT]["coordinates"]

    # Muscles.
    muscles = {}
    report_lines = []
    for key, label, lines, pcsa_cm2, pcsa_text in MUSCLES:
        weights, origins, insertions, parts = [], [], [], []
        for lname in lines:
            line = data["muscles"].get(lname)
            if line is None:
                raise DerivationError(f"muscle line {lname} missing")
            o, i = effective_points(line, lname)
            if o["body"] == "clavicle":
                o_scap = pose["R_scapula_clavicle"] @ o["location"] + pose["p_scapula_clavicle"]
                where = "on the clavicle, carried into the scapula at the rest pose"
            else:
                o_scap = o["location"]
                where = "on the scapula"
            o_proj = R_S.T @ (o_scap - c_scap)
            i_proj = R_H.T @ (i["location"] - child["translation"])
            w = line["max_isometric_force"]
            weights.append(w)
            origins.append(o_proj)
            insertions.append(i_proj)
            dropped = [p["name"] for p in line["points"] if p is not o and p is not i]
            parts.append(
                f"{lname} (origin {o['name']} {where}, insertion {i['name']} on the humerus, "
                f"weight max_isometric_force {w:g} N"
                + (f"; path points not used: {', '.join(dropped)}" if dropped else "")
                + (f"; wrap objects not used: {', '.join(line['wraps'])}" if line["wraps"] else "")
                + ")")
            report_lines.append({"muscle": key, "line": lname, "origin_point": o["name"],
                                 "origin_body": o["body"], "insertion_point": i["name"],
                                 "weight": w, "origin": o_proj, "insertion": i_proj,
                                 "wraps": line["wraps"], "dropped": dropped})
        wts = np.array(weights) / sum(weights)
        origin = np.sum(wts[:, None] * np.array(origins), axis=0)
        insertion = np.sum(wts[:, None] * np.array(insertions), axis=0)
        combine = (" + ".join(parts) + "; origin and insertion are the max_isometric_force-"
                   "weighted means of the constituents' points" if len(lines) > 1 else parts[0])
        geometry = (f"{MODEL_CITATION}, file {osim_name}: {combine}. Origin in the scapula frame "
                    f"(relative to the joint centre), insertion in the humerus frame; "
                    f"straight line from origin to insertion, wrapping only over the "
                    f"humeral-head sphere.")
        muscles[key] = {
            "name": label,
            "group": PAPER_GROUPS[key],
            "origin_body": "scapula",
            "insertion_body": "humerus",
            "origin_m": _round(origin),
            "insertion_m": _round(insertion),
            "pcsa_m2": round(pcsa_cm2 * 1e-4, 10),
            "source": {"geometry": geometry, "pcsa": f"{PCSA_CITATION}: {pcsa_text}"},
        }
        report_lines.append({"muscle": key, "line": "(combined)" if len(lines) > 1 else None,
                             "origin": origin, "insertion": insertion})

    # Shoulder girdle at rest and the further lines.
    girdle, girdle_report = derive_girdle(data, pose, R_T, R_S, R_rest, c_scap, osim_name)
    tension = specific_tension(data)
    for key, label, group, lname in EXTENDED:
        entry, ln_report = extended_line(data, pose, lname, girdle_report, R_S, R_H, c_scap,
                                         child["translation"], tension["sigma_pa"], osim_name)
        muscles[key] = {"name": label, "group": group, **entry}
        o = ln_report["origin"]
        if ln_report["origin_body"] == "thorax":
            o = R_rest.T @ o
        elif ln_report["origin_body"] == "clavicle":
            o = R_rest.T @ (girdle_report["R_tc"] @ o + R_T.T @ (girdle_report["sc_t"] - girdle_report["c_t"]))
        report_lines.append({"muscle": key, **ln_report, "origin_rest": o})

    # Elbow: centre and flexion axis of the joint 'elbow' in the humerus frame.
    elbow_block, elbow_report = derive_elbow(data, R_H, child["translation"], osim_name)

    # Glenoid.
    glenoid_radius = head_radius + GLENOID_RADIUS_EXCESS_M
    angles = {d: round(math.degrees(math.atan(r)), 1) for d, r in STABILITY_RATIOS.items()}

    # Arm (de Leva 1996).
    segments = {}
    for seg, vals in DE_LEVA.items():
        entry = {}
        for sex in ("male", "female"):
            mass, com, length = vals[sex]
            entry[sex] = {"mass_fraction": round(mass / 100.0, 6),
                          "com_fraction": round(com / 100.0, 6),
                          "length_m": round(length / 1000.0, 6)}
        g = vals["gyration"]
        entry["gyration_fractions"] = {"sagittal": round(g[0] / 100.0, 6),
                                       "frontal": round(g[1] / 100.0, 6),
                                       "longitudinal": round(g[2] / 100.0, 6)}
        segments[seg] = entry
    arm_length = round(sum(DE_LEVA[s][DEFAULT_SEX][2] for s in DE_LEVA) / 1000.0, 6)

    st_text = ", ".join(f"{n} {v:.6g}" for n, v in st_coords.items())
    R_rows = [[float(x) for x in row] for row in R_rest]

    anatomy = {
        "schema": SCHEMA,
        "name": "thoracoscapular shoulder model (Seth et al. 2019), right side, default posture",
        "side": "right",
        "geometry_scale": 1.0,
        "frames": {
            "thorax": ("ISB thorax frame (Wu et al. 2005, J Biomech 38:981) from markers IJ, C7, "
                       "PX, T8: Y from midpoint(PX,T8) to midpoint(IJ,C7) (superior); Z normal "
                       "to the plane through IJ, C7 and midpoint(PX,T8), pointing right "
                       "(lateral); X = Y x Z (anterior). Points given in this frame (origins "
                       "of thorax lines, girdle.sc_joint_m) are relative to the glenohumeral "
                       "joint centre at the rest posture."),
            "clavicle": ("ISB clavicle frame (Wu et al. 2005): Z from the sternoclavicular "
                         "to the acromioclavicular joint centre (lateral); X normal to Z and the "
                         "thorax Y axis at rest, pointing anterior; Y = Z x X (superior); origin "
                         "at the sternoclavicular joint centre. Origins of clavicle lines and "
                         "girdle.ac_joint_clavicle_m are given in this frame."),
            "scapula": ("ISB scapula frame (Wu et al. 2005) from markers AA, TS, AI: Z from TS "
                        "to AA (lateral); X normal to the plane (AI, AA, TS), pointing anterior; "
                        "Y = Z x X (superior); origin moved to the glenohumeral joint centre. "
                        "Muscle origins are given in this frame."),
            "humerus": ("ISB humerus frame, option 1 (Wu et al. 2005), from markers GH, EL, EM: "
                        "Y from midpoint(EL,EM) to GH (proximal); X normal to the plane (EL, EM, "
                        "GH), pointing anterior; Z = X x Y (lateral); origin at the glenohumeral "
                        "joint centre (marker GH). Muscle insertions and the head centre are "
                        "given in this frame. Insertions on the forearm (biarticular lines) "
                       "are expressed in this frame with the elbow extended; they turn about "
                       "the elbow axis (elbow) when it flexes."),
            "glenoid": ("origin at the joint centre; Z = outward normal of the fossa (towards "
                        "the humeral head), the scapula Z axis turned posteriorly by "
                        "retroversion_deg and superiorly by inclination_deg: Z = (-sin(rv) "
                        "cos(inc), sin(inc), cos(rv) cos(inc)) in the scapula frame; Y = the "
                        "scapula Y axis made orthogonal to Z (superior); X = Y x Z (anterior)."),
        },
        "scapula": {
            "R_thorax_scapula_rest": R_rows,
            "source": (
                f"{MODEL_CITATION}, file {osim_name}: orientation of the scapula frame in the "
                f"thorax frame (columns = scapula axes in thorax coordinates, v_thorax = R "
                f"v_scapula), evaluated with OpenSim at the model's default scapulothoracic "
                f"coordinates (ellipsoid joint '{ST_JOINT}': {st_text} rad), taken as the rest "
                f"posture. ISB YXZ angles: {angles_isb[0]:.1f} deg about Y "
                f"(positive = protraction), {angles_isb[1]:.1f} deg about X' (negative = "
                f"upward rotation), {angles_isb[2]:.1f} deg about Z'' (positive = posterior "
                f"tilt)."),
        },
        "girdle": girdle,
        "humeral_head": {
            "radius_m": _round(head_radius),
            "centre_m": _round(head_centre),
            "source": (f"{MODEL_CITATION}, file {osim_name}: WrapSphere '{HEAD_WRAP}' on the "
                       f"humerus (radius {1000 * head_radius:.2f} mm, centre = its translation, "
                       f"{head_offset * 1000:.2f} mm from the joint centre), centre in the "
                       f"humerus frame."),
        },
        "glenoid": {
            "radius_m": _round(glenoid_radius),
            "retroversion_deg": GLENOID_RETROVERSION_DEG,
            "inclination_deg": GLENOID_INCLINATION_DEG,
            "balance_stability_angles_deg": angles,
            "source": {
                "radius": ("humeral head radius + 2.3 mm: the glenoid's radius of curvature is "
                           "about 2.3 mm larger than the head's (Iannotti et al. 1992, J Bone "
                           "Joint Surg Am 74-A:491); concentric with the head sphere."),
                "orientation": ("relative to the ISB scapula frame: retroversion 1 deg, "
                                "superior inclination 4 deg, the mean version (about -1 deg, "
                                "i.e. 1 deg of retroversion) and mean inclination (about 4 deg) "
                                "of 344 scapulae in Churchill et al. 2001 (J Shoulder Elbow "
                                "Surg 10:327)."),
                "balance_stability_angles": (
                    "arctan(stability ratio), rounded to 0.1 deg, with the midpoints of the "
                    "ranges of the intact joint's stability ratios used in shoulder models "
                    "(Lippitt and Matsen 1993, Clin Orthop 291:20; Lippitt et al. 1993, J "
                    "Shoulder Elbow Surg 2:27): " + ", ".join(
                        f"{d} {r:g}" for d, r in STABILITY_RATIOS.items()) + "."),
            },
        },
        "max_stress_pa": MAX_STRESS_PA,
        "max_stress_source": MAX_STRESS_SOURCE,
        "muscles": muscles,
        "muscle_sets": {"paper": list(PAPER_SET), "extended": list(EXTENDED_SET)},
        "default_muscle_set": "extended",
        "arm": {
            "sex": DEFAULT_SEX,
            "body_mass_kg": DEFAULT_BODY_MASS_KG,
            "arm_length_m": arm_length,
            "source": ("de Leva 1996 (J Biomech 29:1223, Table 4): segment mass as a fraction of "
                       "body mass, centre of mass as a fraction of segment length from the "
                       "proximal end, radii of gyration as fractions of segment length about "
                       "the sagittal, frontal and longitudinal axes (the male radii, used for "
                       "both sexes), mean segment lengths; straight arm. Default subject: male, "
                       "75 kg, arm length = sum of the mean male upper arm, forearm and hand "
                       "lengths."),
            "segments": segments,
        },
        "elbow": elbow_block,
    }

    report = {
        "osim": osim_name, "R_T": R_T, "R_S": R_S, "R_H": R_H, "c_scap": c_scap,
        "gh_marker": gh_marker, "gh_offset": gh_offset, "head_radius": head_radius,
        "head_centre": head_centre, "head_translation": head["translation"],
        "R_rest": R_rest, "angles_isb": angles_isb, "angles_osim": angles_osim,
        "st_coords": st_coords, "pose": pose, "lines": report_lines,
        "girdle": girdle_report, "tension": tension, "elbow": elbow_report,
    }
    return anatomy, report


# ---------------------------------------------------------------------------------------------
# YAML output
# ---------------------------------------------------------------------------------------------
def _fmt_float(x: float) -> str:
    """Shortest round-trip repr that YAML 1.1 (PyYAML) and 1.2 both read as a float."""
    x = float(x) + 0.0
    if not math.isfinite(x):
        raise ValueError("non-finite value")
    s = repr(x)
    if "e" in s:
        mant, exp = s.split("e")
        if "." not in mant:
            mant += ".0"
        if exp[0] not in "+-":
            exp = "+" + exp
        s = f"{mant}e{exp}"
    elif "." not in s:
        s += ".0"
    return s


def _scalar(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float, np.floating, np.integer)):
        return _fmt_float(v)
    if isinstance(v, str):
        return json.dumps(v)
    raise TypeError(f"cannot write {type(v)}")


def _flow(v) -> str:
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k}: {_flow(x)}" for k, x in v.items()) + "}"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_flow(x) for x in v) + "]"
    return _scalar(v)


COMMENTS = {
    "frames": "descriptions of the frames used below",
    "muscles": "order: " + ", ".join(EXTENDED_SET) + " (the order everywhere)",
    "origin_m": "scapula frame, relative to the joint centre",
    "R_thorax_clavicle_rest": "rows; v_thorax = R v_clavicle",
    "sc_joint_m": "thorax frame, relative to the joint centre at rest",
    "ac_joint_clavicle_m": "clavicle frame, relative to the SC joint centre",
    "ac_joint_scapula_m": "scapula frame, relative to the joint centre",
    "insertion_m": "humerus frame",
    "centre_m": "humerus frame",
    "R_thorax_scapula_rest": "rows; v_thorax = R v_scapula",
}


ORIGIN_COMMENTS = {
    "scapula": "scapula frame, relative to the joint centre",
    "thorax": "thorax frame, relative to the joint centre at rest",
    "clavicle": "clavicle frame, relative to the SC joint centre",
}


def _emit(obj: dict, indent: int, lines: list) -> None:
    pad = "  " * indent
    for k, v in obj.items():
        comment = f"  # {COMMENTS[k]}" if k in COMMENTS else ""
        if k == "origin_m" and obj.get("origin_body") in ORIGIN_COMMENTS:
            comment = f"  # {ORIGIN_COMMENTS[obj['origin_body']]}"
        if isinstance(v, dict):
            flow = _flow(v)
            if all(not isinstance(x, (dict, list, str)) for x in v.values()) and len(flow) < 90:
                lines.append(f"{pad}{k}: {flow}{comment}")
            else:
                lines.append(f"{pad}{k}:{comment}")
                _emit(v, indent + 1, lines)
        elif isinstance(v, list) and v and isinstance(v[0], list):
            lines.append(f"{pad}{k}:{comment}")
            for row in v:
                lines.append(f"{pad}  - {_flow(row)}")
        else:
            lines.append(f"{pad}{k}: {_flow(v)}{comment}")


def to_yaml(anatomy: dict, osim_name: str) -> str:
    header = [
        f"# Default right-shoulder anatomy of shoulder_ros (schema {SCHEMA}).",
        f"# GENERATED by tools/derive_anatomy.py from {osim_name}: do not edit by hand.",
        "# Regenerate:  python tools/derive_anatomy.py -o config/anatomy_default.yaml",
        "# Verify:      python tools/derive_anatomy.py --check",
        "# SI units (m, m^2, Pa, kg); angles in degrees where the key says _deg.",
        "# Derivation and frames: docs/anatomy.md. A subject's own anatomy uses the same schema.",
        "# Muscle sets: paper = the paper's six lines; extended (default) = every reference-model",
        "# line that crosses the glenohumeral joint. Insertions on the forearm (insertion_body",
        "# forearm) are given with the elbow extended and turn about the elbow axis (elbow) when flexed.",
    ]
    lines: list = []
    _emit(anatomy, 0, lines)
    text = "\n".join(header + lines) + "\n"
    if compare(yaml.safe_load(text), anatomy, atol=0.0, rtol=0.0):
        raise DerivationError("YAML round trip changed the values")
    return text


def compare(a, b, path: str = "", atol: float = CHECK_ATOL, rtol: float = CHECK_RTOL) -> list:
    """Differences between two parsed anatomies (numbers within tolerance, rest exact)."""
    diffs = []
    num = (int, float, np.floating, np.integer)
    if isinstance(a, dict) and isinstance(b, dict):
        if list(a.keys()) != list(b.keys()):
            diffs.append(f"{path or '/'}: keys {list(a.keys())} != {list(b.keys())}")
        for k in a:
            if k in b:
                diffs += compare(a[k], b[k], f"{path}/{k}", atol, rtol)
    elif isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            diffs.append(f"{path}: length {len(a)} != {len(b)}")
        else:
            for i, (x, y) in enumerate(zip(a, b)):
                diffs += compare(x, y, f"{path}[{i}]", atol, rtol)
    elif (isinstance(a, num) and not isinstance(a, bool)
          and isinstance(b, num) and not isinstance(b, bool)):
        if abs(float(a) - float(b)) > atol + rtol * abs(float(b)):
            diffs.append(f"{path}: {a!r} != {b!r}")
    elif a != b or type(a) is not type(b):
        diffs.append(f"{path}: {a!r} != {b!r}")
    return diffs


# ---------------------------------------------------------------------------------------------
# Report for the documentation
# ---------------------------------------------------------------------------------------------
def report_markdown(report: dict, anatomy: dict) -> str:
    out = []
    out.append("Frame axes in the osim body frames (unit vectors):\n")
    out.append("| frame | body | X | Y | Z |")
    out.append("|---|---|---|---|---|")
    for label, key, body in (("thorax", "R_T", "thorax"), ("scapula", "R_S", "scapula"),
                             ("humerus", "R_H", "humerus")):
        R = report[key]
        cols = ["(" + ", ".join(f"{v:+.6f}" for v in R[:, j]) + ")" for j in range(3)]
        out.append(f"| {label} | {body} | " + " | ".join(cols) + " |")
    out.append("")
    out.append(f"Joint centre in the osim scapula body: ({_mm(report['c_scap'])}) mm; "
               f"marker GH in the humerus body: ({_mm(report['gh_marker'])}) mm "
               f"(offset from the joint centre {report['gh_offset']:.1e} m).")
    out.append(f"Head sphere '{HEAD_WRAP}': radius {1000 * report['head_radius']:.2f} mm, "
               f"centre ({_mm(report['head_translation'])}) mm in the humerus body = "
               f"({_mm(report['head_centre'])}) mm in the humerus frame, "
               f"{1000 * np.linalg.norm(report['head_centre']):.2f} mm from the joint centre.")
    out.append("")
    a, b, c = report["angles_isb"]
    ao, bo, co = report["angles_osim"]
    out.append("Rest orientation of the scapula, ISB YXZ angles (deg):\n")
    out.append("| relative to | about Y (+ protraction) | about X' (- upward rotation) | "
               "about Z'' (+ posterior tilt) |")
    out.append("|---|---|---|---|")
    out.append(f"| ISB thorax frame | {a:.2f} | {b:.2f} | {c:.2f} |")
    out.append(f"| osim thorax body | {ao:.2f} | {bo:.2f} | {co:.2f} |")
    out.append("")
    out.append("R_thorax_scapula_rest (rows):\n")
    for row in report["R_rest"]:
        out.append("    [" + ", ".join(f"{v:+.9f}" for v in row) + "]")
    out.append("")
    viol = report["pose"]["constraint_violation_m"]
    out.append("Constraint violation at the default coordinates: " + ", ".join(
        f"{k} {1000 * v:.2f} mm" for k, v in viol.items()) + f" (OpenSim "
        f"{report['pose']['opensim_version']}).")
    out.append("")
    r = report["head_radius"]
    cc = report["head_centre"]
    cn = float(np.linalg.norm(cc))
    out.append("Attachment points (mm; origins in the frame of their body (scapula unless the "
               "line says otherwise), insertions in the humerus frame) and their distances from "
               "the head-sphere centre (for thorax and clavicle origins: in the scapula frame at "
               "rest). The origin's distance "
               "from the sphere centre depends on the humeral orientation: |o| - |c| ... "
               f"|o| + |c| with |c| = {1000 * cn:.2f} mm; sphere radius {1000 * r:.2f} mm.\n")
    out.append("| element | line | origin point | origin (mm) | \\|o\\| from joint centre | "
               "from sphere centre | insertion point | insertion (mm) | \\|i\\| from joint "
               "centre | from sphere centre | inside sphere |")
    out.append("|---|---|---|---|---|---|---|---|---|---|---|")
    for ln in report["lines"]:
        if ln["line"] is None:
            continue
        o, i = ln["origin"], ln["insertion"]
        on = float(np.linalg.norm(ln.get("origin_rest", o)))
        di = float(np.linalg.norm(i - cc))
        inside = "yes" if di < r else "no"
        o_inside = " (can be inside)" if on - cn < r else ""
        body = ln.get("origin_body", "scapula")
        out.append(
            f"| {ln['muscle']} | {ln['line']} | {ln.get('origin_point', '')}"
            + (f" ({body})" if body != "scapula" else "") + f" | {_mm(o)} | "
            f"{1000 * on:.2f} | {1000 * (on - cn):.2f}-{1000 * (on + cn):.2f}{o_inside} | "
            f"{ln.get('insertion_point', '')} | {_mm(i)} | {1000 * np.linalg.norm(i):.2f} | "
            f"{1000 * di:.2f} | {inside} |")
    out.append("")
    out.append("Elements as written (rounded to 0.01 mm; origins in the frame of origin_body):\n")
    out.append("| element | group | origin body | origin (mm) | insertion (mm) | PCSA (cm^2) | "
               "insertion from sphere centre (mm) | inside |")
    out.append("|---|---|---|---|---|---|---|---|")
    for key, m in anatomy["muscles"].items():
        i = np.array(m["insertion_m"])
        di = float(np.linalg.norm(i - np.array(anatomy["humeral_head"]["centre_m"])))
        out.append(f"| {key} | {m['group']} | {m['origin_body']} | {_mm(m['origin_m'])} | {_mm(m['insertion_m'])} | "
                   f"{m['pcsa_m2'] * 1e4:.2f} | {1000 * di:.2f} | "
                   f"{'yes' if di < anatomy['humeral_head']['radius_m'] else 'no'} |")
    out.append("")
    out.append("Reference-model lines with their wrap objects and unused path points:\n")
    for ln in report["lines"]:
        if ln["line"] in (None, "(combined)"):
            continue
        out.append(f"- {ln['line']} ({ln['muscle']}): wraps {', '.join(ln['wraps']) or 'none'}; "
                   f"unused points {', '.join(ln['dropped']) or 'none'}; origin body "
                   f"{ln['origin_body']}"
                   + ("; origin a MovingPathPoint at the default pose" if ln.get("moving_origin") else "")
                   + (f"; insertion on the {ln['insertion_body']} (elbow extended)"
                      if ln.get("insertion_body", "humerus") != "humerus" else "")
                   + ("; path listed from the forearm" if ln.get("reversed") else ""))
    out.append("")
    g, gr = anatomy["girdle"], report["girdle"]
    out.append("Shoulder girdle at rest:\n")
    out.append("    R_thorax_clavicle_rest (rows):")
    for row in g["R_thorax_clavicle_rest"]:
        out.append("    [" + ", ".join(f"{v:+.9f}" for v in row) + "]")
    out.append("")
    out.append(f"- SC joint centre (thorax frame, from the rest joint centre): ({_mm(g['sc_joint_m'])}) mm, "
               f"{1e3 * float(np.linalg.norm(g['sc_joint_m'])):.2f} mm away")
    out.append(f"- AC joint centre in the clavicle frame (from SC): ({_mm(g['ac_joint_clavicle_m'])}) mm; "
               f"in the scapula frame (from the joint centre): ({_mm(g['ac_joint_scapula_m'])}) mm")
    out.append(f"- closure |sc + R_tc ac_c - R_ts ac_s|: {gr['closure'] * 1e3:.2g} mm as derived, "
               f"{gr['closure_rounded'] * 1e3:.4f} mm with the rounded values written; the AC "
               f"constraint's own gap at the default coordinates: {gr['constraint_gap'] * 1e3:.2g} mm")
    a, b, c = _degrees(yxz_angles(np.array(g["R_thorax_clavicle_rest"])))
    out.append(f"- clavicle ISB angles, R = Ry(a) Rx(b) Rz(c): a = {a:.2f} deg (negative = retraction: "
               f"the lateral end behind the SC joint), b = {b:.2f} deg (negative = elevation), "
               f"c = {c:.2f} deg (zero by the frame's definition: X normal to the thorax Y axis)")
    out.append("")
    t = report["tension"]
    out.append(f"Specific tension: sigma = {t['sigma_pa'] / 1e4:.2f} N/cm^2 (least squares); "
               f"ratio of the sums {t['ratio_of_sums_pa'] / 1e4:.2f} N/cm^2; per element "
               + ", ".join(f"{k} {r / 1e4:.1f}" for k, r in zip(PAPER_SET, t["ratios_pa"]))
               + " N/cm^2.\n")
    out.append("| element | reference line | max_isometric_force (N) | PCSA (cm^2) | range over the "
               "per-element tensions (cm^2) |")
    out.append("|---|---|---|---|---|")
    lo, hi = float(np.min(t["ratios_pa"])), float(np.max(t["ratios_pa"]))
    for key, _label, _group, lname in EXTENDED:
        F = next(ln["weight"] for ln in report["lines"] if ln.get("line") == lname)
        out.append(f"| {key} | {lname} | {F:g} | {anatomy['muscles'][key]['pcsa_m2'] * 1e4:.2f} | "
                   f"{F / hi * 1e4:.2f}-{F / lo * 1e4:.2f} |")
    return "\n".join(out) + "\n"


def moment_arm_markdown(osim_path: str) -> str:
    """Moment arms of the reference lines (OpenSim) next to their effective lines over 'hhead'.

    The comparison is implemented once, in ``shoulder_ros.validation.moment_arms`` (which also
    compares the six elements for docs/validation.md); this prints its per-line tables.
    """
    from shoulder_ros.validation.moment_arms import moment_arm_markdown as tables  # noqa: PLC0415

    return tables(osim_path)


# ---------------------------------------------------------------------------------------------
def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--osim", default=DEFAULT_OSIM, help="reference model file")
    parser.add_argument("-o", "--output", default=DEFAULT_OUTPUT, help="anatomy YAML to write")
    parser.add_argument("--check", action="store_true",
                        help="compare with the existing output instead of writing; exit 1 on "
                             "a difference")
    parser.add_argument("--report", action="store_true",
                        help="print the derivation tables (Markdown) to stdout instead of "
                             "writing")
    args = parser.parse_args(argv)

    if not os.path.isfile(args.osim):
        print(f"reference model not found: {args.osim}", file=sys.stderr)
        return 2
    try:
        anatomy, report = derive(args.osim)
        text = to_yaml(anatomy, report["osim"])
    except DerivationError as exc:
        print(f"derivation failed: {exc}", file=sys.stderr)
        return 2
    if args.report:
        sys.stdout.write(report_markdown(report, anatomy))
        sys.stdout.write("\n" + moment_arm_markdown(args.osim))
    if args.check:
        try:
            with open(args.output, encoding="utf-8") as f:
                existing = yaml.safe_load(f)
        except OSError as exc:
            print(f"check failed: cannot read {args.output}: {exc}", file=sys.stderr)
            return 1
        diffs = compare(existing, yaml.safe_load(text))
        if diffs:
            print(f"check failed: {args.output} differs from the derivation "
                  f"({len(diffs)} differences):", file=sys.stderr)
            for d in diffs[:50]:
                print("  " + d, file=sys.stderr)
            return 1
        print(f"check passed: {args.output} matches the derivation from {report['osim']}")
        return 0
    if not args.report:
        os.makedirs(os.path.dirname(os.path.abspath(args.output)), exist_ok=True)
        with open(args.output, "w", encoding="utf-8") as f:
            f.write(text)
        print(f"wrote {args.output}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
