"""The node's output messages as plain nested dictionaries (no ROS import).

The live node fills rclpy messages from these dictionaries and the bag tools fill rosbags
messages from the very same dictionaries, so a topic carries identical values live and offline.
Field names follow the ROS message definitions; types are named ``pkg/msg/Name``. A list of
nested messages is a list of dictionaries. ``byte`` fields (DiagnosticStatus.level) are ints.

Topics (relative names, so namespaces and remaps apply):

=============================  ==================================  ======================
topic                          type                                frame
=============================  ==================================  ======================
glenohumeral/contact_force     geometry_msgs/msg/WrenchStamped     glenoid
glenohumeral/rotator_cuff_force  geometry_msgs/msg/WrenchStamped   glenoid
glenohumeral/deltoid_force     geometry_msgs/msg/WrenchStamped     glenoid
muscle_forces                  std_msgs/msg/Float64MultiArray      (order in the layout label)
glenohumeral/muscle_forces     shoulder_msgs/msg/MuscleForces      glenoid (stamped, by name)
anterior_instability           std_msgs/msg/Bool                   -
stability                      shoulder_msgs/msg/StabilityEstimate glenoid
glenohumeral/markers           visualization_msgs/msg/MarkerArray  glenoid (rate limited)
/diagnostics                   diagnostic_msgs/msg/DiagnosticArray - (1 Hz)
=============================  ==================================  ======================

Muscle and group names come from the model (``model.muscle_names``, ``model.group_names``): pass
the model that produced the results (``model=``) to :func:`sample_messages` and
:func:`stability_estimate`; without it the default model's names are used, and a result with
another number of muscles or groups is an error.
"""

from __future__ import annotations

import math

import numpy as np

from .model.stability import StabilityState, rim_directions

__all__ = [
    "TOPICS",
    "STABILITY_TOPIC",
    "MARKERS_TOPIC",
    "DIAGNOSTICS_TOPIC",
    "stamp_dict",
    "sample_messages",
    "anterior_instability",
    "stability_estimate",
    "marker_array",
    "diagnostic_array",
    "muscle_layout_label",
    "OutputNames",
    "output_names",
]

CONTACT_TOPIC = "glenohumeral/contact_force"
CUFF_TOPIC = "glenohumeral/rotator_cuff_force"
DELTOID_TOPIC = "glenohumeral/deltoid_force"
MUSCLE_TOPIC = "muscle_forces"
NAMED_MUSCLE_TOPIC = "glenohumeral/muscle_forces"
FLAG_TOPIC = "anterior_instability"
STABILITY_TOPIC = "stability"
MARKERS_TOPIC = "glenohumeral/markers"
DIAGNOSTICS_TOPIC = "/diagnostics"

#: topic -> message type of the per-sample outputs (in publishing order)
TOPICS = {
    CONTACT_TOPIC: "geometry_msgs/msg/WrenchStamped",
    CUFF_TOPIC: "geometry_msgs/msg/WrenchStamped",
    DELTOID_TOPIC: "geometry_msgs/msg/WrenchStamped",
    MUSCLE_TOPIC: "std_msgs/msg/Float64MultiArray",
    NAMED_MUSCLE_TOPIC: "shoulder_msgs/msg/MuscleForces",
    FLAG_TOPIC: "std_msgs/msg/Bool",
    STABILITY_TOPIC: "shoulder_msgs/msg/StabilityEstimate",
}
MARKERS_TYPE = "visualization_msgs/msg/MarkerArray"
DIAGNOSTICS_TYPE = "diagnostic_msgs/msg/DiagnosticArray"



class OutputNames:
    """Muscle and group names of a model, with the per-model constants of the messages."""

    __slots__ = ("muscles", "groups", "stability_measure", "layout_label", "_muscle_list", "_group_list")

    def __init__(self, muscles, groups, stability_measure: str = "margin"):
        self.stability_measure = str(stability_measure)
        self.muscles = tuple(str(m) for m in muscles)
        self.groups = tuple(str(g) for g in groups)
        if not self.muscles or len(set(self.muscles)) != len(self.muscles):
            raise ValueError(f"muscle names must be distinct and not empty, got {list(self.muscles)!r}")
        if len(set(self.groups)) != len(self.groups):
            raise ValueError(f"group names must be distinct, got {list(self.groups)!r}")
        self.layout_label = muscle_layout_label(self.muscles)
        self._muscle_list = list(self.muscles)
        self._group_list = list(self.groups)

    def check(self, result) -> None:
        m, g = len(result.muscle_forces), len(result.group_forces)
        if m != len(self.muscles) or g != len(self.groups):
            raise ValueError(f"the result has {m} muscles and {g} groups, the names are for {len(self.muscles)} "
                             f"muscles ({','.join(self.muscles)}) and {len(self.groups)} groups: pass model= "
                             "(the model that produced the result)")


def muscle_layout_label(muscle_names) -> str:
    """The label of the Float64MultiArray ``muscle_forces``: the unit and the muscle order."""
    return "muscle forces [N]: " + ",".join(muscle_names)


_NAMES_CACHE: dict = {}


def output_names(model=None) -> OutputNames:
    """The :class:`OutputNames` of ``model`` (anything with ``muscle_names`` and ``group_names``);
    None: the default model's (``ShoulderModel.from_config()``)."""
    if model is None:
        key = None
    elif isinstance(model, OutputNames):
        return model
    else:
        key = (tuple(model.muscle_names), tuple(model.group_names))
    names = _NAMES_CACHE.get(key)
    if names is None:
        if key is None:
            from .model import ShoulderModel  # noqa: PLC0415 - only when no model is given

            default = ShoulderModel.from_config()
            names = OutputNames(default.muscle_names, default.group_names, default.settings.stability_measure)
        else:
            names = OutputNames(*key)
        _NAMES_CACHE[key] = names
    return names


def stamp_dict(stamp_ns: int) -> dict:
    sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
    return {"sec": int(sec), "nanosec": int(nsec)}


def _floats(a) -> list:
    """The values of ``a`` as a list of Python floats (one conversion, not one per element)."""
    return np.asarray(a, dtype=float).tolist()


def _vec(v) -> dict:
    x, y, z = _floats(v)
    return {"x": x, "y": y, "z": z}


def _wrench_stamped(header, force, torque) -> dict:
    return {"header": header, "wrench": {"force": _vec(force), "torque": _vec(torque)}}


def _rows(a, n: int) -> list:
    """The ``n`` rows of ``a`` as lists of Python floats."""
    return np.asarray(a, dtype=float).reshape(n, -1).tolist()


def _locus(valid, xy) -> dict:
    anterior, superior = _floats(xy)
    return {"valid": bool(valid), "anterior": anterior, "superior": superior}


def stability_estimate(out, header: dict, mode: str = "paper", model=None, stability_measure: str | None = None
                       ) -> dict:
    """shoulder_msgs/msg/StabilityEstimate fields for a stream output.

    ``model``: the model of the result (its muscle and group names; None: the default model's);
    ``stability_measure``: ``margin`` or ``capacity`` (None: the model's setting, else ``margin``).
    """
    r = out.result
    names = output_names(model)
    names.check(r)
    if stability_measure is None:
        settings = getattr(model, "settings", None)
        stability_measure = str(getattr(settings, "stability_measure", names.stability_measure))
    state = int(r.state)
    g_f, g_m, g_v, g_l = r.group_forces, r.group_moments, r.group_locus_valid, r.group_locus
    G = len(names.groups)
    return {
        "header": header,
        "state": state,
        "anterior_instability": anterior_instability(r),
        "valid": bool(r.valid),
        "humerothoracic_angles": _floats(r.humerothoracic),
        "glenohumeral_angles": _floats(r.glenohumeral),
        "hand_load": float(r.hand_load_kg),
        "muscle_names": list(names.muscles),
        "muscle_forces": _floats(r.muscle_forces),
        "muscle_stresses": _floats(r.muscle_stresses),
        "muscle_anterior_angles": _floats(r.muscle_anterior_angles),
        "muscle_wrapped": np.asarray(r.muscle_wrapped, dtype=bool).tolist(),
        "contact_force": _vec(r.contact_force),
        "contact_force_magnitude": float(r.contact_force_magnitude),
        "contact_force_body_weight": float(r.contact_force_bw),
        "contact_locus": _locus(r.contact_locus_valid, r.contact_locus),
        "anterior_angle": float(r.anterior_angle),
        "superior_angle": float(r.superior_angle),
        "anterior_margin": float(r.anterior_margin),
        "inside_stability_region": bool(r.inside_region),
        "rotator_cuff": {"force": _vec(r.rotator_cuff_force), "torque": _vec(r.rotator_cuff_moment)},
        "rotator_cuff_locus": _locus(r.rotator_cuff_locus_valid, r.rotator_cuff_locus),
        "deltoid": {"force": _vec(r.deltoid_force), "torque": _vec(r.deltoid_moment)},
        "deltoid_locus": _locus(r.deltoid_locus_valid, r.deltoid_locus),
        "group_names": list(names.groups),
        "group_wrenches": [{"force": {"x": f[0], "y": f[1], "z": f[2]}, "torque": {"x": m[0], "y": m[1], "z": m[2]}}
                           for f, m in zip(_rows(g_f, G), _rows(g_m, G))],
        "group_loci": [{"valid": v, "anterior": xy[0], "superior": xy[1]}
                       for v, xy in zip(np.asarray(g_v, dtype=bool).reshape(G).tolist(), _rows(g_l, G))],
        "solver_status": int(r.status),
        "load_sharing_mode": mode,
        "moment_residual": float(r.moment_residual),
        "stability_demand": float(r.stability_demand),
        "stability_demand_rotator_cuff": float(r.stability_demand_cuff),
        "stability_demand_deltoid": float(r.stability_demand_deltoid),
        "stability_feasible": bool(r.stability_feasible),
        "anterior_capacity_used": float(r.anterior_capacity),
        "anterior_capacity_feasible": bool(r.anterior_capacity_feasible),
        "stability_measure": stability_measure,
        "compute_time": float(r.compute_time),
    }


def muscle_forces_named(out, header: dict, model=None) -> dict:
    """shoulder_msgs/msg/MuscleForces fields: every muscle's name, force, activation and stress."""
    r = out.result
    names = output_names(model)
    names.check(r)
    f, a, s = r.muscle_forces.tolist(), r.activations.tolist(), r.muscle_stresses.tolist()
    return {"header": header,
            "muscles": [{"name": n, "force": f[i], "activation": a[i], "stress": s[i]}
                        for i, n in enumerate(names.muscles)]}


def anterior_instability(result) -> bool:
    """The ``anterior_instability`` flag of a result: the state is unstable and the estimate valid."""
    return bool(int(result.state) == StabilityState.UNSTABLE and bool(result.valid))


def sample_messages(out, frame_id: str = "glenoid", mode: str = "paper", model=None, topics=None) -> list:
    """[(topic, type, fields)] for the per-sample output topics, stamped with the input's stamp.

    ``model``: the model that produced ``out`` (names of its muscles and groups, its stability
    measure); None: the default model's names. ``topics``: the relative names (of :data:`TOPICS`)
    to build, e.g. the node's ``output_topics``; None: all. The others are not built; the list
    keeps the order of :data:`TOPICS`.
    """
    r = out.result
    names = output_names(model)
    names.check(r)
    want = TOPICS if topics is None else topics
    header = {"stamp": stamp_dict(out.stamp_ns), "frame_id": frame_id}
    zero = (0.0, 0.0, 0.0)
    est = stability_estimate(out, header, mode, names if model is None else model) if STABILITY_TOPIC in want else None
    n = len(names.muscles)
    msgs = []
    if CONTACT_TOPIC in want:
        msgs.append((CONTACT_TOPIC, TOPICS[CONTACT_TOPIC], _wrench_stamped(header, r.contact_force, zero)))
    if CUFF_TOPIC in want:
        msgs.append((CUFF_TOPIC, TOPICS[CUFF_TOPIC], _wrench_stamped(header, r.rotator_cuff_force,
                                                                     r.rotator_cuff_moment)))
    if DELTOID_TOPIC in want:
        msgs.append((DELTOID_TOPIC, TOPICS[DELTOID_TOPIC], _wrench_stamped(header, r.deltoid_force, r.deltoid_moment)))
    if MUSCLE_TOPIC in want:
        msgs.append((MUSCLE_TOPIC, TOPICS[MUSCLE_TOPIC], {
            "layout": {"dim": [{"label": names.layout_label, "size": n, "stride": n}], "data_offset": 0},
            "data": est["muscle_forces"] if est is not None else _floats(r.muscle_forces)}))
    if NAMED_MUSCLE_TOPIC in want:
        msgs.append((NAMED_MUSCLE_TOPIC, TOPICS[NAMED_MUSCLE_TOPIC], muscle_forces_named(out, header, names)))
    if FLAG_TOPIC in want:
        msgs.append((FLAG_TOPIC, TOPICS[FLAG_TOPIC], {"data": anterior_instability(r)}))
    if est is not None:
        msgs.append((STABILITY_TOPIC, TOPICS[STABILITY_TOPIC], est))
    return msgs


# -- markers -------------------------------------------------------------------------------
_RIM_CACHE: dict = {}  # (radius, balance stability angles, n) -> the rim's points as float triples


def _rim_points(anatomy, n: int = 72):
    """The stability-region rim on the fossa sphere (glenoid frame), closed polyline.

    Computed once per glenoid (radius and balance stability angles) and kept; every call
    returns new point dictionaries.
    """
    g = anatomy.glenoid
    key = (float(g.radius), tuple(sorted((str(k), float(v)) for k, v in g.balance_stability_angles.items())), n)
    rim = _RIM_CACHE.get(key)
    if rim is None:
        u = rim_directions(g.balance_stability_angles, n) * g.radius
        rim = tuple((float(p[0]), float(p[1]), float(p[2])) for p in np.vstack([u, u[:1]]))
        if len(_RIM_CACHE) >= 64:
            _RIM_CACHE.clear()
        _RIM_CACHE[key] = rim
    return [{"x": x, "y": y, "z": z} for x, y, z in rim]


def _on_fossa(radius, xy):
    x, y = float(xy[0]), float(xy[1])
    return {"x": x, "y": y, "z": -math.sqrt(max(radius * radius - x * x - y * y, 0.0))}


def _marker(header, ns, mid, mtype, color, scale, points=(), pose_xyz=(0.0, 0.0, 0.0), action=0, text=""):
    return {
        "header": header, "ns": ns, "id": mid, "type": mtype, "action": action,
        "pose": {"position": _vec(pose_xyz), "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}},
        "scale": _vec(scale), "color": {"r": color[0], "g": color[1], "b": color[2], "a": color[3]},
        "lifetime": {"sec": 0, "nanosec": 0}, "frame_locked": False, "points": list(points), "text": text,
    }


ARROW, SPHERE, LINE_STRIP, TEXT_VIEW_FACING = 0, 2, 4, 9
ADD, DELETE = 0, 2
#: arrow length per newton of contact force [m/N]
FORCE_ARROW_SCALE = 1e-4


#: the fields of :func:`marker_array` that change from sample to sample (paths of keys and list
#: indices); the others follow from the anatomy and the frame. The text is the last field whose
#: length changes.
MARKER_SAMPLE_FIELDS = tuple(
    [("markers", k, "header", "stamp", f) for k in range(6) for f in ("sec", "nanosec")]
    + [("markers", k, "action") for k in (1, 2, 3)]
    + [("markers", k, "pose", "position", c) for k in (1, 2, 3) for c in "xyz"]
    + [("markers", 4, "points", 1, c) for c in "xyz"]
    + [("markers", 5, "text")])


def marker_array(out, anatomy, frame_id: str = "glenoid") -> dict:
    """visualization_msgs/MarkerArray: rim, loci (contact, cuff, deltoid), contact-force arrow, state text.

    What changes from sample to sample is listed in :data:`MARKER_SAMPLE_FIELDS`.
    """
    r = out.result
    header = {"stamp": stamp_dict(out.stamp_ns), "frame_id": frame_id}
    R = anatomy.glenoid.radius
    ms = [_marker(header, "glenoid_rim", 0, LINE_STRIP, (0.8, 0.8, 0.8, 1.0), (0.0008, 0, 0), _rim_points(anatomy))]
    for mid, (ns, valid, xy, color) in enumerate((
            ("contact_locus", r.contact_locus_valid, r.contact_locus, (0.9, 0.1, 0.1, 1.0)),
            ("rotator_cuff_locus", r.rotator_cuff_locus_valid, r.rotator_cuff_locus, (0.1, 0.3, 0.9, 1.0)),
            ("deltoid_locus", r.deltoid_locus_valid, r.deltoid_locus, (0.1, 0.7, 0.2, 1.0))), start=1):
        if bool(valid):
            ms.append(_marker(header, ns, mid, SPHERE, color, (0.003, 0.003, 0.003), pose_xyz=tuple(_on_fossa(R, xy).values())))
        else:
            ms.append(_marker(header, ns, mid, SPHERE, color, (0.003, 0.003, 0.003), action=DELETE))
    f = np.asarray(r.contact_force, dtype=float)
    ms.append(_marker(header, "contact_force", 4, ARROW, (0.9, 0.5, 0.1, 1.0), (0.0015, 0.003, 0.004),
                      [{"x": 0.0, "y": 0.0, "z": 0.0}, _vec(FORCE_ARROW_SCALE * f)]))
    state = StabilityState(int(r.state)).name.lower()
    ms.append(_marker(header, "state", 5, TEXT_VIEW_FACING, (1.0, 1.0, 1.0, 1.0), (0, 0, 0.006),
                      pose_xyz=(0.0, R * 1.3, 0.0),
                      text=f"{state}  margin {math.degrees(float(r.anterior_margin)):.1f} deg  "
                           f"|F| {float(r.contact_force_magnitude):.0f} N"))
    return {"markers": ms}


# -- diagnostics ---------------------------------------------------------------------------
OK, WARN, ERROR, STALE = 0, 1, 2, 3


def diagnostic_array(stats, now_ns: int, *, name: str, hardware_id: str = "shoulder_ros", stale: bool,
                     input_rate_hz: float, state, stability_on: bool = True, extra: dict | None = None) -> dict:
    """diagnostic_msgs/DiagnosticArray with one status summarising a stream's counters."""
    p50, p99 = stats.compute_percentiles()
    values = {
        "input_rate_hz": f"{input_rate_hz:.1f}",
        "received": str(stats.received),
        "processed": str(stats.processed),
        "rejected": str(stats.rejected_total),
        **{f"rejected_{k}": str(v) for k, v in stats.rejected.items()},
        **{f"rejected_{k}": str(v) for k, v in stats.aux_rejected.items()},
        "lost_from_stamp_gaps": str(stats.lost),
        "zero_stamp_receive_time": str(stats.zero_stamps),
        "estimator_restarts": str(stats.restarts),
        "timeline_resyncs": str(stats.timeline_resyncs),
        "bounded_solves": str(stats.bounded),
        "saturated_solves": str(stats.saturated),
        "infeasible_solves": str(stats.best_effort),
        "stability_region_infeasible": str(stats.region_infeasible),
        "stability_demand_last_Pa2": f"{stats.last_demand:.6g}",
        "failed_solves": str(stats.failed),
        "hand_load_lapsed": str(stats.hand_load_lapsed),
        "interaction_wrench_lapsed": str(stats.wrench_lapsed),
        "compute_time_p50_ms": f"{p50 * 1e3:.3f}",
        "compute_time_p99_ms": f"{p99 * 1e3:.3f}",
        "warning_state": StabilityState(int(state)).name.lower(),
        "unstable_samples": str(stats.unstable_samples),
        "stability_topic": "on" if stability_on else "off (shoulder_msgs not importable)",
    }
    if extra:
        values.update({k: str(v) for k, v in extra.items()})
    if stale:
        level, message = STALE, "no joint_states input within the timeout"
    elif stats.failed or stats.rejected.get("solver_error", 0):
        level, message = ERROR, "solver failures"
    elif int(state) == StabilityState.UNSTABLE:
        level, message = WARN, "anterior instability"
    elif stats.rejected_total or stats.lost or stats.best_effort:
        level, message = WARN, "inputs rejected, lost or infeasible"
    else:
        level, message = OK, "ok"
    return {"header": {"stamp": stamp_dict(now_ns), "frame_id": ""},
            "status": [{"level": level, "name": name, "message": message, "hardware_id": hardware_id,
                        "values": [{"key": k, "value": v} for k, v in values.items()]}]}
