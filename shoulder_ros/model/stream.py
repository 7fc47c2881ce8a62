"""A stream of joint-angle samples through the model: the engine of the live node and the bag tools.

Both the ROS node and ``shoulder-stability bag process`` feed every JointState sample to one
:class:`StabilityStream`; it validates the sample, chooses its time stamp, estimates rates
(on rotations, causally), looks up the optional hand load and interaction wrench valid at that
stamp, solves the model, applies the anterior-instability hysteresis and keeps the counters
that the diagnostics report. Live and offline results are therefore identical by construction.

The model is immutable (anatomy and settings); everything that changes from sample to sample
is the stream's own: its rate estimator and instability monitor (built from the model's
settings), its load-sharing warm start (a :class:`~.core.SolverState`), the auxiliary inputs,
the stamps and the counters. :meth:`StabilityStream.snapshot` copies that state and
:meth:`StabilityStream.restore` puts it back (the chunked stream of ``bag process --batch``
replays a chunk that way).

Every sample offered is either processed or rejected with a reason (:data:`REJECT_REASONS`);
both are counted: ``received = processed + rejected``. Samples that never arrived are counted
from the steps between the stamps of every received sample (rejected ones included, so a
rejected sample is never also counted lost): ``expected = received + lost``. A step longer than
the session gap (``session_gap_s``) is a pause between two sessions, counted in ``pauses``,
not loss. Nothing here imports ROS: messages arrive as plain fields.
"""

from __future__ import annotations

import bisect
import collections
import copy
import math
import time
from dataclasses import dataclass, field

import numpy as np

from .core import ELBOW_FLEXION_RANGE_DEG, INPUT_LIMITS, Result, ShoulderModel
from .differentiation import RotationDifferentiator
from .loadsharing import SolveStatus
from .rotations import angular_velocity_from_yxy, matrix_from_quaternion, yxy_matrix_rows
from .stability import StabilityMonitor, StabilityState, monitor_limits, monitored
from .validation import quote
from .vec3 import mv

__all__ = ["StabilityStream", "StreamOutput", "Rejection", "StreamStats", "StreamSnapshot", "DEFAULT_JOINT_NAMES",
           "REJECT_REASONS", "AUX_REJECT_REASONS", "sensor_transform", "QUATERNION_NORM_TOLERANCE",
           "MAX_SENSOR_OFFSET_M"]

#: Estimated angular velocity [rad/s] and acceleration [rad/s^2] beyond which a sample is a glitch
#: (the fastest human arm motions, pitching, reach about 120 rad/s).
MAX_OMEGA = 150.0
MAX_ALPHA = 1e5
#: This many consecutive samples stamped before the last processed one, each later than the one
#: before, start a new timeline (a replay that loops, a clock set back, or the samples after one
#: corrupt future stamp): the last of them is processed and the rate estimator restarts. Fewer
#: are rejected as out of order.
RESYNC_SAMPLES = 10

#: Joint names of the humerothoracic angles (ISB YXY: plane of elevation, elevation, axial rotation).
DEFAULT_JOINT_NAMES = ("humerothoracic_plane_of_elevation", "humerothoracic_elevation",
                       "humerothoracic_axial_rotation")

#: a force-sensor rotation (unit quaternion x y z w) whose norm differs from 1 by more than this
#: is refused; within it, the quaternion is normalised
QUATERNION_NORM_TOLERANCE = 1e-3
#: a force-sensor origin farther than this from the joint centre is refused [m]
MAX_SENSOR_OFFSET_M = 2.0


def sensor_transform(translation, rotation_xyzw, *, field: str = "wrench_sensor"):
    """The fixed transform of a force sensor's frame to the humerus frame: ``(R, p)``.

    ``translation``: the sensor origin in the humerus frame [m], three finite numbers within
    :data:`MAX_SENSOR_OFFSET_M` of the joint centre. ``rotation_xyzw``: the sensor frame's
    orientation in the humerus frame as a unit quaternion (x, y, z, w), the convention of
    ``geometry_msgs/Quaternion`` and of a tf2 transform with parent ``humerus`` and child the
    sensor; finite, norm 1 within :data:`QUATERNION_NORM_TOLERANCE` (then normalised). ``R`` maps
    sensor-frame components to humerus-frame components: ``v_h = R v_s``. Raises ValueError
    naming ``field``_translation or ``field``_rotation and the value.
    """
    try:
        p = np.array([float(x) for x in translation], dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{field}_translation must be three numbers [m], got {quote(translation)}") from None
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise ValueError(f"{field}_translation must be three finite numbers [m], got {quote(translation)}")
    if float(np.sqrt(p @ p)) > MAX_SENSOR_OFFSET_M:
        raise ValueError(f"{field}_translation must lie within {MAX_SENSOR_OFFSET_M:g} m of the joint centre, "
                         f"got {quote(p.tolist())}")
    try:
        q = np.array([float(x) for x in rotation_xyzw], dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{field}_rotation must be a unit quaternion x y z w, got {quote(rotation_xyzw)}") from None
    if q.shape != (4,) or not np.all(np.isfinite(q)):
        raise ValueError(f"{field}_rotation must be four finite numbers (a unit quaternion x y z w), "
                         f"got {quote(rotation_xyzw)}")
    n = float(np.sqrt(q @ q))
    if abs(n - 1.0) > QUATERNION_NORM_TOLERANCE:
        raise ValueError(f"{field}_rotation must be a unit quaternion x y z w (norm 1 within "
                         f"{QUATERNION_NORM_TOLERANCE:g}), got {quote(q.tolist())} of norm {n:.6g}")
    return matrix_from_quaternion(*(q / n).tolist()), p


REJECT_REASONS = (
    "empty",  # no names or no positions
    "length_mismatch",  # len(name) != len(position), or a velocity array of another length
    "duplicate_joint",  # a joint name appears twice
    "missing_joint",  # one of the three angle joints is absent
    "non_finite",  # NaN or inf in a used position or velocity
    "duplicate_stamp",  # same stamp as the previous processed sample
    "out_of_order",  # stamp before the previous processed sample
    "rate_out_of_range",  # estimated rates beyond any human motion (a glitch): the estimator restarts
    "elbow_out_of_range",  # the elbow joint's angle outside ELBOW_FLEXION_RANGE_DEG (only with an elbow joint)
    "solver_error",  # the model raised (should not happen; counted, never crashes the stream)
    "non_finite_output",  # a result value was not finite (should not happen; never published)
)
AUX_REJECT_REASONS = (
    "hand_load_non_finite",
    "hand_load_negative",
    "hand_load_out_of_range",  # beyond the model's input range (INPUT_LIMITS: 10 t)
    "wrench_non_finite",
    "wrench_out_of_range",  # force or torque beyond the model's input range (1e7 N, 1e6 N m)
    "wrench_wrong_frame",
)


@dataclass
class Rejection:
    reason: str
    detail: str


@dataclass
class PreparedSample:
    """A sample ready for the model: its stamp, rotation and rates, and the loads at its stamp."""
    stamp_ns: int
    from_receive: bool
    R: tuple  # R_thorax_humerus, rows
    w: tuple  # angular velocity, thorax frame [rad/s]
    a: tuple  # angular acceleration, thorax frame [rad/s^2]
    q: object  # humerothoracic angles [rad]
    hand: float  # hand load [kg]
    wrench: tuple | None  # (force, moment, point or None) in the humerus frame
    point: object  # the external point (None: the model's hand point for the sample's elbow)
    elbow: float | None  # elbow flexion [rad]
    t0: float  # perf_counter before the rates (the compute time counts from here)


@dataclass
class StreamOutput:
    stamp_ns: int  # stamp of the processed sample (header.stamp, or receive time for a zero stamp)
    result: Result  # state includes the hysteresis
    stamp_from_receive_time: bool
    settling: bool  # the rate estimator is within its settling time after a (re)start
    hand_load_kg: float
    wrench_applied: bool
    elbow_flexion: float | None = None  # rad, the sample's elbow angle (None: no elbow joint, extended)


@dataclass
class StreamStats:
    received: int = 0
    processed: int = 0
    rejected: dict = field(default_factory=lambda: {r: 0 for r in REJECT_REASONS})
    aux_rejected: dict = field(default_factory=lambda: {r: 0 for r in AUX_REJECT_REASONS})
    lost: int = 0  # samples that never arrived, from the stamp gaps between received samples
    pauses: int = 0  # stamp gaps longer than the session gap (a new session, not loss)
    paused_s: float = 0.0  # their total length [s]
    zero_stamps: int = 0  # samples stamped with the receive time
    restarts: int = 0  # rate estimator restarts after long gaps or on a new timeline
    timeline_resyncs: int = 0  # new timelines started after RESYNC_SAMPLES backward stamps
    bounded: int = 0  # solves with an active bound
    saturated: int = 0  # solves with a muscle at its upper bound
    best_effort: int = 0  # infeasible: balance impossible within the bounds
    failed: int = 0
    hand_load_lapsed: int = 0  # samples where a hand load had timed out (used zero)
    wrench_lapsed: int = 0  # samples where an interaction wrench had timed out (used zero)
    unstable_samples: int = 0
    region_infeasible: int = 0  # samples where no bounded forces keep the force in the stability region
    last_demand: float = 0.0  # Pa^2, stability demand of the last processed sample
    compute_times: collections.deque = field(default_factory=lambda: collections.deque(maxlen=4096))
    receive_times: collections.deque = field(default_factory=lambda: collections.deque(maxlen=8192))

    @property
    def rejected_total(self) -> int:
        return sum(self.rejected.values())

    @property
    def expected(self) -> int:
        """Samples the sources sent, as far as the stamps tell: received + lost."""
        return self.received + self.lost

    def compute_percentiles(self):
        """(p50, p99) of recent compute times [s], (0, 0) before any sample."""
        if not self.compute_times:
            return 0.0, 0.0
        a = np.fromiter(self.compute_times, float)
        return float(np.percentile(a, 50)), float(np.percentile(a, 99))

    def input_rate(self, now_s: float, window_s: float = 1.0) -> float:
        """Samples received per second over the last ``window_s`` (monotonic clock)."""
        n = sum(1 for t in self.receive_times if now_s - t <= window_s)
        return n / window_s


class _Latest:
    """Timestamped values of an auxiliary input; the latest at or before a stamp, with a timeout."""

    def __init__(self, keep: int = 2048):
        self._stamps = collections.deque(maxlen=keep)
        self._values = collections.deque(maxlen=keep)

    def clear(self):
        self._stamps.clear()
        self._values.clear()

    def add(self, stamp_ns: int, value):
        # keep the history sorted; an out-of-order value is inserted in place
        if self._stamps and stamp_ns < self._stamps[-1]:
            i = bisect.bisect_right(list(self._stamps), stamp_ns)
            self._stamps.insert(i, stamp_ns)
            self._values.insert(i, value)
        else:
            self._stamps.append(stamp_ns)
            self._values.append(value)

    def at(self, stamp_ns: int, timeout_ns: int):
        """(value or None, lapsed): None when nothing arrived at or before the stamp."""
        if not self._stamps:
            return None, False
        i = bisect.bisect_right(self._stamps, stamp_ns) - 1
        if i < 0:
            return None, False
        if stamp_ns - self._stamps[i] > timeout_ns:
            return None, True
        return self._values[i], False


class _GapCounter:
    """Samples that never reached the stream, counted from the steps between received stamps.

    The nominal period is learned from the median of the first 8 steps, then refined (every 16
    steps) from *regular* steps only, those within [P / f, f P] with f the gap factor, so that
    the pattern of a stream losing samples (every second or third sample missing while a full
    KEEP_LAST queue drops the oldest) cannot inflate it and hide the losses. A step longer than
    f P counts round(step / P) - 1 lost samples. Two corrections keep the count honest:

    * a *catch-up*: a step shorter than P / f right after a gap (a late sample followed by the
      ones queued behind it, as when stamps are taken at publication) takes back one counted
      sample per short step, up to the count of that gap;
    * a *rate change*: 32 consecutive irregular steps that agree among themselves (longest at
      most 1.25 times the shortest) are a new nominal period; the samples counted lost during
      those 32 steps are taken back. Not while the samples wait in a queue: a node that has
      fallen behind a full KEEP_LAST queue sees the steady pattern of losing every second (or
      third) sample, which the stamps alone cannot tell from a source that halved its rate; a
      sample that waited longer than its step is a backlog, and a backlog means losses (the
      live node passes the wait from the message info; offline there is no queue).
    """

    WINDOW = 32
    STEADY = 1.25

    def __init__(self, gap_factor: float):
        self.gap_factor = float(gap_factor)
        self.reset()

    def reset(self):
        self.period = None
        self._learn = []
        self._regular = collections.deque(maxlen=self.WINDOW)
        self._since = 0
        self._streak = collections.deque(maxlen=self.WINDOW)  # (step, lost counted at it)
        self._backlog = collections.deque(maxlen=self.WINDOW)  # the streak's samples that waited
        self._credit = 0

    def step(self, dt_ns: int, backlogged: bool = False) -> int:
        """Account for one step between processed stamps; returns the change of the lost count.

        ``backlogged``: the sample at the end of the step waited in a queue longer than the step.
        """
        if self.period is None:
            self._learn.append(dt_ns)
            if len(self._learn) >= 8:
                self.period = _median(self._learn)
                self._regular.extend(self._learn)
                self._learn = []
            return 0
        P, f = self.period, self.gap_factor
        if dt_ns > f * P:
            lost = max(int(round(dt_ns / P)) - 1, 0)
            self._credit = lost
            self._streak.append((dt_ns, lost))
            self._backlog.append(backlogged)
            return lost + self._check_rate_change()
        if dt_ns < P / f:
            change = 0
            if self._credit > 0:  # a sample queued behind a late one: not lost after all
                self._credit -= 1
                change = -1
            self._streak.append((dt_ns, change))
            self._backlog.append(backlogged)
            return change + self._check_rate_change()
        self._credit = 0
        self._streak.clear()
        self._backlog.clear()
        self._regular.append(dt_ns)
        self._since += 1
        if self._since >= 16:
            self.period = _median(self._regular)
            self._since = 0
        return 0

    def _check_rate_change(self) -> int:
        if len(self._streak) < self.WINDOW or any(self._backlog):
            return 0
        steps = [d for d, _ in self._streak]
        if max(steps) > self.STEADY * min(steps):
            return 0
        taken_back = -sum(n for _, n in self._streak)
        self.period = _median(steps)
        self._regular.clear()
        self._regular.extend(steps)
        self._streak.clear()
        self._backlog.clear()
        self._since = 0
        self._credit = 0
        return taken_back


def _median(steps) -> float:
    """The median of a few integer steps [ns], as ``float(numpy.median(steps))`` gives it (the
    mean of the two middle ones for an even count) for steps below 2**52 ns, without numpy's
    cost on a handful of numbers."""
    s = sorted(steps)
    m = len(s) // 2
    return float(s[m]) if len(s) % 2 else (s[m - 1] + s[m]) / 2


def _copy_state(state: dict) -> dict:
    """A deep copy of per-stream state; the counters' time deques (numbers only) copied shallowly."""
    memo = {}
    for v in state.values():
        if isinstance(v, StreamStats):
            for d in (v.compute_times, v.receive_times):
                memo[id(d)] = collections.deque(d, d.maxlen)
    return copy.deepcopy(state, memo)


class StreamSnapshot:
    """The per-stream state of one :class:`StabilityStream` at one moment
    (:meth:`StabilityStream.snapshot`); restored by :meth:`StabilityStream.restore` of that stream.

    Opaque: a deep copy of the stream's state fields (:attr:`StabilityStream.STATE_FIELDS`), the
    stream's :class:`~.core.SolverState` object and its load-sharing warm start (``SolverState.warm_start``).
    """

    __slots__ = ("_stream", "_state", "_solver_state", "_warm_start")

    def __init__(self, stream, state, solver_state, warm_start):
        self._stream = stream
        self._state = state
        self._solver_state = solver_state
        self._warm_start = warm_start


class StabilityStream:
    """Per-sample processing of a joint-angle stream with a :class:`ShoulderModel`.

    Parameters
    ----------
    model : the model (its settings give the rate-estimator cut-off, gap limit and threshold).
    joint_names : names of the plane-of-elevation, elevation and axial-rotation joints.
    aux_timeout_s : a hand load or interaction wrench older than this lapses to zero.
    wrench_frame : the frame_id of interaction wrenches given in the humerus frame.
    wrench_point : where the interaction force of a ``wrench_frame`` wrench acts, humerus frame [m]
        (default: hand centre of mass).
    wrench_sensor_frame : a second accepted frame_id, that of a force sensor fixed to the arm
        (empty: none). Its wrenches are transformed to the humerus frame with
        ``wrench_sensor_translation`` and ``wrench_sensor_rotation`` (:func:`sensor_transform`):
        ``F_h = R F_s``, ``M_h = R M_s`` (the moment about the sensor origin), the force applied at
        the sensor origin. Wrenches in any other frame are rejected (``wrench_wrong_frame``).
    gap_factor : a stamp step larger than this many nominal periods counts lost samples.
    session_gap_s : a stamp step longer than this [s] is a pause between sessions, not loss
        (default: the model setting ``session_gap_s``).
    elbow_joint_name : the JointState name of the elbow flexion [rad] (None or empty: the elbow
        extended, as without it). When set, a sample without it is rejected (``missing_joint``),
        a NaN angle too (``non_finite``) and one outside the model's range
        (:data:`~.core.ELBOW_FLEXION_RANGE_DEG`) as ``elbow_out_of_range``. The angle moves the
        forearm and hand (and a wrench point left at the hand's centre of mass); its own rates
        are not used.

    The stream owns its per-stream state (:attr:`STATE_FIELDS`, its solver state): the model is
    only read. :meth:`snapshot` and :meth:`restore` save and put back that state.
    """

    #: The attributes that change as samples and auxiliary inputs arrive, and those the run-time
    #: setters change (``set_default_hand_load``, ``set_aux_timeout``, ``set_wrench_point``; the
    #: threshold lives in the monitor): what :meth:`snapshot` copies. The others are fixed at
    #: construction; the solver state is kept by reference with its load-sharing warm start.
    STATE_FIELDS = ("_dif", "_monitor", "_hand", "_wrench", "stats", "_last_ns", "_seen_ns", "_epoch_ns", "_gaps",
                    "_back_run", "_back_last", "last_input_monotonic",
                    "default_hand_load_kg", "aux_timeout_ns", "wrench_point", "_point_is_hand")

    def __init__(self, model: ShoulderModel, joint_names=DEFAULT_JOINT_NAMES, *, aux_timeout_s: float = 0.5,
                 wrench_frame: str = "humerus", wrench_point=None, gap_factor: float = 1.5,
                 session_gap_s: float | None = None, wrench_sensor_frame: str = "",
                 wrench_sensor_translation=(0.0, 0.0, 0.0), wrench_sensor_rotation=(0.0, 0.0, 0.0, 1.0),
                 elbow_joint_name: str | None = None):
        names = tuple(joint_names)
        if len(names) != 3 or len(set(names)) != 3 or not all(isinstance(n, str) and n for n in names):
            raise ValueError(f"joint_names must be three distinct non-empty names, got {quote(joint_names)}")
        if elbow_joint_name is not None and (not isinstance(elbow_joint_name, str)
                                             or elbow_joint_name != elbow_joint_name.strip()):
            raise ValueError(f"elbow_joint_name must be a joint name without spaces at the ends (empty: none), "
                             f"got {quote(elbow_joint_name)}")
        if elbow_joint_name and elbow_joint_name in names:
            raise ValueError(f"elbow_joint_name {quote(elbow_joint_name)} is one of joint_names {quote(list(names))}")
        self.elbow_joint_name = elbow_joint_name or None
        self._elbow_range = tuple(math.radians(x) for x in ELBOW_FLEXION_RANGE_DEG)

        if not (math.isfinite(gap_factor) and gap_factor > 1.0):
            raise ValueError(f"gap_factor must be > 1, got {gap_factor!r}")
        self.model = model
        self.joint_names = names
        self._names_list = list(names) + ([self.elbow_joint_name] if self.elbow_joint_name else [])
        self._wanted = names + ((self.elbow_joint_name,) if self.elbow_joint_name else ())
        self.set_aux_timeout(aux_timeout_s)
        self.wrench_frame = wrench_frame
        if not isinstance(wrench_sensor_frame, str) or wrench_sensor_frame != wrench_sensor_frame.strip():
            raise ValueError(f"wrench_sensor_frame must be a frame name without spaces at the ends (empty: none), "
                             f"got {quote(wrench_sensor_frame)}")
        if wrench_sensor_frame and wrench_sensor_frame == wrench_frame:
            raise ValueError(f"wrench_sensor_frame {quote(wrench_sensor_frame)} must differ from the humerus "
                             f"wrench frame {quote(wrench_frame)}")
        self.wrench_sensor_frame = wrench_sensor_frame
        self.wrench_sensor_R, self.wrench_sensor_p = sensor_transform(wrench_sensor_translation,
                                                                      wrench_sensor_rotation)
        self.set_wrench_point(model.default_external_point if wrench_point is None else wrench_point)
        self.set_default_hand_load(model.settings.hand_load_kg)
        self.gap_factor = float(gap_factor)
        if session_gap_s is None:
            session_gap_s = getattr(model.settings, "session_gap_s", 2.0)
        if isinstance(session_gap_s, bool) or not isinstance(session_gap_s, (int, float)) or not (
                math.isfinite(session_gap_s) and 0.0 < session_gap_s <= 86400.0):
            raise ValueError(f"session_gap_s must be a number of seconds in (0, 86400], got {quote(session_gap_s)}")
        self.session_gap_ns = int(round(float(session_gap_s) * 1e9))
        self._dif = RotationDifferentiator.from_settings(model.settings)  # this stream's rate estimator
        self._monitor = StabilityMonitor.from_settings(model.settings)  # and its hysteresis
        self._solver_state = model.new_state()  # the load-sharing warm start and caches of this stream
        self._hand = _Latest()
        self._wrench = _Latest()
        self.stats = StreamStats()
        self._last_ns = None
        self._seen_ns = None  # latest stamp of any received sample (gap counting)
        self._epoch_ns = None
        self._gaps = _GapCounter(self.gap_factor)
        self._back_run = 0
        self._back_last = None
        self.last_input_monotonic = None

    # -- configuration at run time ----------------------------------------------------------
    def set_threshold(self, threshold_rad: float, hysteresis_rad: float):
        """Change the anterior-margin threshold and hysteresis [rad] (validated).

        They are what the state judges with the ``margin`` measure; with the ``capacity`` measure
        the state judges the capacity used and these values only take effect if the measure is
        margin (the model's ``stability_measure`` is fixed for the life of the stream).
        """
        if not (math.isfinite(threshold_rad) and math.isfinite(hysteresis_rad) and hysteresis_rad >= 0):
            raise ValueError("threshold must be finite and hysteresis finite and >= 0")
        if self.model.settings.stability_measure == "margin":
            self._monitor.threshold, self._monitor.hysteresis = monitor_limits(self.model.settings, threshold_rad,
                                                                               hysteresis_rad)

    def set_default_hand_load(self, kg: float):
        """Mass [kg] held in the hand while no hand-load value has been received."""
        if not (math.isfinite(kg) and 0.0 <= kg <= 200.0):
            raise ValueError(f"default hand load must be a number of kg in [0, 200], got {quote(kg)}")
        self.default_hand_load_kg = float(kg)

    def set_aux_timeout(self, seconds: float):
        """Age [s] after which a hand load or interaction wrench lapses to zero."""
        if not (math.isfinite(seconds) and seconds > 0):
            raise ValueError(f"aux_timeout_s must be a positive number of seconds, got {quote(seconds)}")
        self.aux_timeout_ns = int(round(seconds * 1e9))

    def set_wrench_point(self, point):
        """Point of application of the interaction force, humerus frame [m]."""
        p = np.asarray(point, dtype=float)
        if p.shape != (3,) or not np.all(np.isfinite(p)) or np.abs(p).max() > 10.0:
            raise ValueError(f"wrench_point must be three finite numbers within 10 m, got {quote(point)}")
        self.wrench_point = p
        # the hand's centre of mass: it follows the hand when the elbow flexes
        self._point_is_hand = bool(np.array_equal(p, self.model.default_external_point))

    def reset(self):
        """Clear the rate estimator, the hysteresis, the auxiliary inputs and all counters.

        The stream's solver state (load-sharing warm start, caches) is replaced by a new one, so
        a reset stream gives exactly the results of a new one.
        """
        self._solver_state = self.model.new_state()
        self._dif.reset()
        self._monitor.reset()
        self._hand.clear()
        self._wrench.clear()
        self.stats = StreamStats()
        self._last_ns = None
        self._seen_ns = None
        self._epoch_ns = None
        self._gaps.reset()
        self._back_run = 0
        self._back_last = None

    @property
    def state(self):
        return self._monitor.state

    @property
    def monitor(self):
        """This stream's :class:`~.stability.StabilityMonitor` (the hysteresis of the instability
        state), fed with :func:`~.stability.monitored` of each result in sample order."""
        return self._monitor

    @property
    def settling(self) -> bool:
        """True while the rate estimator is within its settling time after a (re)start."""
        return not self._dif.settled

    @property
    def solver_state(self):
        """The :class:`~.core.SolverState` this stream passes to the model (warm start, caches)."""
        return self._solver_state

    def mark_processed(self, stamp_ns: int):
        """Make ``stamp_ns`` the stamp of the latest processed sample, as :meth:`process` does
        after its solve: later samples are judged duplicate or out of order against it. For a
        caller that solves the samples :meth:`prepare` returned itself (the chunked stream)."""
        self._last_ns = int(stamp_ns)

    # -- snapshot -----------------------------------------------------------------------------
    def snapshot(self) -> StreamSnapshot:
        """A copy of this stream's per-stream state, for :meth:`restore`.

        Deep copies of the rate estimator, the monitor, the auxiliary inputs, the stamps and gap
        counting, the counters and the run-time settings (:attr:`STATE_FIELDS`), and the active
        set of the load-sharing warm start. After ``restore`` the stream gives the outputs and
        counters it gave after ``snapshot``, bit for bit, ``qp_solves`` included. The stream is
        not changed; a snapshot can be restored any number of times.
        """
        state = _copy_state({k: getattr(self, k) for k in self.STATE_FIELDS})
        return StreamSnapshot(self, state, self._solver_state, self._solver_state.warm_start)

    def restore(self, snap: StreamSnapshot):
        """Put back the state :meth:`snapshot` saved (of this stream only: ValueError otherwise).

        The solver state object of the snapshot becomes the stream's again (a :meth:`reset` since
        replaced it) with the saved load-sharing warm start; its caches are values of their keys
        and need no restoring, and OSQP's iterates are not saved (they change no result).
        """
        if not isinstance(snap, StreamSnapshot):
            raise ValueError(f"restore needs a StreamSnapshot, got {type(snap).__name__}")
        if snap._stream is not self:
            raise ValueError("the snapshot is of another stream")
        for k, v in _copy_state(snap._state).items():
            setattr(self, k, v)
        self._solver_state = snap._solver_state
        self._solver_state.warm_start = snap._warm_start

    # -- auxiliary inputs ---------------------------------------------------------------------
    def add_hand_load(self, stamp_ns: int, kg: float) -> Rejection | None:
        if not math.isfinite(kg):
            self.stats.aux_rejected["hand_load_non_finite"] += 1
            return Rejection("hand_load_non_finite", f"hand load {kg!r}")
        if kg < 0:
            self.stats.aux_rejected["hand_load_negative"] += 1
            return Rejection("hand_load_negative", f"hand load {kg!r} kg")
        if kg > INPUT_LIMITS["hand_load_kg"]:
            self.stats.aux_rejected["hand_load_out_of_range"] += 1
            return Rejection("hand_load_out_of_range",
                             f"hand load {kg!r} kg beyond the model's range ({INPUT_LIMITS['hand_load_kg']:g} kg)")
        self._hand.add(int(stamp_ns), float(kg))
        return None

    def add_wrench(self, stamp_ns: int, frame_id: str, force, torque) -> Rejection | None:
        """A wrench on the arm, in the humerus frame or in the force sensor's frame (transformed)."""
        sensor = bool(self.wrench_sensor_frame) and frame_id == self.wrench_sensor_frame
        if frame_id != self.wrench_frame and not sensor:
            self.stats.aux_rejected["wrench_wrong_frame"] += 1
            expected = repr(self.wrench_frame) + (f" or {self.wrench_sensor_frame!r}" if self.wrench_sensor_frame
                                                  else "")
            return Rejection("wrench_wrong_frame", f"frame_id {quote(frame_id)}, expected {expected}")
        f = np.asarray(force, dtype=float)
        m = np.asarray(torque, dtype=float)
        if not (np.all(np.isfinite(f)) and np.all(np.isfinite(m))):
            self.stats.aux_rejected["wrench_non_finite"] += 1
            return Rejection("wrench_non_finite", f"force {f.tolist()}, torque {m.tolist()}")
        if np.abs(f).max() > INPUT_LIMITS["external_force"] or np.abs(m).max() > INPUT_LIMITS["external_moment"]:
            self.stats.aux_rejected["wrench_out_of_range"] += 1
            return Rejection("wrench_out_of_range", f"force {f.tolist()}, torque {m.tolist()} beyond the model's "
                             f"range ({INPUT_LIMITS['external_force']:g} N, {INPUT_LIMITS['external_moment']:g} N m)")
        if sensor:  # to the humerus frame; the force acts at the sensor origin
            R = self.wrench_sensor_R
            self._wrench.add(int(stamp_ns), (R @ f, R @ m, self.wrench_sensor_p))
        else:
            self._wrench.add(int(stamp_ns), (f, m, None))
        return None

    # -- samples ------------------------------------------------------------------------------
    def _new_timeline(self):
        """Forget the previous stamps (their period and epoch) and restart the rate estimator."""
        self._dif.restart()
        self.stats.restarts += 1
        self.stats.timeline_resyncs += 1
        self._last_ns = None
        self._seen_ns = None
        self._epoch_ns = None
        self._gaps.reset()

    def _count_gap(self, stamp_ns: int, queued_ns: int | None = None):
        """Account for the step from the latest received stamp to ``stamp_ns`` (any sample).

        An earlier or equal stamp is no step (a duplicate or a late sample); a step longer than
        the session gap is a pause: counted, not loss, and the gap counter learns the period of
        the new session afresh.
        """
        if self._seen_ns is None:
            self._seen_ns = stamp_ns
            return
        dt = stamp_ns - self._seen_ns
        if dt <= 0:
            return
        self._seen_ns = stamp_ns
        if dt > self.session_gap_ns:
            self.stats.pauses += 1
            self.stats.paused_s += dt * 1e-9
            self._gaps.reset()
            return
        self.stats.lost += self._gaps.step(dt, queued_ns is not None and queued_ns > dt)

    def _reject(self, reason: str, detail: str) -> Rejection:
        self.stats.rejected[reason] += 1
        return Rejection(reason, detail)

    def _extract(self, names, positions, velocities):
        if len(names) == 0 or len(positions) == 0:
            return self._reject("empty", f"{len(names)} names, {len(positions)} positions")
        if len(names) != len(positions):
            return self._reject("length_mismatch", f"{len(names)} names but {len(positions)} positions")
        if len(velocities) not in (0, len(names)):
            return self._reject("length_mismatch", f"{len(names)} names but {len(velocities)} velocities")
        if len(names) == len(self._names_list) and list(names) == self._names_list:  # the usual message
            idx = range(len(self._names_list))
        else:
            idx = self._index(names)
            if isinstance(idx, Rejection):
                return idx
        q = [float(positions[i]) for i in idx]
        qd = [float(velocities[i]) for i in idx] if len(velocities) else None
        if not all(map(math.isfinite, q)) or (qd is not None and not all(map(math.isfinite, qd))):
            return self._reject("non_finite", f"positions {q}" + (f", velocities {qd}" if qd is not None else ""))
        return np.array(q), (None if qd is None else np.array(qd))

    def _index(self, names):
        """Positions of the three angle joints in ``names``, or a Rejection."""
        index = {}
        for i, n in enumerate(names):
            if n in index:
                if n in self.joint_names:
                    return self._reject("duplicate_joint", f"joint {quote(n)} appears twice")
                continue
            index[n] = i
        missing = [n for n in self._wanted if n not in index]
        if missing:
            return self._reject("missing_joint", f"missing {', '.join(map(repr, missing))}")
        return [index[n] for n in self._wanted]

    def prepare(self, stamp_ns: int, names, positions, velocities=(), receive_ns: int | None = None,
                monotonic_s: float | None = None, queued_ns: int | None = None):
        """Everything :meth:`process` does before its solve: a :class:`Rejection`, or the
        :class:`PreparedSample` to solve.

        Counts the sample as received, validates it, chooses its stamp, counts the gap before
        it, steps the rate estimator and looks up the hand load and the interaction wrench valid
        at its stamp. The one implementation of those steps, shared by :meth:`process` and the
        chunked stream of ``bag process --batch`` (:mod:`.chunked`). Does not mark the stamp as
        the latest processed one: the caller does after its solve (:meth:`mark_processed`).
        """
        st = self.stats
        st.received += 1
        now = time.monotonic() if monotonic_s is None else monotonic_s
        st.receive_times.append(now)
        self.last_input_monotonic = now
        from_receive = False
        if stamp_ns == 0 and receive_ns is not None:
            stamp_ns, from_receive = int(receive_ns), True
        stamp_ns = int(stamp_ns)
        ex = self._extract(names, positions, velocities)
        if isinstance(ex, Rejection):
            if stamp_ns != 0:
                self._count_gap(stamp_ns, queued_ns)
            return ex
        q, qd = ex
        elbow = None
        if self.elbow_joint_name:
            elbow, q = float(q[3]), q[:3]
            qd = None if qd is None else qd[:3]
            if not self._elbow_range[0] <= elbow <= self._elbow_range[1]:
                if stamp_ns != 0:
                    self._count_gap(stamp_ns, queued_ns)
                return self._reject("elbow_out_of_range",
                                    f"{self.elbow_joint_name} {elbow:.6g} rad ({math.degrees(elbow):.6g} deg), "
                                    f"expected {ELBOW_FLEXION_RANGE_DEG[0]:g} to {ELBOW_FLEXION_RANGE_DEG[1]:g} deg")
        if stamp_ns == 0:
            return self._reject("out_of_order", "zero stamp and no receive time")
        if self._last_ns is not None:
            if stamp_ns == self._last_ns:
                return self._reject("duplicate_stamp", f"stamp {stamp_ns} ns repeated")
            if stamp_ns < self._last_ns:
                self._back_run = self._back_run + 1 if self._back_last is not None and stamp_ns > self._back_last else 1
                self._back_last = stamp_ns
                if self._back_run < RESYNC_SAMPLES:
                    return self._reject("out_of_order", f"stamp {stamp_ns} ns before {self._last_ns} ns")
                self._new_timeline()  # this sample starts it
        self._back_run, self._back_last = 0, None
        self._count_gap(stamp_ns, queued_ns)
        if from_receive:
            st.zero_stamps += 1
        if self._epoch_ns is None:
            self._epoch_ns = stamp_ns
        t = (stamp_ns - self._epoch_ns) * 1e-9
        t0 = time.perf_counter()
        try:
            R = yxy_matrix_rows(q[0], q[1], q[2])
            w_meas = None if qd is None else mv(R, tuple(angular_velocity_from_yxy(q, qd).tolist()))
            restarts = self._dif.restarts
            w, a = self._dif.update_rows(t, R, w_meas)
            st.restarts += self._dif.restarts - restarts
        except Exception as err:  # noqa: BLE001 - counted, never propagated into a live node
            return self._reject("solver_error", f"{type(err).__name__}: {quote(str(err))[1:-1]}")
        if max(abs(w[0]), abs(w[1]), abs(w[2])) > MAX_OMEGA or max(abs(a[0]), abs(a[1]), abs(a[2])) > MAX_ALPHA:
            self._dif.restart()
            self._last_ns = stamp_ns
            return self._reject("rate_out_of_range", f"angular velocity {w}, acceleration {a}")
        hand, lapsed = self._hand.at(stamp_ns, self.aux_timeout_ns)
        st.hand_load_lapsed += int(lapsed)
        if hand is None:  # nothing received yet: the configured load; timed out: zero
            hand = 0.0 if lapsed else self.default_hand_load_kg
        wrench, wlapsed = self._wrench.at(stamp_ns, self.aux_timeout_ns)
        st.wrench_lapsed += int(wlapsed)
        point = None
        if wrench is not None:
            point = wrench[2]
            if point is None:  # a humerus-frame wrench: at the wrench point (the hand follows the elbow)
                point = None if (elbow is not None and self._point_is_hand) else self.wrench_point
        return PreparedSample(stamp_ns, from_receive, R, w, a, q, hand, wrench, point, elbow, t0)

    def process(self, stamp_ns: int, names, positions, velocities=(), receive_ns: int | None = None,
                monotonic_s: float | None = None, queued_ns: int | None = None):
        """Process one sample; returns a :class:`StreamOutput` or a :class:`Rejection`.

        ``stamp_ns``: header stamp [ns]; 0 means unstamped and ``receive_ns`` (the time the
        sample arrived, in the same clock) is used instead. ``monotonic_s`` (default: now) feeds
        the input-rate and staleness figures. ``queued_ns``: how long the sample waited in the
        subscription queue, when known (a backlog tells losses from a change of the source rate).
        """
        p = self.prepare(stamp_ns, names, positions, velocities, receive_ns, monotonic_s, queued_ns)
        if isinstance(p, Rejection):
            return p
        st = self.stats
        stamp_ns, from_receive, hand, wrench, elbow = p.stamp_ns, p.from_receive, p.hand, p.wrench, p.elbow
        t0 = p.t0
        try:
            if wrench is None:
                res = self.model.solve_rotation(p.R, p.w, p.a, p.q, hand_load_kg=hand, elbow_flexion=elbow,
                                                solver_state=self._solver_state)
            else:
                res = self.model.solve_rotation(p.R, p.w, p.a, p.q, hand_load_kg=hand, external_force=wrench[0],
                                                external_moment=wrench[1], external_point=p.point,
                                                elbow_flexion=elbow, solver_state=self._solver_state)
        except Exception as err:  # noqa: BLE001 - counted, never propagated into a live node
            return self._reject("solver_error", f"{type(err).__name__}: {quote(str(err))[1:-1]}")
        if not res.finite:
            bad = [f for f, v in res.as_dict().items() if not np.all(np.isfinite(np.asarray(v, dtype=float)))]
            return self._reject("non_finite_output", f"non-finite {', '.join(bad)}")
        judged, margin = monitored(self.model.settings, res)
        res.state = np.int64(self._monitor.update(bool(judged), float(margin)))
        res.compute_time = np.float64(time.perf_counter() - t0)
        self._last_ns = stamp_ns
        st.processed += 1
        st.compute_times.append(float(res.compute_time))
        status = int(res.status)
        st.bounded += status == SolveStatus.BOUNDED
        st.best_effort += status == SolveStatus.BEST_EFFORT
        st.failed += status == SolveStatus.FAILED
        st.saturated += bool(res.saturated)
        st.unstable_samples += int(res.state) == StabilityState.UNSTABLE
        st.region_infeasible += not bool(res.stability_feasible)
        st.last_demand = float(res.stability_demand)
        return StreamOutput(stamp_ns=stamp_ns, result=res, stamp_from_receive_time=from_receive,
                            settling=self.settling, hand_load_kg=float(hand), wrench_applied=wrench is not None,
                            elbow_flexion=elbow)
