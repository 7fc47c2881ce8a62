"""``stability_node``: live glenohumeral stability estimates from a JointState stream.

Every ``joint_states`` sample goes through one :class:`shoulder_ros.model.stream.StabilityStream`
(the engine the bag tools use too), and each processed sample is published on the topics of
:mod:`shoulder_ros.outputs`, stamped with the input's stamp, in the ``glenoid`` frame::

    ros2 run shoulder_ros stability_node --ros-args --params-file config/stability_node.yaml

Inputs: ``joint_states`` (sensor_msgs/JointState, best effort, deep KEEP_LAST queue),
``hand_load`` (std_msgs/Float64, kg), ``interaction_wrench`` (geometry_msgs/WrenchStamped in the
humerus frame, or in a force sensor's frame with ``wrench_sensor_frame``; an optional elbow
joint in ``joint_states`` with ``elbow_joint_name``). Outputs (the per-sample ones chosen by the
parameter ``output_topics``, all by default; the others are neither built nor published):
``glenohumeral/contact_force``, ``glenohumeral/rotator_cuff_force``,
``glenohumeral/deltoid_force``, ``muscle_forces``, ``anterior_instability``, ``stability``
(shoulder_msgs/StabilityEstimate), ``glenohumeral/markers`` (rate limited) and ``/diagnostics``.
Service ``~/reset`` (std_srvs/Trigger). Parameters: :mod:`shoulder_ros.node.params`;
everything is described in ``docs/node.md``.

When the shoulder_msgs package cannot be imported (or its type support cannot be loaded) the
node warns once and publishes every standard topic; ``stability`` is then off.
"""

from __future__ import annotations

import sys
import time

import numpy as np
import rclpy
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.exceptions import ParameterException, ParameterNotDeclaredException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from ..model import ShoulderModel
from ..model.stream import Rejection, StabilityStream
from ..model.config import PRESETS
from ..model.validation import ConfigError, quote
from .. import outputs
from ..codec import LearnedWriter
from .messages import cdr_serializer, message_class, to_message
from .startup import run_node
from .params import (DOUBLE, DOUBLE_ARRAY, INTEGER, LOCK_PARAM, NODE_NAME, PARAMS, PARAMS_BY_NAME, STRING_ARRAY,
                     MarkerSchedule, ParamSpec, check_parameters, check_value, diagnostics_status, is_read_only,
                     model_from_parameters, model_overrides, stream_from_parameters, undeclared,
                     undeclared_change_message)

__all__ = ['StabilityNode', 'main', 'INPUT_QOS', 'OUTPUT_QOS']

#: QoS of the per-sample outputs, markers and diagnostics
OUTPUT_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)
#: QoS of the optional inputs (best effort: both reliable and best-effort publishers match)
INPUT_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.BEST_EFFORT,
                       durability=DurabilityPolicy.VOLATILE)

JOINT_STATES_TOPIC = 'joint_states'
#: joint_states samples processed per callback at most (the queued ones taken in one go)
DRAIN_BATCH = 50
HAND_LOAD_TOPIC = 'hand_load'
WRENCH_TOPIC = 'interaction_wrench'
RESET_SERVICE = '~/reset'


def joint_states_qos(depth: int) -> QoSProfile:
    """Best effort (matches reliable and best-effort publishers), KEEP_LAST ``depth``, volatile."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.VOLATILE)


def _queued_ns(info) -> int | None:
    """How long a sample waited in the subscription queue [ns], from its message info.

    ``received_timestamp`` is the system time at which the middleware received the sample (0 or
    absent when the middleware does not say); None when unknown.
    """
    try:
        received = int(info['received_timestamp'])
    except (TypeError, KeyError, ValueError):
        return None
    return max(time.time_ns() - received, 0) if received > 0 else None


def _descriptor(spec: ParamSpec, locked: bool = False) -> ParameterDescriptor:
    """The descriptor of ``spec``; ``locked``: made read-only by lock_stability_settings."""
    d = ParameterDescriptor(description=spec.description + (f' [{spec.unit}]' if spec.unit else '')
                            + (f' Locked read-only by {LOCK_PARAM}.' if locked else ''),
                            read_only=spec.read_only or locked)
    if spec.range is not None and spec.type == DOUBLE:
        d.floating_point_range = [FloatingPointRange(from_value=float(spec.range[0]),
                                                     to_value=float(spec.range[1]), step=0.0)]
        if spec.strict_min:
            d.additional_constraints = f'> {spec.range[0]:g}'
    elif spec.range is not None and spec.type == INTEGER:
        d.integer_range = [IntegerRange(from_value=int(spec.range[0]), to_value=int(spec.range[1]), step=0)]
    elif spec.type == DOUBLE_ARRAY:
        d.additional_constraints = 'three finite numbers (write them as floats, e.g. [0.0, -1.0, 0.0])'
    elif spec.name == 'side':
        d.additional_constraints = 'right or left'
    elif spec.name == 'load_sharing_mode':
        d.additional_constraints = 'paper, constrained or penalty'
    elif spec.name == 'sex':
        d.additional_constraints = 'male or female'
    elif spec.name == 'joint_names':
        d.additional_constraints = 'three distinct non-empty names'
    elif spec.name == 'output_topics':
        d.additional_constraints = 'distinct names among ' + ', '.join(outputs.TOPICS) + ' (may be empty)'
    elif spec.name == 'preset':
        d.additional_constraints = ', '.join(PRESETS)
    return d


class UndeclaredParameters(ParameterNotDeclaredException):
    """A parameter change names parameters the node does not declare (the message names them)."""

    def __init__(self, names):
        self.names = list(names)
        Exception.__init__(self, undeclared_change_message(self.names))


def _plain(value):
    """A settings value as a ROS parameter value (tuples to lists of floats, numpy to Python)."""
    if isinstance(value, (tuple, list)):
        return [float(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


class StabilityNode(Node):
    """The stability estimator node (see the module docstring and docs/node.md)."""

    def __init__(self, node_name: str = NODE_NAME, **kwargs):
        super().__init__(node_name, **kwargs)
        self._declared: dict[str, object] = {}
        #: parameters rclpy declared itself (use_sim_time, ...): left to rclpy
        self._ros_own = frozenset(self.list_parameters([], 0).names)
        # an undeclared name (the empty one included) is refused before rclpy looks at it
        self.add_pre_set_parameters_callback(self._refuse_undeclared)
        self._build_model()
        self._frame_id = self._declared['frame_id']
        self._mode = self._model.settings.load_sharing_mode
        self._runtime_settings = self._model.settings  # plus the run-time changes
        #: which samples get markers: a grid on the sample stamps, as in bag process
        self._markers = MarkerSchedule(self._declared['marker_rate_hz'])
        self._stale_timeout_ns = int(round(self._declared['stale_timeout_s'] * 1e9))
        self._published = 0
        self._markers_published = 0
        self._aux_received = {'hand_load': 0, 'interaction_wrench': 0}
        self._output_errors = 0
        self._last_input_ns = None
        self._warned = set()
        self._lapsed = {'hand_load': False, 'interaction_wrench': False}

        # -- outputs: the chosen per-sample topics only (output_topics), in the order of outputs.TOPICS
        self._pubs = {}
        self.stability_error = None
        chosen = set(self._declared['output_topics'])
        for topic, type_name in outputs.TOPICS.items():
            if topic not in chosen:
                continue
            try:
                self._pubs[topic] = self._output_publisher(message_class(type_name), topic)
            except Exception as err:  # noqa: BLE001 - only shoulder_msgs may be missing
                if not type_name.startswith('shoulder_msgs/'):
                    raise
                self.stability_error = f'{type(err).__name__}: {err}'
        if self.stability_error is not None:
            self.get_logger().warning(
                f'shoulder_msgs is not available ({self.stability_error}): the {outputs.STABILITY_TOPIC!r} '
                f'topic is off, and {outputs.NAMED_MUSCLE_TOPIC!r}; every standard topic is published. Build the '
                'interface package (make msgs, or colcon build) to enable them.')
        # per-sample messages go out as CDR bytes (the bag tools' writer, checked once against the
        # type support); a type whose check fails keeps the rclpy message path
        self._encoders = {type_name: self._encoder(type_name)
                          for type_name in {*(outputs.TOPICS[t] for t in self._pubs), outputs.MARKERS_TYPE}}
        self._markers_pub = self._output_publisher(message_class(outputs.MARKERS_TYPE), outputs.MARKERS_TOPIC)
        self._diag_pub = self._output_publisher(message_class(outputs.DIAGNOSTICS_TYPE), outputs.DIAGNOSTICS_TOPIC)

        # -- inputs -------------------------------------------------------------------------
        from geometry_msgs.msg import WrenchStamped
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64
        from std_srvs.srv import Trigger

        self._joint_sub = self.create_subscription(JointState, JOINT_STATES_TOPIC, self._on_joint_state,
                                                   joint_states_qos(self._declared['queue_depth']))
        self._drain = True
        self._hand_sub = self.create_subscription(Float64, HAND_LOAD_TOPIC, self._on_hand_load, INPUT_QOS)
        self._wrench_sub = self.create_subscription(WrenchStamped, WRENCH_TOPIC, self._on_wrench, INPUT_QOS)
        self._reset_srv = self.create_service(Trigger, RESET_SERVICE, self._on_reset)
        # wall-clock (steady) timer: diagnostics, and STALE, go on when a simulated clock stops
        self._diag_timer = self.create_timer(self._declared['diagnostics_period_s'], self._publish_diagnostics,
                                             clock=Clock(clock_type=ClockType.STEADY_TIME))

        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        s = self._model.settings
        if s.stability_measure == 'capacity':
            warning = (f'anterior capacity used above {s.capacity_threshold:g} (hysteresis '
                       f'{s.capacity_hysteresis:g})')
        else:
            warning = (f'anterior margin below {s.threshold_deg:g} deg (hysteresis {s.hysteresis_deg:g} deg'
                       f'{", locked" if self._declared[LOCK_PARAM] else ""})')
        self.get_logger().info(
            f'ready: joint_states {list(self._stream.joint_names)} (queue {self._declared["queue_depth"]}), '
            f'{s.side} shoulder, {s.body_mass_kg:g} kg, {len(self._model.muscle_names)} muscle lines '
            f'({s.muscle_set}), {s.rhythm_model} rhythm, {s.load_sharing_mode} load sharing, gravity '
            f'{list(s.gravity_direction)}, rate cut-off {s.cutoff_hz:g} Hz, unstable when {warning}, '
            f'stability topic {"on" if self.stability_error is None else "off"}, per-sample topics: '
            f'{", ".join(self._pubs) or "none"}')

    # -- parameters -------------------------------------------------------------------------
    def _declare(self, spec: ParamSpec, default):
        if spec.name == 'output_topics' and self._empty_output_topics:
            return self._declare_empty_string_array(spec)
        try:
            locked = is_read_only(spec.name, self._declared.get(LOCK_PARAM, False)) and not spec.read_only
            value = self.declare_parameter(spec.name, default, _descriptor(spec, locked)).value
        except ParameterException as err:
            raise ConfigError(f'parameter {spec.name}: {err}') from err
        if spec.type in (DOUBLE_ARRAY, STRING_ARRAY):
            value = list(value)
        self._declared[spec.name] = value
        return value

    def _declare_empty_string_array(self, spec: ParamSpec) -> list:
        """Declare ``spec`` (a string array) with the empty value it was given.

        ``declare_parameter`` types a value from its contents, and an empty list is a byte array
        to rclpy (a ``-p NAME:=[]`` has no type at all): it cannot declare an empty string array.
        The node's own declaration sets the parameter with its type given, so ``ros2 param get``
        shows an empty string array and ``ros2 param describe`` the declared type.
        """
        from rcl_interfaces.msg import ParameterType  # noqa: PLC0415
        from rclpy.parameter import Parameter  # noqa: PLC0415

        descriptor = _descriptor(spec)
        descriptor.type = ParameterType.PARAMETER_STRING_ARRAY
        result, = self._declare_parameter_common([Parameter(spec.name, Parameter.Type.STRING_ARRAY, [])],
                                                 {spec.name: descriptor})
        if not result.successful:
            raise ConfigError(f'parameter {spec.name}: {result.reason}')
        self._declared[spec.name] = []
        return []

    def _build_model(self):
        """Declare every parameter and build the model and the stream from them.

        The values given at start are checked first (:func:`check_parameters`, as ``bag
        process`` checks its own), then the model is built once from the model file and the
        model parameters given (:func:`model_from_parameters`). Node parameters are declared
        first (validated here), then ``model_config`` and ``preset``, then the model settings
        in table order, each with the effective value of that model as default (so ``ros2 param
        get`` shows what is used), then ``wrench_point`` (default: the hand).
        """
        # the values given at start (-p, --params-file): the validation bag process applies too
        start_values = {name: p.value for name, p in getattr(self, '_parameter_overrides', {}).items()}
        if 'output_topics' in start_values and start_values['output_topics'] in (None, []):
            start_values['output_topics'] = []  # rcl reads [] as a value of no type, rclpy as a byte array
        given = check_parameters(start_values, ignore=self._ros_own)
        self._empty_output_topics = given.get('output_topics') == []
        for spec in PARAMS:
            if spec.setting is None and spec.default is not None and spec.name not in ('model_config', 'preset'):
                self._declared[spec.name] = check_value(spec.name, self._declare(spec, spec.default))
        path = self._declare(PARAMS_BY_NAME['model_config'], '') or None
        preset = check_value('preset', self._declare(PARAMS_BY_NAME['preset'], 'default'))
        if path is not None and preset != 'default':
            raise ConfigError(f'give either model_config ({quote(path)}) or preset ({quote(preset)}), not both')
        model = model_from_parameters(given)
        for spec in PARAMS:
            if spec.setting is not None:
                self._declare(spec, _plain(getattr(model.settings, spec.setting)))
        self._model = model
        wrench_point = check_value('wrench_point', self._declare(
            PARAMS_BY_NAME['wrench_point'], [float(x) for x in model.default_external_point]))
        self._stream = stream_from_parameters({**given, 'wrench_point': wrench_point}, model)
        # the compiled stages loaded now, not at the first sample (ShoulderModel.warm_up)
        seconds = model.warm_up()
        if seconds > 5.0:
            self.get_logger().info(f'compiled stages compiled in {seconds:.1f} s (the first start after an install '
                                   'or a change of the code; later starts load them in under a second)')
        else:
            self.get_logger().debug(f'compiled stages loaded in {seconds:.2f} s')
        overrides = model_overrides(given)
        if overrides:
            self.get_logger().info('model settings from parameters: '
                                   + ', '.join(f'{k}={quote(v)}' for k, v in overrides.items()))

    @property
    def model(self) -> ShoulderModel:
        return self._model

    @property
    def settings(self):
        """The model settings in force, with the run-time parameter changes."""
        return self._runtime_settings

    @property
    def stream(self) -> StabilityStream:
        return self._stream

    def _undeclared(self, names) -> list:
        return undeclared(names, self._ros_own)

    def _refuse_undeclared(self, params):
        """Pre-set callback: a change naming an undeclared parameter is refused, naming it.

        rclpy's own check lets the empty name through (and names none of the others); raising
        here reaches ``ros2 param set`` as the reason, and a direct ``set_parameters`` call as
        ParameterNotDeclaredException.
        """
        unknown = self._undeclared(p.name for p in params)
        if unknown:
            raise UndeclaredParameters(unknown)
        return params

    def _validate_parameters(self, params) -> SetParametersResult:
        """Refuse a change with a reason unless every parameter in it is valid (nothing changes)."""
        settings = {}
        unknown = self._undeclared(p.name for p in params)
        if unknown:
            return SetParametersResult(successful=False, reason=str(UndeclaredParameters(unknown)))
        try:
            for p in params:
                spec = PARAMS_BY_NAME.get(p.name)
                if spec is None:
                    continue  # use_sim_time and other parameters rclpy declares
                if is_read_only(p.name, self._declared[LOCK_PARAM]):
                    return SetParametersResult(successful=False, reason=f'{p.name} is read-only')
                if spec.setting is not None:
                    settings[spec.setting] = p.value
                else:
                    check_value(p.name, p.value)
            if settings:
                self._runtime_settings.with_overrides(source='parameter', **settings)
        except (ConfigError, ValueError, TypeError) as err:
            return SetParametersResult(successful=False, reason=str(err))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, params) -> None:
        settings = {}
        for p in params:
            spec = PARAMS_BY_NAME.get(p.name)
            if spec is None:
                continue
            value = list(p.value) if spec.type in (DOUBLE_ARRAY, STRING_ARRAY) else p.value
            self._declared[p.name] = value
            if spec.setting is not None:
                settings[spec.setting] = value
            elif p.name == 'load_timeout_s':
                self._stream.set_aux_timeout(value)
            elif p.name == 'wrench_point':
                self._stream.set_wrench_point(check_value('wrench_point', value))
            elif p.name == 'marker_rate_hz':
                self._markers.set_rate(value)
            elif p.name == 'stale_timeout_s':
                self._stale_timeout_ns = int(round(value * 1e9))
        if settings:
            # Only threshold_deg, hysteresis_deg and hand_load_kg change at run time: the stream
            # holds the hysteresis monitor and the default hand load. The model itself is immutable.
            new = self._runtime_settings.with_overrides(source='parameter', **settings)
            self._stream.set_threshold(new.threshold, new.hysteresis)
            self._stream.set_default_hand_load(new.hand_load_kg)
            self._runtime_settings = new
        self.get_logger().info('parameters changed: ' + ', '.join(f'{p.name}={quote(p.value)}' for p in params))

    # -- inputs -----------------------------------------------------------------------------
    def _now_ns(self) -> int:
        """ROS time (simulated with use_sim_time): stamps of unstamped inputs, diagnostics header."""
        return self.get_clock().now().nanoseconds

    def _warn_once(self, key: str, text: str):
        if key not in self._warned:
            self._warned.add(key)
            self.get_logger().warning(text)

    def _on_joint_state(self, msg, info=None) -> None:
        """Process a sample, then the samples already queued behind it (at most DRAIN_BATCH).

        Taking the queued samples here, instead of one per executor cycle, saves the executor's
        wait-set overhead per sample (a few hundred microseconds in rclpy), which doubles the
        sustainable input rate. The batch is bounded so that the other callbacks (hand_load,
        interaction_wrench, ~/reset, parameters, diagnostics) wait at most DRAIN_BATCH samples.
        Hand loads and interaction wrenches already received are applied before each sample:
        when the node has fallen behind (a stall of the machine, a burst), a wrench published
        before a sample would otherwise wait behind it in the executor, and the sample would be
        computed without it (unlike ``bag process``, which reads both in log-time order).
        """
        if self._drain:
            try:
                self._take_pending_loads()
            except (AttributeError, TypeError) as err:  # an rclpy without this take interface
                self._no_drain(err)
        self._process_sample(msg, info)
        if self._drain:
            sub = self._joint_sub
            try:
                for _ in range(DRAIN_BATCH - 1):
                    with sub.handle:
                        taken = sub.handle.take_message(sub.msg_type, sub.raw)
                    if taken is None:
                        break
                    self._take_pending_loads()
                    self._process_sample(*taken[:2])
            except (AttributeError, TypeError) as err:  # an rclpy without this take interface
                self._no_drain(err)

    def _take_pending_loads(self) -> None:
        """Apply the hand_load and interaction_wrench messages waiting in their queues (bounded)."""
        for sub, callback in ((self._hand_sub, self._on_hand_load), (self._wrench_sub, self._on_wrench)):
            for _ in range(DRAIN_BATCH):
                with sub.handle:
                    taken = sub.handle.take_message(sub.msg_type, sub.raw)
                if taken is None:
                    break
                callback(taken[0])

    def _no_drain(self, err) -> None:
        self._drain = False
        self.get_logger().info(f'queued samples are taken one per executor cycle ({err})')

    def _process_sample(self, msg, info=None) -> None:
        now = self._now_ns()
        queued_ns = _queued_ns(info)
        mono = time.monotonic_ns()  # staleness and input rate: wall clock
        self._last_input_ns = mono
        stamp_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        st = self._stream.stats
        lapsed_before = (st.hand_load_lapsed, st.wrench_lapsed)
        out = self._stream.process(stamp_ns, msg.name, msg.position, msg.velocity, receive_ns=now,
                                   monotonic_s=mono * 1e-9, queued_ns=queued_ns)
        if isinstance(out, Rejection):
            self.get_logger().warning(f'joint_states sample rejected ({out.reason}): {out.detail}',
                                      throttle_duration_sec=1.0)
            return
        if out.stamp_from_receive_time:
            self._warn_once('zero_stamp', 'joint_states samples with a zero header.stamp: stamped with the '
                                          'receive time instead (counted in the diagnostics)')
        self._note_lapse('hand_load', st.hand_load_lapsed > lapsed_before[0])
        self._note_lapse('interaction_wrench', st.wrench_lapsed > lapsed_before[1])
        pubs, encoders = self._pubs, self._encoders
        try:  # every message of the sample is built before the first is published: all or none
            messages = [(pubs[topic], encoders[type_name](fields))
                        for topic, type_name, fields in outputs.sample_messages(out, self._frame_id, self._mode,
                                                                                self._model, pubs)]
        except Exception as err:  # noqa: BLE001 - a conversion bug must not stop the node
            self._output_errors += 1
            self.get_logger().error(f'cannot build the output messages ({type(err).__name__}: {err}); '
                                    'sample not published (counted in output_errors)', throttle_duration_sec=1.0)
            return
        for pub, message in messages:
            pub.publish(message)
        self._published += 1
        # markers (rate limited on the sample stamps) after the per-sample topics, so that they never delay them
        if self._markers.due(out.stamp_ns):
            try:
                marker = encoders[outputs.MARKERS_TYPE](
                    outputs.marker_array(out, self._model.anatomy, self._frame_id))
            except Exception as err:  # noqa: BLE001 - as above
                self._output_errors += 1
                self.get_logger().error(f'cannot build the markers ({type(err).__name__}: {err}); not published '
                                        '(counted in output_errors)', throttle_duration_sec=1.0)
                return
            self._markers.taken(out.stamp_ns)
            self._markers_pub.publish(marker)
            self._markers_published += 1

    def _output_publisher(self, msg_type, topic: str):
        """A publisher of OUTPUT_QOS without QoS event handlers.

        rclpy adds two event handlers (incompatible QoS, incompatible type) to every publisher by
        default, and the executor re-adds each to its wait set on every cycle, i.e. for every
        sample: for the eight output publishers that measured about a third of the executor's
        cost per cycle. A subscriber with an incompatible QoS or type still reports it on its
        own side.
        """
        return self.create_publisher(msg_type, topic, OUTPUT_QOS,
                                     event_callbacks=PublisherEventCallbacks(use_default_callbacks=False))

    @staticmethod
    def _encoder(type_name: str):
        """``fields -> message`` for a publisher: CDR bytes when checked, else an rclpy message.

        The bytes come from a writer that learns the layout of the first message
        (:class:`shoulder_ros.codec.LearnedWriter`: the same bytes, about twice as fast for the
        large messages); for the markers, what changes is :data:`outputs.MARKER_SAMPLE_FIELDS`,
        as in ``bag process``."""
        if cdr_serializer(type_name) is None:
            return lambda fields, _type=type_name: to_message(_type, fields)
        return LearnedWriter(type_name, variable=outputs.MARKER_SAMPLE_FIELDS
                             if type_name == outputs.MARKERS_TYPE else None)

    def _note_lapse(self, topic: str, lapsed: bool):
        if lapsed and not self._lapsed[topic]:
            self.get_logger().warning(
                f'{topic} is older than load_timeout_s ({self._declared["load_timeout_s"]:g} s) at the sample '
                'stamps: using zero until a new value arrives (counted in the diagnostics)')
        self._lapsed[topic] = lapsed

    def _on_hand_load(self, msg) -> None:
        self._aux_received['hand_load'] += 1
        rej = self._stream.add_hand_load(self._now_ns(), msg.data)
        if rej is not None:
            self.get_logger().warning(f'hand_load rejected ({rej.reason}): {rej.detail}', throttle_duration_sec=1.0)

    def _on_wrench(self, msg) -> None:
        self._aux_received['interaction_wrench'] += 1
        stamp_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        if stamp_ns == 0:
            stamp_ns = self._now_ns()
        f, m = msg.wrench.force, msg.wrench.torque
        rej = self._stream.add_wrench(stamp_ns, msg.header.frame_id, (f.x, f.y, f.z), (m.x, m.y, m.z))
        if rej is not None:
            self.get_logger().warning(f'interaction_wrench rejected ({rej.reason}): {rej.detail}',
                                      throttle_duration_sec=1.0)

    def _on_reset(self, request, response):
        self._stream.reset()
        self._published = 0
        self._markers_published = 0
        self._aux_received = {k: 0 for k in self._aux_received}
        self._output_errors = 0
        self._markers.reset()
        self._lapsed = {k: False for k in self._lapsed}
        response.success = True
        response.message = ('cleared the rate estimator, the instability hysteresis, the hand load and '
                            'interaction wrench history and every counter')
        self.get_logger().info('reset: ' + response.message)
        return response

    # -- diagnostics ------------------------------------------------------------------------
    def diagnostics_fields(self) -> dict:
        """The DiagnosticArray of this moment as plain fields (see runtime.diagnostics_status)."""
        return diagnostics_status(
            self._stream, self._now_ns(), name=f'{self.get_fully_qualified_name()}: glenohumeral stability',
            now_ns=time.monotonic_ns(), last_input_ns=self._last_input_ns, stale_timeout_ns=self._stale_timeout_ns,
            published=self._published, markers_published=self._markers_published,
            stability_on=self.stability_error is None, output_errors=self._output_errors,
            queue_depth=self._declared['queue_depth'], aux_received=self._aux_received,
            output_topics=list(self._pubs))

    def _publish_diagnostics(self) -> None:
        self._diag_pub.publish(to_message(outputs.DIAGNOSTICS_TYPE, self.diagnostics_fields()))


def usage() -> str:
    """``stability_node --help``: how to run it and every parameter (from the parameter table)."""
    lines = ["usage: stability_node [--ros-args [-p NAME:=VALUE]... [--params-file FILE] [-r FROM:=TO]...]", "",
             "Glenohumeral stability estimator: joint_states (sensor_msgs/JointState, humerothoracic YXY angles in",
             "rad) in; contact-force wrenches, muscle forces, anterior_instability, stability, markers and",
             "/diagnostics out. Topics, QoS and diagnostics: docs/node.md. Parameters (model file values where",
             "the default says so; ro: read-only at run time):", ""]
    for spec in PARAMS:
        default = "model file" if spec.default is None else repr(spec.default)
        rng = f" {list(spec.range)}" if spec.range else ""
        unit = f" [{spec.unit}]" if spec.unit else ""
        lines.append(f"  {spec.name} ({spec.type}{rng}{unit}, default {default}{', ro' if spec.read_only else ''})")
        lines.append(f"      {spec.description}")
    return "\n".join(lines)


def main(args=None) -> int:
    """Console script ``stability_node`` (Jazzy idiom; Ctrl-C and SIGTERM end it cleanly)."""
    return run_node(args, NODE_NAME, usage, StabilityNode, rclpy.spin)


if __name__ == '__main__':
    sys.exit(main())
