"""Sample shoulder_msgs messages and converters shared by the interface tests.

``full_estimate()`` sets every field of a StabilityEstimate to a non-default value, so a
transport that drops or mangles any field shows up in a comparison of :func:`plain` forms.
"""

from __future__ import annotations

import array
from typing import Any

import numpy as np

MUSCLES = ['SS', 'IS', 'SC', 'AD', 'MD', 'PD']


def full_estimate(frame_id: str = 'glenoid_r', sec: int = 1_700_000_000,
                  nanosec: int = 123_456_789) -> Any:
    """A StabilityEstimate with every field set to a distinctive non-default value."""
    from geometry_msgs.msg import Vector3, Wrench
    from shoulder_msgs.msg import Locus, StabilityEstimate

    msg = StabilityEstimate()
    msg.header.stamp.sec = sec
    msg.header.stamp.nanosec = nanosec
    msg.header.frame_id = frame_id
    msg.state = StabilityEstimate.STATE_UNSTABLE
    msg.anterior_instability = True
    msg.valid = True
    msg.humerothoracic_angles = [0.35, 1.2, -0.4]
    msg.glenohumeral_angles = [0.5, 0.8, -0.25]
    msg.hand_load = 2.5
    msg.muscle_names = list(MUSCLES)
    msg.muscle_forces = [110.5, 95.25, 140.0, 60.125, 180.75, 20.5]
    msg.muscle_stresses = [1.1e5, 0.9e5, 1.4e5, 0.6e5, 1.8e5, 0.2e5]
    msg.muscle_anterior_angles = [0.01, -0.2, 0.3, 0.45, 0.05, -0.5]
    msg.muscle_wrapped = [True, False, True, False, False, True]
    msg.contact_force = Vector3(x=120.5, y=-45.25, z=380.125)
    msg.contact_force_magnitude = 401.3
    msg.contact_force_body_weight = 0.5625
    msg.contact_locus = Locus(valid=True, anterior=0.0081, superior=-0.0032)
    msg.anterior_angle = 0.31
    msg.superior_angle = -0.12
    msg.anterior_margin = -0.035
    msg.inside_stability_region = True
    msg.rotator_cuff = Wrench()
    msg.rotator_cuff.force = Vector3(x=10.0, y=20.0, z=300.0)
    msg.rotator_cuff.torque = Vector3(x=1.5, y=-2.5, z=0.75)
    msg.rotator_cuff_locus = Locus(valid=True, anterior=0.001, superior=0.002)
    msg.deltoid = Wrench()
    msg.deltoid.force = Vector3(x=-30.0, y=150.0, z=90.0)
    msg.deltoid.torque = Vector3(x=4.0, y=0.5, z=-3.25)
    msg.deltoid_locus = Locus(valid=True, anterior=-0.012, superior=0.021)
    msg.group_names = ['deltoid', 'rotator_cuff', 'biceps_brachii']
    msg.group_wrenches = [Wrench(force=Vector3(x=1.0 + k, y=2.0 - k, z=3.5 * k),
                                 torque=Vector3(x=0.5 * k, y=-0.25, z=float(k)))
                          for k in range(3)]
    msg.group_loci = [Locus(valid=k != 1, anterior=0.001 * k, superior=-0.002 * k) for k in range(3)]
    msg.solver_status = StabilityEstimate.SOLVE_BOUNDED
    msg.load_sharing_mode = 'constrained'
    msg.moment_residual = 1.25e-9
    msg.stability_demand = 3.5e9
    msg.stability_demand_rotator_cuff = 2.0e9
    msg.stability_demand_deltoid = 1.5e9
    msg.stability_feasible = True
    msg.anterior_capacity_used = 0.375
    msg.anterior_capacity_feasible = True
    msg.stability_measure = 'capacity'
    msg.compute_time = 8.5e-5
    return msg


def full_muscle_forces(frame_id: str = 'glenoid_r', sec: int = 1_700_000_000, nanosec: int = 5) -> Any:
    """A MuscleForces message with every field set to a distinctive non-default value."""
    from shoulder_msgs.msg import MuscleForce, MuscleForces

    msg = MuscleForces()
    msg.header.stamp.sec, msg.header.stamp.nanosec, msg.header.frame_id = sec, nanosec, frame_id
    msg.muscles = [MuscleForce(name=name, force=10.5 * (k + 1), activation=0.0625 * (k + 1), stress=1.5e4 * (k + 1))
                   for k, name in enumerate(MUSCLES)]
    return msg


def plain(value: Any) -> Any:
    """Plain Python form of an rclpy message, a rosbags message or a field value.

    Messages become dicts of field name to value (rclpy's own field order), arrays become
    lists, numpy scalars Python scalars, so messages of both libraries compare with ``==``.
    """
    if hasattr(value, 'get_fields_and_field_types'):
        return {name: plain(getattr(value, name)) for name in value.get_fields_and_field_types()}
    if hasattr(value, '__msgtype__'):
        names = [name for name in value.__dataclass_fields__
                 if not name.isupper() and name != '__msgtype__']
        return {name: plain(getattr(value, name)) for name in names}
    if isinstance(value, (list, tuple, np.ndarray, array.array)):
        return [plain(item) for item in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


def leaves(tree: Any, path: str = '') -> dict[str, Any]:
    """Flatten a :func:`plain` dict to ``{'header.stamp.sec': value, ...}``; lists stay leaves."""
    if isinstance(tree, dict):
        out: dict[str, Any] = {}
        for key, sub in tree.items():
            out.update(leaves(sub, f'{path}.{key}' if path else key))
        return out
    return {path: tree}


_NUMPY_DTYPES = {
    'bool': np.bool_, 'byte': np.uint8, 'char': np.uint8,
    'int8': np.int8, 'uint8': np.uint8, 'int16': np.int16, 'uint16': np.uint16,
    'int32': np.int32, 'uint32': np.uint32, 'int64': np.int64, 'uint64': np.uint64,
    'float32': np.float32, 'float64': np.float64,
}


def to_rosbags(msg: Any, typename: str, typestore: Any) -> Any:
    """Convert an rclpy message to the rosbags message of ``typename`` (types from typestore)."""
    _, fields = typestore.fielddefs[typename]
    kwargs = {name: _convert(getattr(msg, name), node, typestore) for name, node in fields}
    return typestore.types[typename](**kwargs)


def _convert(value: Any, node: tuple[Any, Any], typestore: Any) -> Any:
    from rosbags.interfaces import Nodetype

    kind, detail = node
    if kind == Nodetype.BASE:
        return value
    if kind == Nodetype.NAME:
        return to_rosbags(value, detail, typestore)
    if kind in (Nodetype.ARRAY, Nodetype.SEQUENCE):
        (elem_kind, elem_detail), _ = detail
        if elem_kind == Nodetype.BASE and elem_detail[0] in _NUMPY_DTYPES:
            return np.array(list(value), dtype=_NUMPY_DTYPES[elem_detail[0]])
        return [_convert(item, (elem_kind, elem_detail), typestore) for item in value]
    raise ValueError(f'unsupported rosbags node kind {kind!r} for value {value!r}')


def stream_run(duration: float = 2.0, rate_hz: float = 50.0):
    """(model, stream, outputs): the default model's stream over the paper's motion, sample by
    sample, as the node runs it (the rejected samples left out)."""
    from shoulder_ros.model import ShoulderModel
    from shoulder_ros.model.stream import DEFAULT_JOINT_NAMES, StabilityStream
    from shoulder_ros.motions import builtin_motion

    model = ShoulderModel.from_config()
    stream = StabilityStream(model)
    t, q = builtin_motion("abduction_external_rotation", duration=duration, rate_hz=rate_hz)
    outs = [stream.process(1_000_000_000 + int(round(tk * 1e9)), DEFAULT_JOINT_NAMES, qk) for tk, qk in zip(t, q)]
    return model, stream, [o for o in outs if hasattr(o, "result")]
