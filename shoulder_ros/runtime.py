"""The parameters of ``stability_node`` and ``bag process``: one table and one validation.

No ROS import: the table is plain data, so the node (:mod:`shoulder_ros.node.stability_node`),
``bag process`` (:mod:`shoulder_ros.bag.process`), the documentation (``docs/node.md``) and the
parameters file (``config/stability_node.yaml``) all use the same names, types, ranges and
checks. :func:`check_parameters` is the one validation of a set of values: the node applies it
to the values it is started with (``-p``, ``--params-file``) and ``bag process`` to its
parameters file, so both accept and refuse the same sets with the same messages.

Model parameters map one to one onto the validated model settings
(:class:`shoulder_ros.model.config.Settings`, same flat names): they are passed to
``ShoulderModel.from_config`` and the model's own validation gives the error message. Their
default is ``None`` here, meaning "the value of the model file (``model_config``, or the
``preset``)". :func:`model_overrides` takes the ones given, in table order, and
:func:`model_from_parameters` builds the model once from the file and all of them; the node
then declares every model parameter with the effective value of that model, so ``ros2 param
get`` shows what is used, including a value that depends on another (the de Leva arm length on
``sex``, the head radius on ``geometry_scale``). Their ranges, strict minima and units are the
bounds of the settings (:data:`shoulder_ros.model.config.BOUNDS`, the one declaration, which
``Settings.validated`` checks) so that tools such as rqt_reconfigure show them.

Types follow ROS: a parameter keeps the type it is given, so a double must be written with a
decimal point (``3.0``, not ``3``) and an array of doubles as floats; :func:`check_parameters`
refuses an integer for a double in a ``bag process`` parameters file exactly as the node does.

Node parameters (topics, queues, timeouts, frames) are validated here, by :func:`check_value`.
``output_topics`` chooses the per-sample topics (:data:`shoulder_ros.outputs.TOPICS`, relative
names) that the node publishes and ``bag process`` writes; the others are not built at all.

``lock_stability_settings`` (read-only, so only a parameters file or ``-p`` at start can set it)
makes the warning settings :data:`LOCKABLE` (``threshold_deg``, ``hysteresis_deg``) read-only
for the life of the node: :func:`is_read_only` says which parameters are, and the node declares
them so (``ros2 param describe`` shows it; ``ros2 param set`` is refused with a reason).

Policies shared by the node and ``bag process``, so that live and offline outputs agree:
:func:`undeclared` and its two messages (a set of values at start, a change at run time),
:class:`MarkerSchedule` (which samples get markers: a grid on the sample stamps) and
:func:`diagnostics_status` (the ``/diagnostics`` status of a stream).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from .model.config import BOUNDS, PRESETS
from .outputs import TOPICS as OUTPUT_TOPICS
from .model.stream import DEFAULT_JOINT_NAMES, sensor_transform
from .model.validation import ConfigError, as_float, as_vector, quote, read_yaml

__all__ = ['ParamSpec', 'PARAMS', 'PARAMS_BY_NAME', 'NODE_NAME', 'MODEL_SETTING_PARAMS', 'LOCK_PARAM', 'LOCKABLE',
           'check_value', 'check_output_topics', 'OUTPUT_TOPICS', 'is_read_only', 'node_parameters_from_file',
           'model_from_parameters', 'stream_from_parameters', 'sensor_parameters', 'check_parameters', 'check_type',
           'ROS_OWN_PARAMETERS', 'TYPES', 'model_overrides', 'undeclared', 'unknown_parameters_error',
           'undeclared_change_message', 'MarkerSchedule', 'diagnostics_status']

NODE_NAME = 'stability_node'

DOUBLE, INTEGER, STRING, BOOL, DOUBLE_ARRAY, STRING_ARRAY = (
    'double', 'integer', 'string', 'bool', 'double[]', 'string[]')
TYPES = (DOUBLE, INTEGER, STRING, BOOL, DOUBLE_ARRAY, STRING_ARRAY)
#: parameters rclpy declares on every node (accepted, and left to rclpy)
ROS_OWN_PARAMETERS = ('use_sim_time', 'start_type_description_service')


@dataclass(frozen=True)
class ParamSpec:
    """One ROS parameter of the node.

    ``default`` None: taken from the model file (only for ``setting`` parameters).
    ``range``: (from, to) for double and integer parameters (inclusive; see ``strict_min``).
    ``setting``: the flat model setting it maps onto, or None for a node parameter.
    """

    name: str
    type: str
    default: object
    description: str
    read_only: bool
    range: tuple | None = None
    setting: str | None = None
    strict_min: bool = False
    unit: str = ''


def _p(name, type_, default, description, *, read_only, range_=None, setting=None, strict_min=False,
       unit=''):
    """A table entry; a model setting's range, strict minimum and unit come from its :data:`BOUNDS`."""
    bound = BOUNDS.get(setting)
    if bound is not None:
        if type_ != (INTEGER if bound.integer else DOUBLE):
            raise TypeError(f'parameter {name}: type {type_} but the bounds of setting {setting} are '
                            f'{"integers" if bound.integer else "floats"}')
        range_ = (bound.minimum, bound.maximum) if bound.ranged else None
        strict_min, unit = bound.strict_min, bound.unit
    return ParamSpec(name, type_, default, description, read_only, range_, setting, strict_min, unit)


PARAMS: tuple[ParamSpec, ...] = (
    # -- structural: the input, the queue, the frames ----------------------------------------
    _p('joint_names', STRING_ARRAY, list(DEFAULT_JOINT_NAMES),
       'JointState names of the three humerothoracic angles (ISB YXY, rad): plane of elevation, '
       'elevation, axial rotation (positive internal). Other joints in the message are ignored.',
       read_only=True),
    _p('elbow_joint_name', STRING, '',
       'JointState name of the elbow flexion (rad, 0 extended, positive flexion; -10 to 160 deg); '
       'empty: the elbow extended. When set, a sample without it or with the angle out of range is '
       'rejected and counted.', read_only=True),
    _p('queue_depth', INTEGER, 2000,
       'History depth (KEEP_LAST) of the best-effort joint_states subscription: samples that '
       'arrive while a callback runs wait here instead of being dropped. 2000 holds 2 s of a '
       '1 kHz stream.', read_only=True, range_=(1, 100000)),
    _p('frame_id', STRING, 'glenoid',
       'frame_id of every output (glenoid frame: X anterior, Y superior, Z the outward normal of '
       'the glenoid, origin at the joint centre).', read_only=True),
    _p('wrench_frame_id', STRING, 'humerus',
       'frame_id of interaction_wrench messages given in the humerus frame (a force sensor\'s own '
       'frame: wrench_sensor_frame); wrenches in other frames are rejected and counted.', read_only=True),
    _p('wrench_sensor_frame', STRING, '',
       'A second frame_id accepted on interaction_wrench: the frame of a force sensor fixed to the '
       'arm (empty: none). Its wrenches are transformed to the humerus frame with '
       'wrench_sensor_translation and wrench_sensor_rotation, moment included, the force acting at '
       'the sensor origin.', read_only=True),
    _p('wrench_sensor_translation', DOUBLE_ARRAY, [0.0, 0.0, 0.0],
       'Origin of the wrench_sensor_frame in the humerus frame; within 2 m of the joint centre.',
       read_only=True, unit='m'),
    _p('wrench_sensor_rotation', DOUBLE_ARRAY, [0.0, 0.0, 0.0, 1.0],
       'Orientation of the wrench_sensor_frame in the humerus frame, a unit quaternion x y z w '
       '(norm 1 within 0.001): a vector v_s in the sensor frame is R v_s in the humerus frame.',
       read_only=True),
    _p('output_topics', STRING_ARRAY, list(OUTPUT_TOPICS),
       'Per-sample topics published, by their names relative to the node namespace: any of '
       + ', '.join(OUTPUT_TOPICS) + ' (default: all). The others are neither built nor published; '
       'empty ([]): only glenohumeral/markers and /diagnostics. Each published topic costs CPU per '
       'sample (docs/node.md: publishing less at high rates).', read_only=True),
    _p('diagnostics_period_s', DOUBLE, 1.0, 'Period of the /diagnostics status.', read_only=True,
       range_=(0.05, 60.0), unit='s'),
    # -- the model (mapped onto the model settings) -------------------------------------------
    _p('model_config', STRING, '',
       'Path of a model file (schema shoulder_ros.model/1); empty: the package default '
       'config/model.yaml. The model parameters below override single settings of that file.',
       read_only=True),
    _p('preset', STRING, 'default',
       'Named model file of the package used when model_config is empty: ' + ', '.join(PRESETS)
       + ' (default: the validated model; paper: the paper\'s six lines, 2:1 rhythm and minimum '
       'squared stress).', read_only=True),
    _p('side', STRING, None, 'Shoulder computed: right or left (ISB mirrored frames for a left arm).',
       read_only=True, setting='side'),
    _p('sex', STRING, None, 'male or female: the de Leva segment tables used.', read_only=True,
       setting='sex'),
    _p('body_mass_kg', DOUBLE, None, 'Subject body mass (arm segment masses, %BW).', read_only=True,
       setting='body_mass_kg'),
    _p('geometry_scale', DOUBLE, None, 'Factor on the joint geometry (attachments, head, glenoid).',
       read_only=True, setting='geometry_scale'),
    _p('arm_length_m', DOUBLE, None, 'Shoulder to hand end.', read_only=True, setting='arm_length_m'),
    _p('head_radius_m', DOUBLE, None, 'Radius of the humeral-head sphere the muscles wrap over.',
       read_only=True, setting='head_radius_m'),
    _p('max_stress', DOUBLE, None, 'Maximum muscle stress k: upper bound F <= k PCSA.', read_only=True,
       setting='max_stress'),
    _p('muscle_set', STRING, None, 'Named set of muscle lines of the anatomy (e.g. paper, extended).',
       read_only=True, setting='muscle_set'),
    _p('rhythm_model', STRING, None, 'Scapulohumeral rhythm: inman_2to1 (the paper\'s) or '
       'de_groot_brand_2001 (3-D).', read_only=True, setting='rhythm_model'),
    _p('rhythm_ratio', DOUBLE, None, 'Scapulohumeral rhythm: glenohumeral to scapular elevation '
       'above the onset.', read_only=True, setting='rhythm_ratio'),
    _p('rhythm_onset_deg', DOUBLE, None, 'Humerothoracic elevation below which all elevation is '
       'glenohumeral.', read_only=True, setting='rhythm_onset_deg'),
    _p('gravity_direction', DOUBLE_ARRAY, None, 'Direction of gravity in the thorax frame (X anterior, '
       'Y superior, Z lateral), normalised: upright [0, -1, 0], supine [-1, 0, 0], reclined in '
       'between.', read_only=True, setting='gravity_direction'),
    _p('gravity_mps2', DOUBLE, None, 'Magnitude of gravity.', read_only=True, setting='gravity_mps2'),
    _p('cutoff_hz', DOUBLE, None, 'Bandwidth of the causal rate estimator (delay: see docs/node.md).',
       read_only=True, setting='cutoff_hz'),
    _p('max_gap_s', DOUBLE, None, 'A stamp gap longer than this restarts the rate estimator.',
       read_only=True, setting='max_gap_s'),
    _p('session_gap_s', DOUBLE, None, 'A stamp gap longer than this is a pause between two sessions '
       '(counted in pauses), not lost samples; shorter gaps count the samples that never arrived.',
       read_only=True, setting='session_gap_s'),
    _p('load_sharing_mode', STRING, None, 'Load-sharing method: paper (minimum sum of squared muscle '
       'stresses with bounds), constrained (also keeps the contact force inside the stability '
       'region) or penalty (penalises the force outside the region).', read_only=True,
       setting='load_sharing_mode'),
    _p('penalty_weight', DOUBLE, None, 'penalty mode: weight of the squared distance of the contact '
       'force outside the stability region (in body weights).', read_only=True, setting='penalty_weight'),
    _p('region_sides', INTEGER, None, 'Sides of the polygon approximating the stability region in '
       'the constrained and penalty modes.', read_only=True, setting='region_sides'),
    _p('stability_demand', BOOL, None, 'Compute the stability demand (the extra effort of keeping the '
       'force inside the region; one more solve per sample).', read_only=True,
       setting='stability_demand'),
    # -- safety: lock the warning settings for the life of the node ---------------------------
    _p('lock_stability_settings', BOOL, False,
       'When true, threshold_deg and hysteresis_deg are read-only while the node runs: the values '
       'given at start (parameters file, -p, or the model file) stay in force and a run-time change '
       'is refused.', read_only=True),
    # -- changeable at run time (threshold_deg and hysteresis_deg unless locked) --------------
    _p('threshold_deg', DOUBLE, None, 'Anterior stability margin below which the state becomes '
       'unstable.', read_only=False, setting='threshold_deg'),
    _p('hysteresis_deg', DOUBLE, None, 'Margin above the threshold needed to return to stable.',
       read_only=False, setting='hysteresis_deg'),
    _p('min_compression_bw', DOUBLE, None, 'Compression of the joint (contact force into the glenoid, in '
       'body weights) below which there is no valid estimate (state unknown), e.g. the arm hanging.',
       read_only=True, setting='min_compression_bw'),
    _p('stability_measure', STRING, None, 'What the state judges: margin (the paper\'s anterior '
       'stability margin, against threshold_deg) or capacity (the anterior stability capacity used, '
       'against capacity_threshold).', read_only=True, setting='stability_measure'),
    _p('capacity_threshold', DOUBLE, None, 'capacity measure: capacity used above which the state is '
       'unstable (1: the muscles cannot do it at all).', read_only=True, setting='capacity_threshold'),
    _p('capacity_hysteresis', DOUBLE, None, 'capacity measure: how far below capacity_threshold the '
       'capacity used must fall to return to stable (0 to 1, below capacity_threshold).', read_only=True,
       setting='capacity_hysteresis'),
    _p('muscle_force_length', BOOL, None, 'capacity measure: each line\'s maximal force at its current '
       'fibre length (active force-length) and the passive force of stretched lines (force_length_curves; '
       'see docs/model.md).', read_only=True, setting='muscle_force_length'),
    _p('force_length_curves', STRING, None, 'muscle_force_length: the force-length curves, millard_2012 (the '
       'reference model\'s own) or thelen_2003.', read_only=True, setting='force_length_curves'),
    _p('hand_load_kg', DOUBLE, None, 'Mass held in the hand until a hand_load message arrives.',
       read_only=False, setting='hand_load_kg'),
    _p('load_timeout_s', DOUBLE, 0.5, 'A hand_load or interaction_wrench value older than this (at a '
       "sample's stamp) lapses to zero, counted in the diagnostics.", read_only=False,
       range_=(0.001, 3600.0), unit='s'),
    _p('wrench_point', DOUBLE_ARRAY, None, 'Point of application of the interaction force, humerus '
       'frame; default: the centre of mass of the hand.', read_only=False, unit='m'),
    _p('marker_rate_hz', DOUBLE, 30.0, 'Maximum rate of glenohumeral/markers, in sample-stamp time (as '
       'bag process); 0 switches the markers off.', read_only=False, range_=(0.0, 1000.0), unit='Hz'),
    _p('stale_timeout_s', DOUBLE, 1.0, 'Diagnostics report STALE when no joint_states sample arrived '
       'for this long.', read_only=False, range_=(0.01, 3600.0), unit='s'),
)

PARAMS_BY_NAME = {p.name: p for p in PARAMS}
MODEL_SETTING_PARAMS = tuple(p.name for p in PARAMS if p.setting)
#: the node parameter that locks the warning settings, and the parameters it makes read-only
LOCK_PARAM = 'lock_stability_settings'
LOCKABLE = ('threshold_deg', 'hysteresis_deg')
#: array parameters that may be empty (an empty ``output_topics``: no per-sample topic)
EMPTY_ARRAY_OK = ('output_topics',)
#: a wrench_point farther than this from the joint centre is refused [m]
MAX_WRENCH_POINT_M = 2.0


def is_read_only(name: str, locked: bool) -> bool:
    """Whether parameter ``name`` is read-only at run time, with the lock set to ``locked``."""
    return PARAMS_BY_NAME[name].read_only or (bool(locked) and name in LOCKABLE)


def check_output_topics(value) -> list:
    """``output_topics``: a list of distinct names of :data:`OUTPUT_TOPICS` (empty allowed); raises ConfigError."""
    if not _is_sequence(value) or not all(isinstance(t, str) for t in value):
        raise ConfigError(f'output_topics must be a list of topic names, got {quote(value)}')
    topics = list(value)
    unknown = [t for t in topics if t not in OUTPUT_TOPICS]
    if unknown:
        hint = (' (names relative to the node namespace, without a leading /)'
                if any(t.lstrip('/') in OUTPUT_TOPICS for t in unknown) else '')
        raise ConfigError(f'output_topics: unknown topic(s) {_quoted(unknown)} in {quote(topics)}{hint}; the '
                          f'per-sample topics are {", ".join(OUTPUT_TOPICS)}')
    repeated = [t for k, t in enumerate(topics) if t in topics[:k]]
    if repeated:
        raise ConfigError(f'output_topics: {_quoted(dict.fromkeys(repeated))} given more than once in '
                          f'{quote(topics)}')
    return topics


def check_value(name: str, value):
    """Validate a node parameter (one without ``setting``); returns the value or raises ConfigError.

    Model parameters are validated by the model settings instead.
    """
    spec = PARAMS_BY_NAME[name]
    src = 'parameter'
    if name == 'output_topics':
        return check_output_topics(value)
    if name == 'joint_names':
        names = list(value)
        if len(names) != 3 or len(set(names)) != 3 or not all(isinstance(n, str) and n for n in names):
            raise ConfigError(f'joint_names must be three distinct non-empty names, got {quote(names)}')
        return names
    if name == 'wrench_point':
        p = as_vector(list(value), name, source=src)
        if float(math.sqrt(float((p * p).sum()))) > MAX_WRENCH_POINT_M:
            raise ConfigError(f'wrench_point must lie within {MAX_WRENCH_POINT_M:g} m of the joint centre, '
                              f'got {quote(p.tolist())}')
        return [float(x) for x in p]
    if name in ('wrench_sensor_translation', 'wrench_sensor_rotation'):
        if not _is_sequence(value):
            raise ConfigError(f'{name} must be a list of numbers, got {quote(value)}')
        zero = ([0.0] * 3, [0.0, 0.0, 0.0, 1.0])
        args = (value, zero[1]) if name == 'wrench_sensor_translation' else (zero[0], value)
        try:
            sensor_transform(*args)
        except ValueError as err:
            raise ConfigError(str(err)) from None
        return [float(x) for x in value]
    if name == 'elbow_joint_name':
        if not isinstance(value, str) or value != value.strip():
            raise ConfigError(f'{name} must be a joint name without spaces at the ends (empty: none), '
                              f'got {quote(value)}')
        return value
    if name == 'wrench_sensor_frame':
        if not isinstance(value, str) or value != value.strip():
            raise ConfigError(f'{name} must be a frame name without spaces at the ends (empty: none), '
                              f'got {quote(value)}')
        return value
    if name == 'preset':
        if not isinstance(value, str) or value not in PRESETS:
            raise ConfigError(f'preset must be one of {", ".join(PRESETS)}, got {quote(value)}')
        return value
    if name in ('frame_id', 'wrench_frame_id'):
        if not isinstance(value, str) or not value.strip() or value != value.strip():
            raise ConfigError(f'{name} must be a non-empty frame name without spaces at the ends, '
                              f'got {quote(value)}')
        return value
    if spec.type == INTEGER:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f'{name} must be an integer, got {quote(value)}')
        lo, hi = spec.range
        if not lo <= value <= hi:
            raise ConfigError(f'{name} must lie in [{lo}, {hi}], got {quote(value)}')
        return int(value)
    if spec.type == DOUBLE:
        lo, hi = spec.range
        return as_float(value, name, source=src, minimum=lo, maximum=hi, strict_min=spec.strict_min)
    if spec.type == STRING and not isinstance(value, str):
        raise ConfigError(f'{name} must be a string, got {quote(value)}')
    if spec.type == BOOL and not isinstance(value, bool):
        raise ConfigError(f'{name} must be true or false, got {quote(value)}')
    return value


def undeclared(names, ignore=ROS_OWN_PARAMETERS) -> list:
    """The names in ``names`` that are not parameters of the node (``ignore``: those rclpy declares)."""
    return [n for n in names if n not in PARAMS_BY_NAME and n not in ignore]


def _quoted(names) -> str:
    return ', '.join(quote(str(n)) for n in names)


def unknown_parameters_error(names) -> ConfigError:
    """The error for values given at start (``-p``, a parameters file, ``bag process``) under unknown names."""
    return ConfigError(f'unknown {NODE_NAME} parameter(s) {_quoted(names)}: not declared by the node; '
                       f'declared: {", ".join(PARAMS_BY_NAME)}')


def undeclared_change_message(names) -> str:
    """The reason a run-time change naming undeclared parameters is refused (``ros2 param set``)."""
    return (f'undeclared parameter(s) {_quoted(names)}: {NODE_NAME} accepts only the parameters it declares '
            f'({NODE_NAME} --help)')


def node_parameters_from_file(path, node_name: str = NODE_NAME) -> dict:
    """The ``ros__parameters`` of ``node_name`` in a ROS parameters file, as a flat dict.

    Keys that match the node: ``node_name``, ``/node_name``, ``/ns/node_name``, ``/**/node_name``,
    ``/**`` (later entries in the file override earlier ones, as in ROS). Nested parameter
    groups are flattened with dots. Raises ConfigError when the file cannot be read.
    """
    path = Path(path)
    data = read_yaml(path, 'parameters file')
    if not isinstance(data, dict):
        raise ConfigError(f'parameters file {path} must hold a mapping of node names')
    out: dict = {}

    def flatten(prefix, node):
        for k, v in node.items():
            key = f'{prefix}.{k}' if prefix else str(k)
            if isinstance(v, dict):
                flatten(key, v)
            else:
                out[key] = v

    for key, section in data.items():
        last = str(key).rstrip('/').rsplit('/', 1)[-1]
        if last in (node_name, '**') and isinstance(section, dict):
            params = section.get('ros__parameters')
            if isinstance(params, dict):
                flatten('', params)
    return out


def _type_name(value) -> str:
    if isinstance(value, bool):
        return 'boolean'
    if isinstance(value, int):
        return 'integer'
    if isinstance(value, float):
        return 'double'
    if isinstance(value, str):
        return 'string'
    if value is None:
        return 'no value'
    return type(value).__name__


def _is_sequence(value) -> bool:
    return not isinstance(value, (str, bytes, dict)) and hasattr(value, '__len__') and hasattr(value, '__iter__')


def check_type(spec: ParamSpec, value):
    """``value`` of the ROS type of ``spec`` (as rclpy would hold it); raises ConfigError.

    ROS parameters keep the type they are written with: ``3`` is an integer and is refused for
    a double parameter (write ``3.0``), ``[0, -1, 0]`` is an integer array.
    """
    name, t = spec.name, spec.type
    if t == DOUBLE:
        if isinstance(value, float):
            return value
        hint = f' (write {value}.0: a ROS parameter keeps the type it is written with)' if (
            isinstance(value, int) and not isinstance(value, bool)) else ''
        raise ConfigError(f'{name} must be a double{hint}, got {_type_name(value)} {quote(value)}')
    if t == INTEGER:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
        raise ConfigError(f'{name} must be an integer, got {_type_name(value)} {quote(value)}')
    if t == STRING:
        if isinstance(value, str):
            return value
        raise ConfigError(f'{name} must be a string, got {_type_name(value)} {quote(value)}')
    if t == BOOL:
        if isinstance(value, bool):
            return value
        raise ConfigError(f'{name} must be true or false, got {_type_name(value)} {quote(value)}')
    if t in (DOUBLE_ARRAY, STRING_ARRAY):
        want, label = (float, 'doubles (write them with a decimal point, e.g. [0.0, -1.0, 0.0])') \
            if t == DOUBLE_ARRAY else (str, 'strings')
        if not _is_sequence(value) or (len(value) == 0 and name not in EMPTY_ARRAY_OK) or not all(
                isinstance(v, want) and not isinstance(v, bool) for v in value):
            raise ConfigError(f'{name} must be a list of {label}, got {quote(value)}')
        return list(value)
    raise ConfigError(f'{name}: unknown parameter type {t!r}')


def check_parameters(values, *, ignore=ROS_OWN_PARAMETERS) -> dict:
    """The one validation of a set of parameter values of the node (name -> value).

    Refuses, with a ConfigError naming the parameter and the value: a name the node does not
    declare (``ignore``: the parameters rclpy declares itself), a value of another ROS type,
    a value outside the range of the table, an invalid node parameter (:func:`check_value`),
    and ``model_config`` together with a ``preset`` other than the default. Model settings are
    checked again, in full, when the model is built. Returns the values without the ignored ones.
    """
    if not isinstance(values, dict):
        raise ConfigError(f'parameters must be a mapping of parameter name to value, got {quote(values)}')
    unknown = undeclared(values, ignore)
    if unknown:
        raise unknown_parameters_error(unknown)
    out = {}
    for name, value in values.items():
        if name not in PARAMS_BY_NAME:
            continue
        spec = PARAMS_BY_NAME[name]
        value = check_type(spec, value)
        if spec.setting is None:
            value = check_value(name, value)
        elif spec.range is not None and spec.type == DOUBLE:
            lo, hi = spec.range
            value = as_float(value, name, source='parameters', minimum=lo, maximum=hi, strict_min=spec.strict_min)
        elif spec.range is not None and spec.type == INTEGER and not spec.range[0] <= value <= spec.range[1]:
            raise ConfigError(f'{name} must lie in [{spec.range[0]}, {spec.range[1]}], got {quote(value)}')
        out[name] = value
    elbow = out.get('elbow_joint_name', '')
    joints = out.get('joint_names', PARAMS_BY_NAME['joint_names'].default)
    if elbow and elbow in joints:
        raise ConfigError(f'elbow_joint_name {quote(elbow)} is one of joint_names {quote(list(joints))}')
    sensor = out.get('wrench_sensor_frame', '')
    if sensor and sensor == out.get('wrench_frame_id', PARAMS_BY_NAME['wrench_frame_id'].default):
        raise ConfigError(f'wrench_sensor_frame {quote(sensor)} must differ from wrench_frame_id (the humerus '
                          f'frame, {quote(out.get("wrench_frame_id", PARAMS_BY_NAME["wrench_frame_id"].default))})')
    if out.get('model_config') and out.get('preset', 'default') != 'default':
        raise ConfigError(f'give either model_config ({quote(out["model_config"])}) or preset '
                          f'({quote(out["preset"])}), not both')
    return out


def model_overrides(values: dict) -> dict:
    """The model settings given in ``values`` (checked parameter values), in table order.

    Setting name -> value, arrays as tuples: what :func:`model_from_parameters` passes to
    ``ShoulderModel.from_config`` over the settings of the model file.
    """
    overrides = {}
    for spec in PARAMS:
        if spec.setting is not None and spec.name in values:
            v = values[spec.name]
            overrides[spec.setting] = tuple(v) if isinstance(v, list) else v
    return overrides


def model_from_parameters(values: dict):
    """The model the node builds from these parameter values (ROS-free; e.g. for offline tools).

    ``values``: parameter name -> value, for instance :func:`node_parameters_from_file`, checked
    by :func:`check_parameters`. Model parameters present override the settings of
    ``model_config`` (or of the ``preset``), all at once (:func:`model_overrides`); absent ones
    keep the file's. One ``ShoulderModel.from_config``. Raises ConfigError naming an unknown
    parameter or an invalid value.
    """
    from .model import ShoulderModel  # noqa: PLC0415

    values = check_parameters(values)
    overrides = model_overrides(values)
    path = values.get('model_config') or None
    if path is None:
        return ShoulderModel.from_config(preset=values.get('preset', 'default'), **overrides)
    return ShoulderModel.from_config(path, **overrides)


def stream_from_parameters(values: dict, model=None):
    """The :class:`StabilityStream` the node runs with these parameter values (ROS-free)."""
    from .model.stream import StabilityStream  # noqa: PLC0415

    model = model_from_parameters(values) if model is None else model
    values = check_parameters(values)
    node = {spec.name: check_value(spec.name, values.get(spec.name, spec.default))
            for spec in PARAMS if spec.setting is None and spec.default is not None and spec.name != 'model_config'}
    point = values.get('wrench_point')
    return StabilityStream(model, node['joint_names'], aux_timeout_s=node['load_timeout_s'],
                           wrench_frame=node['wrench_frame_id'],
                           wrench_point=None if point is None else check_value('wrench_point', point),
                           **sensor_parameters(node))


def sensor_parameters(values: dict) -> dict:
    """The elbow-joint and force-sensor keyword arguments of :class:`StabilityStream` (checked node values)."""
    return {'elbow_joint_name': values['elbow_joint_name'] or None,
            'wrench_sensor_frame': values['wrench_sensor_frame'],
            'wrench_sensor_translation': values['wrench_sensor_translation'],
            'wrench_sensor_rotation': values['wrench_sensor_rotation']}


class MarkerSchedule:
    """Which samples get a marker array: at most one per marker period, on a grid of sample stamps.

    The node and ``bag process`` both use it, so a live run and the processing of its bag mark
    the same samples. ``rate_hz`` 0: no markers. The first sample (or the first after
    :meth:`reset`) is marked; then the first sample at or after each next point of the grid
    (the previous marker's grid point plus the period), so the markers keep the rate on average
    whatever the sample rate. A marked sample a whole period or more past the grid point it was
    due at (after a gap) restarts the grid at its stamp, and so does a sample stamped before the
    last marker's grid point (the stamps went back: a new timeline of the stream). Call
    :meth:`due` before building a marker and :meth:`taken` once it is published.
    """

    def __init__(self, rate_hz: float):
        self._slot = None  # grid point of the last marker [ns]
        self.period_ns = None
        self.set_rate(rate_hz)

    def set_rate(self, rate_hz: float) -> None:
        """A new rate (the grid goes on from the last marker with the new period)."""
        rate_hz = float(rate_hz)
        self.period_ns = int(round(1e9 / rate_hz)) if rate_hz > 0 else None

    def reset(self) -> None:
        self._slot = None

    def due(self, stamp_ns: int) -> bool:
        """Whether the sample stamped ``stamp_ns`` gets a marker."""
        if self.period_ns is None:
            return False
        return self._slot is None or stamp_ns >= self._slot + self.period_ns or stamp_ns < self._slot

    def taken(self, stamp_ns: int) -> None:
        """The marker of the sample stamped ``stamp_ns`` was published."""
        p = self.period_ns
        slot = stamp_ns if self._slot is None or stamp_ns < self._slot else self._slot + p
        self._slot = stamp_ns if slot + p <= stamp_ns else slot


def diagnostics_status(stream, header_ns: int, *, name: str, now_ns: int, last_input_ns, stale_timeout_ns: int,
                       published: int, markers_published: int, stability_on: bool = True, output_errors=None,
                       queue_depth=None, aux_received=None, source=None, output_topics=None, stats=None) -> dict:
    """The ``/diagnostics`` DiagnosticArray of ``stream`` as plain fields, as the node and ``bag process`` report it.

    ``header_ns``: the header stamp. ``now_ns`` and ``last_input_ns`` (None: no sample yet) are
    on the clock the input arrives on (the node's steady clock, a bag's log time): the input
    age, STALE (no sample for longer than ``stale_timeout_ns``) and the input rate. ``published``,
    ``markers_published``: samples and marker arrays published. The optional values are added
    when given: ``output_errors``, ``queue_depth`` and ``aux_received`` (topic -> messages
    received, hand_load and interaction_wrench) by the node, ``source`` by ``bag process``, and
    ``output_topics`` (the per-sample topics published, relative names; ``none`` when empty) by both.
    ``stats``: counters to report instead of the stream's own (``bag process`` reports a tick
    whose chunk was solved in another process with the counts of that moment).
    """
    from . import outputs  # noqa: PLC0415

    st = stream.stats if stats is None else stats
    age_ns = None if last_input_ns is None else max(now_ns - last_input_ns, 0)
    extra = {'published_samples': published}
    if output_topics is not None:
        extra['output_topics'] = ', '.join(output_topics) or 'none'
    if output_errors is not None:
        extra['output_errors'] = output_errors
    extra['markers_published'] = markers_published
    if queue_depth is not None:
        extra['queue_depth'] = queue_depth
    extra['last_input_age_s'] = 'never' if age_ns is None else f'{age_ns * 1e-9:.3f}'
    if aux_received is not None:
        extra['hand_load_received'] = aux_received['hand_load']
        extra['interaction_wrench_received'] = aux_received['interaction_wrench']
    extra['hand_load_default_kg'] = f'{stream.default_hand_load_kg:g}'
    extra['pauses'] = st.pauses
    extra['expected_samples'] = st.expected
    if source is not None:
        extra['source'] = source
    return outputs.diagnostic_array(st, header_ns, name=name, stale=age_ns is None or age_ns > stale_timeout_ns,
                                    input_rate_hz=st.input_rate(now_ns * 1e-9), state=stream.state,
                                    stability_on=stability_on, extra=extra)
