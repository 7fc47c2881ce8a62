"""ShoulderModel: the six-muscle glenohumeral model, from joint angles to stability estimates.

One call chain serves every user of the model (the ROS node, the bag tools, the CLI, the
figures): kinematics -> muscle paths -> inverse dynamics -> load sharing -> contact force ->
stability measures. The per-sample path (:meth:`ShoulderModel.solve`,
:meth:`ShoulderModel.solve_state`) and the batch path (:meth:`ShoulderModel.solve_batch`) run
the same vectorised functions; the batch path evaluates the geometry of all samples at once.
"""

from __future__ import annotations

import dataclasses
import math
import threading
import time
import weakref
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np

from .anatomy import SCHEMA as ANATOMY_SCHEMA
from .anatomy import DELTOID, MUSCLE_NAMES, ROTATOR_CUFF, Anatomy, anatomy_from_dict, load_anatomy
from .config import DEFAULT_MODEL_FILE, Settings, load_model_file, preset_file
from .compiled import (capacity_fill, capacity_used, girdle_origins, kernel_results, region_demand, region_in_order,
                       region_rows, residual)
from .differentiation import RotationDifferentiator, zero_phase_rates
from .dynamics import FlexedArm, flexed_hand_point, force_offset, mass_properties, required_moment
from .kinematics import ArmState, Rhythm, girdle_of
from .fibres import default_fibres_file, load_fibres
from .rhythm import _centre_constants, rhythm_from_settings
from .loadsharing import (KKT_SLACK, REGION_SEARCH_STEPS, LoadSharingSolver, RegionLoadSharing, SolveStatus,
                          solve_in_order, solve_many)
from .rotations import (angular_velocity_from_yxy, axis_rotation, matrix_from_yxy, partial_velocities, yxy_from_matrix,
                        SINGULAR_SIN, yxy_matrix_rows, yxy_rates_rows)
from .stability import RIM_TOLERANCE, StabilityMonitor, StabilityState, monitored, region_polygon
from .validation import ConfigError, read_yaml
from .forms import MANY, ONE
from .vec3 import FLOAT, mtm, mtv, mv, rows
from .wrapping import MusclePaths, muscle_paths

__all__ = ["ShoulderModel", "Result", "SolverState", "SolveRecord"]


@dataclass
class Result:
    """Outputs of one sample, or of a batch (every field then has a leading sample axis).

    Frames: ``glenoid`` for forces, loci and angles (X anterior, Y superior, Z outward normal);
    ``humerus`` for omega, alpha and required_moment. Units SI (N, N m, m, rad, Pa, kg).
    """

    humerothoracic: np.ndarray  # (3,) rad
    glenohumeral: np.ndarray  # (3,) rad
    omega: np.ndarray  # (3,) rad/s, humerus frame
    alpha: np.ndarray  # (3,) rad/s^2, humerus frame
    hand_load_kg: np.ndarray  # () kg
    required_moment: np.ndarray  # (3,) N m, humerus frame
    muscle_forces: np.ndarray  # (M,) N, order model.muscle_names
    muscle_stresses: np.ndarray  # (M,) Pa
    activations: np.ndarray  # (M,) F / F_max
    muscle_lengths: np.ndarray  # (M,) m, of the segment that crosses the joint
    muscle_wrapped: np.ndarray  # (M,) bool
    muscle_directions: np.ndarray  # (M, 3) unit line of action on the humerus, glenoid frame
    muscle_anterior_angles: np.ndarray  # (M,) rad
    muscle_superior_angles: np.ndarray  # (M,) rad
    status: np.ndarray  # () SolveStatus value
    moment_residual: np.ndarray  # () N m
    saturated: np.ndarray  # () bool, some muscle at its upper bound
    qp_solves: np.ndarray  # () OSQP solves used
    contact_force: np.ndarray  # (3,) N, force of the humerus on the glenoid
    contact_force_magnitude: np.ndarray  # () N
    contact_force_bw: np.ndarray  # () fraction of body weight
    contact_locus_valid: np.ndarray  # () bool
    contact_locus: np.ndarray  # (2,) m, anterior and superior
    anterior_angle: np.ndarray  # () rad
    superior_angle: np.ndarray  # () rad
    anterior_margin: np.ndarray  # () rad
    inside_region: np.ndarray  # () bool
    rotator_cuff_force: np.ndarray  # (3,) N
    rotator_cuff_moment: np.ndarray  # (3,) N m about the joint centre
    rotator_cuff_locus_valid: np.ndarray
    rotator_cuff_locus: np.ndarray  # (2,) m
    deltoid_force: np.ndarray
    deltoid_moment: np.ndarray
    deltoid_locus_valid: np.ndarray
    deltoid_locus: np.ndarray
    group_forces: np.ndarray  # (G, 3) N, resultant of each muscle group (model.group_names), glenoid frame
    group_moments: np.ndarray  # (G, 3) N m about the joint centre, glenoid frame
    group_locus_valid: np.ndarray  # (G,) bool
    group_locus: np.ndarray  # (G, 2) m
    anterior_capacity: np.ndarray  # () capacity used to keep the force inside the anterior limit (see docs/model.md);
    # computed with the capacity measure only (else 0)
    anterior_capacity_feasible: np.ndarray  # () bool: bounded muscle forces can do it (capacity used <= 1; True
    # when not computed)
    stability_demand: np.ndarray  # () Pa^2, extra sum of squared stresses of the constrained solution
    stability_demand_cuff: np.ndarray  # () Pa^2, rotator-cuff share
    stability_demand_deltoid: np.ndarray  # () Pa^2, deltoid share
    stability_feasible: np.ndarray  # () bool, bounded forces can keep the force in the stability region
    valid: np.ndarray  # () bool: balanced solve and compressive contact force
    state: np.ndarray  # () StabilityState value (with hysteresis in streams and batches)
    finite: np.ndarray  # () bool: every number of the sample is finite (checked; always true by design)
    compute_time: np.ndarray  # () s

    def __len__(self):
        if self.status.ndim == 0:
            raise TypeError("a single-sample Result has no length")
        return int(self.status.shape[0])

    @classmethod
    def stack(cls, results) -> "Result":
        """A batch result from single-sample results (e.g. the outputs of a stream)."""
        results = list(results)
        if not results:
            raise ValueError("cannot stack an empty list of results")
        return cls(**{f.name: np.stack([np.asarray(getattr(r, f.name)) for r in results])
                      for f in dataclasses.fields(cls)})

    def sample(self, k: int) -> "Result":
        """Sample ``k`` of a batch result."""
        return Result(**{f.name: getattr(self, f.name)[k] for f in dataclasses.fields(self)})

    @property
    def solve_status(self) -> SolveStatus:
        return SolveStatus(int(self.status))

    @property
    def stability_state(self) -> StabilityState:
        return StabilityState(int(self.state))

    def as_dict(self) -> dict:
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}


#: Magnitudes beyond which inputs are refused: far outside any human motion, and the limit that
#: keeps every intermediate value finite. Within them every output is finite.
INPUT_LIMITS = {"qdot": 1e4, "qddot": 1e7, "omega": 3e4, "alpha": 1e9, "hand_load_kg": 1e4,
                "external_force": 1e7, "external_moment": 1e6, "external_point": 10.0}


#: Accepted elbow flexion [deg]: from 10 deg of hyperextension to 160 deg of flexion (beyond
#: the active range of about 145 deg, Soucie et al. 2011, Haemophilia 17:500; the reference
#: model's elbow_flexion range is 0 to 130 deg).
ELBOW_FLEXION_RANGE_DEG = (-10.0, 160.0)


def _elbow(value, batch_n=None):
    """The elbow flexion [rad] checked: None, a float, or (N,) for a batch of N; ValueError naming it."""
    if value is None:
        return None
    lo, hi = (math.radians(x) for x in ELBOW_FLEXION_RANGE_DEG)
    a = np.asarray(value, dtype=float)
    if batch_n is None:
        if a.ndim != 0:
            raise ValueError(f"elbow_flexion must be one number [rad] for one sample, got shape {a.shape}")
    elif a.shape not in ((batch_n,), ()):
        raise ValueError(f"elbow_flexion must have shape ({batch_n},) [rad], got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"elbow_flexion must be finite, got {a.tolist() if a.size <= 12 else 'non-finite values'}")
    if np.any(a < lo) or np.any(a > hi):
        bad = a[(a < lo) | (a > hi)].ravel()[0]
        raise ValueError(f"elbow_flexion must lie within {ELBOW_FLEXION_RANGE_DEG[0]:g} to "
                         f"{ELBOW_FLEXION_RANGE_DEG[1]:g} deg, got {math.degrees(float(bad)):.6g} deg "
                         f"({float(bad):.6g} rad)")
    if batch_n is None:
        return float(a)
    return np.broadcast_to(a, (batch_n,)).astype(float)


def _sample_layout(n_muscles: int, n_groups: int):
    """Slices of the one array that holds every number of a sample (the last axis for a batch),
    in the order :meth:`.forms.ONE.gather` writes them: the twelve vectors of the measures stage
    (3 each, the three loci 2 each), nine scalars (the contact force's magnitude, its two angles,
    the margin, the moment residual, the three demands, the capacity used), then forces,
    lengths, the two balance angles (M each), the muscle directions (3 M), the group forces,
    moments (3 G each) and loci (2 G)."""
    sizes = (3,) * 9 + (2,) * 3 + (9,) + (n_muscles,) * 4 + (3 * n_muscles, 3 * n_groups, 3 * n_groups, 2 * n_groups)
    return tuple((sum(sizes[:i]), sum(sizes[:i + 1])) for i in range(len(sizes)))


class _Joint(NamedTuple):
    """The girdle and joint rotations of the sample(s), in rows (:meth:`ShoulderModel._stage_girdle`)."""
    R_ts: tuple  # R_thorax_scapula
    R_tc: tuple | None  # R_thorax_clavicle (None: at rest)
    R_sh: tuple  # R_scapula_humerus (glenohumeral)
    R_gh: tuple  # R_glenoid_humerus


class _Paths(NamedTuple):
    """The muscle paths (:meth:`ShoulderModel._stage_paths`, :func:`.compiled.kernel_paths`).

    ``length``, ``wrapped``, ``A`` and ``C`` have the samples' shape (one sample: none); the
    others a leading sample axis (one sample: 1), as the compiled stages take them.
    """
    length: np.ndarray  # (M,) m ((N, M) for a batch)
    wrapped: np.ndarray  # (M,) bool (likewise)
    mom: np.ndarray  # (N, M, 3) r x d per unit force, humerus frame [m]
    dg: np.ndarray  # (N, M, 3) unit line of action on the humerus, glenoid frame
    A: np.ndarray  # (3, M) N m per unit activation, humerus frame ((N, 3, M) for a batch)
    C: np.ndarray  # (3, M) N per unit activation, glenoid frame: the contact force's part d F_max (likewise)
    ap: np.ndarray  # (N, M) anterior angle of each line of action [rad] (:func:`.stability.force_angles`)
    si: np.ndarray  # (N, M) superior angle [rad]
    R_sh: np.ndarray  # (N, 3, 3) R_scapula_humerus
    R_gh: np.ndarray  # (N, 3, 3) R_glenoid_humerus


class _Sharing(NamedTuple):
    """The load sharing (:meth:`ShoulderModel._stage_load_sharing`); of the samples' shape."""
    act: np.ndarray  # (..., M) F / F_max
    status: object  # SolveStatus value(s)
    resid: object  # N m
    qp_solves: object
    feasible: np.ndarray  # bool: the force can be kept in the stability region
    demand: np.ndarray  # (..., 3) Pa^2: the demand, its cuff and deltoid shares
    capacity: np.ndarray  # anterior capacity used
    capacity_feasible: np.ndarray  # bool


#: Upper end of the anterior stability capacity used (the index is clipped there).
CAPACITY_MAX = 10.0
#: Weight of the forces' squares in the capacity problem (makes it a strictly convex QP; the
#: capacity found is then larger than the exact linear-programme value by a negligible amount).
CAPACITY_EPS = 1e-6
#: How far a row of the capacity problem may be missed by its exact solution, per unit norm of
#: the row (body weights for the limits, activations for the bounds).
CAPACITY_TOL = 1e-12
#: Steps the capacity problem's dual method may take from its cold start (it adds one row per
#: step and drops few: 19 steps at the median and 35 at most on 1 500 samples of the varied motion).
CAPACITY_DUAL_STEPS = 200


def _floats3(x, name):
    """One sample's triple as floats, checked as :func:`_as_array` checks it (same errors); None
    when ``x`` is not a single triple (a batch: the caller takes the array path)."""
    a = np.asarray(x, dtype=float)
    if a.shape == (3,):
        v = a.tolist()
        limit = INPUT_LIMITS.get(name)
        if all(map(math.isfinite, v)) and (limit is None or max(map(abs, v)) <= limit):
            return v
    _as_array(x, name)  # raises what the array path raises
    return None


def _as_array(x, name, shape_tail=(3,)):
    a = np.asarray(x, dtype=float)
    if a.shape[a.ndim - len(shape_tail):] != shape_tail:
        raise ValueError(f"{name} must have shape (..., {', '.join(map(str, shape_tail))}), got {a.shape}")
    limit = INPUT_LIMITS.get(name)
    if limit is not None and np.all(np.isfinite(a)) and np.abs(a).max(initial=0.0) > limit:
        raise ValueError(f"{name} must lie within +/-{limit:g} (the model's input range), got "
                         f"{np.abs(a).max():.6g}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite, got {a.tolist() if a.size <= 12 else 'non-finite values'}")
    return a


@dataclass
class SolveRecord:
    """The load-sharing problems of a run of solves, kept when a :class:`SolverState` records.

    ``load_sharing``: (A, D, qp_solves) of each paper load-sharing solve of one sample, in
    order; ``region``: the arguments of each sample's mode and stability-demand step. Used by
    the benchmarks to time those steps alone (:meth:`replay`).
    """
    load_sharing: list = dataclasses.field(default_factory=list)
    region: list = dataclasses.field(default_factory=list)

    def replay(self, model: "ShoulderModel"):
        """(seconds per load-sharing solve, seconds per region step), replayed in order on a new state.

        The same problems in the same order, so the warm starts are those of the recorded run.
        """
        st = model.new_state()
        ls = np.empty(len(self.load_sharing))
        for i, (A, D, _) in enumerate(self.load_sharing):
            t0 = time.perf_counter()
            st.solver.solve(A, D)
            ls[i] = time.perf_counter() - t0
        rg = np.empty(len(self.region))
        for i, args in enumerate(self.region):
            t0 = time.perf_counter()
            model._region_stage(st, *args)
            rg[i] = time.perf_counter() - t0
        return ls, rg


class SolverState:
    """What one stream of solves carries from sample to sample, apart from the model.

    The load-sharing warm start (the active set of the last bounded solve and OSQP's iterates),
    the work arrays of the region and capacity QPs, and the caches of the mass properties and
    the flexed-elbow insertions for the last (hand load, elbow angle). Created by
    :meth:`ShoulderModel.new_state`, owned by whoever streams (a :class:`.stream.StabilityStream`,
    a chunked stream, a simulation), never shared between threads. Results do not depend on it
    beyond ``qp_solves`` (the exact active-set solutions are the unique optimum whatever the
    warm start); it is not pickled with the model, which holds none of it.

    ``record=True`` (or :meth:`start_recording`) keeps the load-sharing problems in
    :attr:`record` (a :class:`SolveRecord`), for the benchmarks; otherwise :attr:`record` is None.
    """

    def __init__(self, model: "ShoulderModel", *, record: bool = False):
        n = len(model.muscle_names)
        s = model.settings
        self.solver = LoadSharingSolver(n)
        self.region = RegionLoadSharing(n, s.region_sides, s.penalty_weight)
        self.cap_A, self.cap_bu, self.cap_bl = model._cap_A.copy(), model._cap_bu.copy(), model._cap_bl.copy()
        #: the capacity problem's working set (.compiled.capacity_used), the last sample's
        self.cap_set = np.zeros((3, n + 2), dtype=bool)
        self.cap_out, self.cap_status = np.empty(1), np.empty(1, dtype=np.int64)
        #: the last capacity problem's inputs (A, D, C, f0g, fibres), as the kernel gave them
        self.cap_last = None
        self.mp_cache = (None, None)  # (hand load or (load, elbow), mass properties)
        self.elbow_cache = (None, None, None)  # (flexion, insertion rows, hand point)
        #: batch load sharing sample by sample in order with :attr:`solver` (its warm start),
        #: as a stream's per-sample solves make it, instead of the vectorised active set
        self.in_order = False
        self.record = SolveRecord() if record else None

    def start_recording(self) -> SolveRecord:
        """Keep the load-sharing problems of the following solves; returns the (new) :attr:`record`."""
        self.record = SolveRecord()
        return self.record

    def reset(self):
        """Forget the warm start: results and qp_solves then equal those of a new state.

        The caches of the mass properties and the elbow rows stay: they are values of their keys
        alone (the last hand load and elbow angle), the same whoever computed them.
        """
        self.solver.reset()
        self.region.reset()
        self.cap_set[:] = False
        self.in_order = False
        self.record = None

    @property
    def warm_start(self):
        """The load sharing's warm starts, which change no result, only how fast it is found:
        (the paper solve's active set, the constrained problem's working set, the capacity
        problem's working set). Assigning one saved earlier makes the next solves start from it
        (a stream's snapshot and restore, a solver process taking over)."""
        return self.solver.active_set, self.region.working_set, self.cap_set.copy()

    @warm_start.setter
    def warm_start(self, value):
        active, region, capacity = value
        capacity = np.array(capacity, dtype=bool)
        if capacity.shape != self.cap_set.shape:
            raise ValueError(f"the capacity working set must be a mask of shape {self.cap_set.shape}")
        self.solver.active_set, self.region.working_set = active, region
        self.cap_set[:] = capacity

    @property
    def osqp_solves(self) -> int:
        """OSQP solves made with this state so far."""
        return self.solver.osqp_solves

    def share(self, A, D):
        """Load sharing -> (act, status, residual, qp_solves): one sample, A (3, n) (or three
        lists), D (3,), with :attr:`solver` (its warm start; recorded when recording); or many,
        A (N, 3, n), D (N, 3) (or three (N, 1) columns), vectorised, or sample by sample in order
        with :attr:`solver` when :attr:`in_order`."""
        if not isinstance(A, np.ndarray) or A.ndim == 2:
            r = self.solver.solve(A, D)
            if self.record is not None:
                self.record.load_sharing.append((np.array(A, dtype=float), np.array(D, dtype=float), int(r.qp_solves)))
            return r.a, int(r.status), r.residual, r.qp_solves
        if isinstance(D, tuple):
            D = np.hstack(D)
        if not self.in_order:
            return solve_many(self.solver, A, D)
        return solve_in_order(self.solver, A, D)


#: reset states of the one-shot calls, per model, for reuse (a new state's set-up costs about
#: half a sample); held outside the model, which stays immutable
_SPARE_STATES: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()
_SPARE_LOCK = threading.Lock()


def warm_up_presets(presets=("default", "paper")) -> float:
    """:meth:`ShoulderModel.warm_up` of a model of each preset (their settings reach different
    compiled specialisations): after an install, so that no later start compiles. Returns the
    seconds it took."""
    t0 = time.perf_counter()
    for preset in presets:
        ShoulderModel.from_config(preset=preset).warm_up()
    return time.perf_counter() - t0


def _call_state(model) -> "SolverState":
    """A state for one call: a spare one of ``model`` (reset, so as a new one) or a new one."""
    with _SPARE_LOCK:
        spare = _SPARE_STATES.get(model)
        st = spare.pop() if spare else None
    if st is None:
        return SolverState(model)
    st.reset()
    return st


def _release_state(model, st) -> None:
    with _SPARE_LOCK:
        spare = _SPARE_STATES.setdefault(model, [])
        if len(spare) < 4:
            spare.append(st)


class ShoulderModel:
    """The glenohumeral model with a fixed anatomy and settings.

    Build it with :meth:`from_config`. The model is immutable after construction (setting an
    attribute raises) and holds no per-stream state, so one model can serve many streams and
    threads, and pickles (the bag archive's workers). What a stream carries from sample to
    sample (the load-sharing warm start, the QPs' work arrays, caches) is a
    :class:`SolverState` from :meth:`new_state`, passed to the solves as ``solver_state``; the
    one-shot calls without it use a state of their own (a new one, or a spare one reset to exactly
    a new one's condition), so a result never depends on what was solved before.
    """

    def __init__(self, anatomy: Anatomy, settings: Settings):
        self.anatomy = anatomy
        self.settings = settings
        self.rhythm = Rhythm(settings.rhythm_ratio, math.radians(settings.rhythm_onset_deg))
        self.muscle_names = tuple(getattr(anatomy, "muscle_names", MUSCLE_NAMES))
        n = len(self.muscle_names)
        groups = dict(getattr(anatomy, "groups", None) or {"deltoid": DELTOID, "rotator_cuff": ROTATOR_CUFF})
        for g in ("deltoid", "rotator_cuff"):
            if g not in groups:
                raise ConfigError(f"the muscle set of {anatomy.name!r} has no {g} group (groups: {', '.join(groups)})")
        #: names of the muscle groups, the order of ``Result.group_forces`` and friends
        self.group_names = tuple(groups)
        self.muscle_groups = {g: tuple(int(i) for i in v) for g, v in groups.items()}
        self._group_of = [0] * n
        for k, idx in enumerate(self.muscle_groups.values()):
            for i in idx:
                self._group_of[i] = k
        self._group_cuff = self.group_names.index("rotator_cuff")
        self._group_deltoid = self.group_names.index("deltoid")
        #: the muscles of the stability demand's sums: all, the rotator cuff's, the deltoid's
        self._demand_idx = tuple(np.array(v, dtype=np.int64) for v in
                                 (range(n), self.muscle_groups["rotator_cuff"], self.muscle_groups["deltoid"]))
        self._layout = _sample_layout(n, len(self.group_names))
        self._slices = tuple(slice(a, b) for a, b in self._layout)
        self._girdle_setup(anatomy, settings)
        self.max_forces = anatomy.max_forces
        self._origins = anatomy.origins
        self._insertions = anatomy.insertions
        self._R_sg = anatomy.glenoid.R_scapula_glenoid
        self._R_gs = self._R_sg.T
        self._bsa = anatomy.glenoid.balance_stability_angles
        self._g_thorax = settings.gravity_thorax
        self._body_weight = anatomy.arm.body_mass * settings.gravity_mps2 if settings.gravity_mps2 > 0 else \
            anatomy.arm.body_mass * 9.80665
        self._G = region_polygon(self._bsa, settings.region_sides)
        self._min_compression = settings.min_compression_bw * self._body_weight
        self._tol_feasible = RegionLoadSharing(n, settings.region_sides, settings.penalty_weight).tol_feasible
        #: the capacity problem is solved only for the measure that judges it (the margin measure,
        #: the paper preset's, reports capacity 0 and feasible)
        self._with_capacity = settings.stability_measure == "capacity"
        self._capacity_setup(n)
        #: fibre force-length data of the capacity problem (setting muscle_force_length), else None
        self._fibres = None
        if settings.muscle_force_length:
            self._fibres = load_fibres(default_fibres_file(), self.muscle_names, anatomy_name=anatomy.name,
                                       geometry_scale=anatomy.geometry_scale, curves=settings.force_length_curves)
        self._mode = settings.load_sharing_mode
        self._needs_region = self._mode != "paper" or settings.stability_demand
        self.default_external_point = anatomy.arm.hand_point.copy()
        self._default_point_rows = tuple(float(x) for x in self.default_external_point)
        # constants of the kernel, in component form (see .vec3)
        f = lambda v: tuple(float(x) for x in v)  # noqa: E731
        self._R_sg_rows = rows(self._R_sg, False)
        self._origin_c = tuple(np.ascontiguousarray(self._origins[:, k]) for k in range(3))
        self._insertion_c = tuple(np.ascontiguousarray(self._insertions[:, k]) for k in range(3))
        self._centre_a = np.array(anatomy.head_centre, dtype=float)
        self._radius = float(anatomy.head_radius)
        self._g_c = f(self._g_thorax)
        self._pcsa = anatomy.pcsa
        self._insertion_rows = [tuple(i) for i in self._insertions.tolist()]
        self._group_of_a = np.array(self._group_of, dtype=np.int64)
        # constants of the measures (.compiled.kernel_results)
        b = self._bsa
        self._measure_kf = np.array([anatomy.glenoid.radius, math.tan(b["anterior"]), math.tan(b["posterior"]),
                                     math.tan(b["superior"]), math.tan(b["inferior"]), b["anterior"],
                                     self._min_compression, settings.threshold, settings.capacity_threshold,
                                     RIM_TOLERANCE, SINGULAR_SIN])
        self._measure_ki = np.array([self._group_cuff, self._group_deltoid, int(SolveStatus.BOUNDED),
                                     int(settings.stability_measure == "capacity"), int(self._mode == "constrained")],
                                    dtype=np.int64)
        #: the scapula-frame origins in each form's kind (:mod:`.forms`), by ``form.batch``
        self._origins_of_form = {False: np.ascontiguousarray(self._origins), True: self._origin_c}
        # the elbow: forearm insertions turn about its axis (none without an elbow block)
        self._forearm = tuple(getattr(anatomy, "forearm_lines", ()))
        elbow = getattr(anatomy, "elbow", None)
        self._elbow_centre = None if elbow is None else np.asarray(elbow.centre, dtype=float)
        self._elbow_axis = None if elbow is None else np.asarray(elbow.axis, dtype=float)
        self._flexed_arm = FlexedArm(anatomy.arm) if getattr(anatomy.arm, "segment_coms", None) else None
        if elbow is not None and self._forearm:
            self._forearm_rel = [(j, self._insertions[j] - self._elbow_centre) for j in self._forearm]
        # constants that the rhythm and the fibres otherwise prepare on first use, prepared now:
        # nothing of the model changes after construction
        if self._girdle is not None:
            self._girdle_rhythm.joint_centre_rows(self._R_tc_rest, self._R_tc_rest, self._girdle, FLOAT)
        if self._fibres is not None:
            self._fibres._constants()
        object.__setattr__(self, "_frozen", True)

    def __setattr__(self, name, value):
        if self.__dict__.get("_frozen"):
            raise AttributeError(f"ShoulderModel is immutable: cannot set {name!r} (build a new model, e.g. "
                                 "with_settings; per-stream state is a SolverState from new_state())")
        object.__setattr__(self, name, value)

    def __delattr__(self, name):
        if self.__dict__.get("_frozen"):
            raise AttributeError(f"ShoulderModel is immutable: cannot delete {name!r}")
        object.__delattr__(self, name)

    # -- construction ----------------------------------------------------------------------
    @classmethod
    def from_config(cls, path=None, *, preset=None, **overrides) -> "ShoulderModel":
        """Model from a model file (or an anatomy file), or from a named preset.

        ``path`` None and ``preset`` None: the default preset. ``preset``: a key of
        :data:`.config.PRESETS` (``"default"``, ``"paper"``); not together with ``path``.
        ``overrides`` are settings by their flat names (see :mod:`.config`), e.g.
        ``body_mass_kg=80, side="left", hand_load_kg=2.0, max_stress=6e5``.
        """
        if preset is not None and path is not None:
            raise ConfigError("give either a model file or a preset, not both")
        path = Path((DEFAULT_MODEL_FILE() if preset is None else preset_file(preset)) if path is None else path)
        head = read_yaml(path, "config file")
        if isinstance(head, dict) and (head.get("schema") == ANATOMY_SCHEMA or "humeral_head" in head):
            # an anatomy file on its own: the default preset's settings, for the side the file describes
            settings, _ = load_model_file(DEFAULT_MODEL_FILE())
            settings, anatomy_ref = dataclasses.replace(settings, side=head.get("side", "right"),
                                                        muscle_set=None).validated(str(path)), path
        else:
            settings, anatomy_ref = load_model_file(path, head)
        settings = settings.with_overrides(source="overrides", **overrides)
        kw = dict(side=settings.side, max_stress=settings.max_stress, geometry_scale=settings.geometry_scale,
                  head_radius=settings.head_radius_m, sex=settings.sex, body_mass=settings.body_mass_kg,
                  arm_length=settings.arm_length_m)
        if settings.muscle_set is not None:
            kw["muscle_set"] = settings.muscle_set
        if isinstance(anatomy_ref, dict):
            anatomy = anatomy_from_dict(anatomy_ref, source=f"{path} (inline anatomy)", **kw)
        else:
            anatomy = load_anatomy(anatomy_ref, **kw)
        settings = dataclasses.replace(settings, muscle_set=getattr(anatomy, "muscle_set", "paper"),
                                       body_mass_kg=anatomy.arm.body_mass, sex=anatomy.arm.sex,
                                       arm_length_m=anatomy.arm.arm_length, max_stress=anatomy.max_stress,
                                       geometry_scale=anatomy.geometry_scale, head_radius_m=anatomy.head_radius)
        return cls(anatomy, settings)

    def with_settings(self, **overrides) -> "ShoulderModel":
        """A new model with some settings changed (the anatomy is re-derived where needed)."""
        s = self.settings.with_overrides(**overrides)
        anatomy_keys = {"side", "max_stress", "geometry_scale", "head_radius_m", "sex", "body_mass_kg", "arm_length_m",
                        "muscle_set"}
        if anatomy_keys & set(overrides):
            raise ConfigError("anatomy-dependent settings ("
                              + ", ".join(sorted(anatomy_keys & set(overrides)))
                              + ") need ShoulderModel.from_config")
        return ShoulderModel(self.anatomy, s)

    # -- helpers for streams ---------------------------------------------------------------
    def warm_up(self) -> float:
        """Run the compiled stages once, so that a stream's first sample does not wait for them.

        numba loads compiled code on a function's first call: about 0.5 s in all from its cache,
        and 20-30 s when it compiles (the first run on a machine, or after a change of the
        code). Solves a few poses one at a time (a stream's form) and as a batch, with this
        model's settings, on states of their own (nothing of a stream's state is touched).
        Returns the seconds it took.
        """
        t0 = time.perf_counter()
        q = np.array([[0.3, 0.4, 0.1], [0.3, 1.3, 0.3], [0.2, 2.2, -0.4], [1.3, 1.6, 0.6], [-0.4, 0.9, -0.2]])
        dif = RotationDifferentiator.from_settings(self.settings)
        for k, qk in enumerate(q):
            self.solve(qk, np.zeros(3), np.zeros(3), hand_load_kg=2.0 * (k % 2))
            dif.update_rows(0.01 * k, yxy_matrix_rows(*qk.tolist()))
        self.solve_batch(np.arange(len(q)) * 0.01, q)
        return time.perf_counter() - t0

    def new_state(self, *, record: bool = False) -> SolverState:
        """A new per-stream :class:`SolverState` (cold warm start) for the solves of one stream."""
        return SolverState(self, record=record)

    @property
    def body_weight(self) -> float:
        """Body weight [N] used for %BW."""
        return self._body_weight

    # -- geometry --------------------------------------------------------------------------
    def origins_scapula(self, R_thorax_scapula, R_thorax_clavicle=None) -> np.ndarray:
        """Muscle origins [m] in the scapula frame at a girdle pose, shape (..., M, 3).

        ``R_thorax_scapula`` (..., 3, 3); ``R_thorax_clavicle`` (..., 3, 3) or None (clavicle at
        rest and the joint centre fixed, as with the 2:1 rhythm). Scapula origins do not depend
        on the pose; thorax and clavicle origins do (see :meth:`_origins_scapula`).
        """
        R_ts = np.asarray(R_thorax_scapula, dtype=float)
        shape = R_ts.shape[:-2]
        if self._all_scapula:
            return np.broadcast_to(self._origins, shape + self._origins.shape).copy()
        Rc = None if R_thorax_clavicle is None else \
            np.broadcast_to(np.asarray(R_thorax_clavicle, float), shape + (3, 3)).reshape(-1, 3, 3)
        o = self._origins_scapula(R_ts.reshape(-1, 3, 3), Rc)
        return o.reshape(shape + (len(self.muscle_names), 3))

    def insertions_at(self, elbow_flexion=None) -> np.ndarray:
        """Muscle insertions [m] in the humerus frame with the elbow flexed, shape (..., M, 3).

        ``elbow_flexion`` [rad]: None or 0, the insertions as given (elbow extended); a float or
        an (N,) array: the forearm lines' insertions i turned about the elbow axis,
        e + R(axis, flexion) (i - e). Lines on the humerus do not move.
        """
        if elbow_flexion is None or not self._forearm or (np.ndim(elbow_flexion) == 0 and elbow_flexion == 0.0):
            return self._insertions if elbow_flexion is None or np.ndim(elbow_flexion) == 0 else \
                np.broadcast_to(self._insertions, np.shape(elbow_flexion) + self._insertions.shape).copy()
        ef = np.asarray(elbow_flexion, dtype=float)
        R = axis_rotation(self._elbow_axis, ef)
        out = np.broadcast_to(self._insertions, ef.shape + self._insertions.shape).copy()
        idx = list(self._forearm)
        e = self._elbow_centre
        turned = e + np.einsum("...ij,mj->...mi", R, self._insertions[idx] - e)
        moved = ef != 0.0
        out[..., idx, :] = np.where(moved[..., None, None], turned, out[..., idx, :])
        return out

    def _paths(self, R_scapula_humerus, R_thorax_scapula=None, R_thorax_clavicle=None,
               elbow_flexion=None) -> MusclePaths:
        """Paths at a glenohumeral orientation; origins at the girdle pose given (default: rest)."""
        o_s = self._origins if R_thorax_scapula is None else self.origins_scapula(R_thorax_scapula, R_thorax_clavicle)
        # origins (scapula frame) into the humerus frame: o_h = R_sh^T o_s
        o_h = np.einsum("...ji,...mj->...mi", R_scapula_humerus, o_s)
        return muscle_paths(o_h, self.insertions_at(elbow_flexion), self.anatomy.head_centre,
                            self.anatomy.head_radius)

    def muscle_paths(self, q_gh, elbow_flexion=None) -> MusclePaths:
        """Muscle paths at glenohumeral angles ``q_gh`` (..., 3) [rad], humerus frame.

        ``elbow_flexion`` [rad] (a float, or one per pose): the forearm lines turn with it.
        """
        q = _as_array(q_gh, "q_gh")
        return self._paths(matrix_from_yxy(q), elbow_flexion=self._elbow_for(q, elbow_flexion))

    def muscle_lengths(self, q_gh, elbow_flexion=None) -> np.ndarray:
        """Path lengths [m], shape (..., 6), at glenohumeral angles ``q_gh``."""
        return self.muscle_paths(q_gh, elbow_flexion).length

    def _elbow_for(self, q, elbow_flexion):
        if elbow_flexion is None:
            return None
        if q.ndim == 1:
            return _elbow(elbow_flexion)
        ef = _elbow(elbow_flexion, q.shape[0]) if q.ndim == 2 else None
        if ef is None:
            raise ValueError(f"elbow_flexion needs angles of shape (3,) or (N, 3), got {q.shape}")
        return ef

    def moment_arms(self, q_gh, elbow_flexion=None) -> np.ndarray:
        """Generalised moment arms [m] about the three glenohumeral coordinates, shape (..., 3, 6).

        Entry (i, j) is -d(length_j)/d(q_i) with the scapula fixed: the moment of muscle j per
        newton (humerus frame) projected on the partial velocity e_i. ``elbow_flexion`` [rad]:
        the forearm lines' insertions turned with it (default: elbow extended).
        """
        q = _as_array(q_gh, "q_gh")
        paths = self._paths(matrix_from_yxy(q), elbow_flexion=self._elbow_for(q, elbow_flexion))
        E = partial_velocities(q)  # columns e_i
        return np.einsum("...ki,...jk->...ij", E, paths.moment)

    # -- solving ---------------------------------------------------------------------------
    def _loads(self, n, hand_load_kg, external_force, external_moment, external_point):
        hl = self.settings.hand_load_kg if hand_load_kg is None else hand_load_kg
        limit = INPUT_LIMITS["hand_load_kg"]
        if n is None and isinstance(hl, (float, int)) and not isinstance(hl, bool):  # one number: checked in floats
            hl = float(hl)
            ok, shown = math.isfinite(hl) and 0.0 <= hl <= limit, hl
        else:
            hl = np.broadcast_to(np.asarray(hl, dtype=float), (n,)) if n is not None else np.asarray(hl, dtype=float)
            ok = np.all(np.isfinite(hl)) and not np.any(hl < 0) and not np.any(hl > limit)
            shown = hl.tolist() if hl.size < 8 else '...'
        if not ok:
            raise ValueError(f"hand_load_kg must be finite, >= 0 and <= {limit:g}, got {shown}")
        F = None if external_force is None else _as_array(external_force, "external_force")
        M = None if external_moment is None else _as_array(external_moment, "external_moment")
        p = self.default_external_point if external_point is None else _as_array(external_point, "external_point")
        return hl, F, M, p

    def solve(self, q, qdot, qddot, *, hand_load_kg=None, external_force=None, external_moment=None,
              external_point=None, elbow_flexion=None, solver_state: SolverState | None = None) -> Result:
        """One sample from humerothoracic angles, rates and accelerations (rad, rad/s, rad/s^2).

        ``hand_load_kg``: mass held in the hand (default: the setting). ``external_force``,
        ``external_moment``: a load on the arm in the humerus frame [N, N m], the force applied
        at ``external_point`` (humerus frame [m], default the hand's centre of mass).
        ``elbow_flexion`` [rad] (one per sample; None: extended): the forearm and hand, the held
        load, the default ``external_point`` and the forearm lines' insertions turn about the
        elbow axis; within :data:`ELBOW_FLEXION_RANGE_DEG`.
        The stability state is the instantaneous one (threshold only); streams add hysteresis.
        ``solver_state``: a :meth:`new_state` carried across calls (None: a new one for this call).
        """
        t0 = time.perf_counter()
        one = _floats3(q, "q"), _floats3(qdot, "qdot"), _floats3(qddot, "qddot")
        if None not in one:  # one sample: the float path the streams use
            st = _call_state(self) if solver_state is None else solver_state
            ef = _elbow(elbow_flexion)
            hl, F, M, p = self._loads(None, hand_load_kg, external_force, external_moment, external_point)
            if external_point is None and ef:
                p = self._elbow_rows(st, ef)[1]
            w, a = yxy_rates_rows(*one)
            return self._solve_rows(st, solver_state is None, t0, yxy_matrix_rows(*one[0]), w, a, one[0], float(hl),
                                    F, M, p, ef)
        q = _as_array(q, "q")
        state = ArmState.from_humerothoracic(q, _as_array(qdot, "qdot"), _as_array(qddot, "qddot"),
                                             self.anatomy.R_thorax_scapula_rest, self.rhythm)
        return self.solve_state(state, hand_load_kg=hand_load_kg, external_force=external_force,
                                external_moment=external_moment, external_point=external_point,
                                elbow_flexion=elbow_flexion, solver_state=solver_state)

    def state_from_rotation(self, R_thorax_humerus, omega_thorax, alpha_thorax, angles=None) -> ArmState:
        """Kinematic state from the arm's orientation and rates (thorax frame), rhythm applied."""
        return ArmState.from_rotation(R_thorax_humerus, omega_thorax, alpha_thorax,
                                      self.anatomy.R_thorax_scapula_rest, self.rhythm, angles)

    def solve_state(self, state: ArmState, *, hand_load_kg=None, external_force=None, external_moment=None,
                    external_point=None, elbow_flexion=None, solver_state: SolverState | None = None) -> Result:
        """One sample (or a batch, leading axis) from a kinematic state (``solver_state`` as in :meth:`solve`)."""
        t0 = time.perf_counter()
        st = _call_state(self) if solver_state is None else solver_state
        _as_array(state.omega, "omega")
        _as_array(state.alpha, "alpha")
        batch = np.ndim(state.omega) == 2
        n = state.omega.shape[0] if batch else None
        ef = _elbow(elbow_flexion, n)
        hl, F, M, p = self._loads(n, hand_load_kg, external_force, external_moment, external_point)
        if external_point is None and ef is not None and np.any(ef != 0.0):
            p = flexed_hand_point(self.anatomy.arm, ef) if batch else self._elbow_rows(st, ef)[1]
            if batch:  # samples at 0: the straight arm's point itself
                p = np.where((ef == 0.0)[:, None], self.default_external_point, p)
        col = (lambda v: tuple(np.asarray(v, float)[:, i][:, None] for i in range(3))) if batch else \
            (lambda v: tuple(np.asarray(v, float).tolist()))
        res = self._kernel(st, MANY if batch else ONE, rows(state.R_thorax_humerus, batch),
                           rows(state.R_thorax_scapula, batch),
                           col(state.omega), col(state.alpha), np.asarray(state.humerothoracic, float),
                           hl[:, None] if batch else float(hl),
                           None if F is None else (col(np.broadcast_to(F, (n, 3))) if batch else tuple(F.tolist())),
                           None if M is None else (col(np.broadcast_to(M, (n, 3))) if batch else tuple(M.tolist())),
                           col(np.broadcast_to(p, (n, 3))) if batch and np.ndim(p) == 2 else
                           tuple(np.asarray(p, float).tolist()), ef)
        if solver_state is None:
            _release_state(self, st)
        dt = time.perf_counter() - t0
        res.compute_time = np.full(n, dt / n) if batch else np.float64(dt)
        return res

    def solve_rotation(self, R_thorax_humerus, omega_thorax, alpha_thorax, angles, *, hand_load_kg=0.0,
                       external_force=None, external_moment=None, external_point=None,
                       elbow_flexion=None, solver_state: SolverState | None = None) -> Result:
        """One sample from the arm's orientation and rates in the thorax frame (rhythm applied).

        The fast entry point of streams: ``R_thorax_humerus`` (3, 3), ``omega_thorax``,
        ``alpha_thorax`` (3,), ``angles`` the humerothoracic angles reported (3,). Inputs are
        trusted (the stream validates them), except ``elbow_flexion`` [rad] (None: extended),
        checked against :data:`ELBOW_FLEXION_RANGE_DEG`. ``solver_state``: the stream's
        :meth:`new_state` (None: a new one for this call).
        """
        t0 = time.perf_counter()
        st = _call_state(self) if solver_state is None else solver_state
        ef = None if elbow_flexion is None else _elbow(elbow_flexion)
        R = R_thorax_humerus if type(R_thorax_humerus) is tuple else rows(R_thorax_humerus, False)
        if external_point is None:
            p = self._default_point_rows if not ef else self._elbow_rows(st, ef)[1]
        else:
            p = tuple(float(x) for x in external_point)
        return self._solve_rows(st, solver_state is None, t0, R, mtv(R, tuple(omega_thorax)),
                                mtv(R, tuple(alpha_thorax)), angles, float(hand_load_kg), external_force,
                                external_moment, p, ef)

    def _solve_rows(self, st, own_state, t0, R, w, a, angles, hl, F, M, p, ef) -> Result:
        """One sample through the float kernel: R_thorax_humerus as rows, the arm's angular velocity
        and acceleration in the humerus frame, the rhythm applied by the kernel."""
        res = self._kernel(st, ONE, R, None, w, a, np.asarray(angles, float), hl,
                           None if F is None else tuple(float(x) for x in F),
                           None if M is None else tuple(float(x) for x in M),
                           p if type(p) is tuple else tuple(float(x) for x in p), ef)
        if own_state:
            _release_state(self, st)
        res.compute_time = np.float64(time.perf_counter() - t0)
        return res

    def solve_batch(self, t, q, qdot=None, *, zero_phase=False, scapula=None, hand_load_kg=None,
                    external_force=None, external_moment=None, external_point=None,
                    elbow_flexion=None, solver_state: SolverState | None = None) -> Result:
        """A whole motion: samples at times ``t`` (N,) [s] with angles ``q`` (N, 3) [rad].

        Rates come from the rotations with the same causal estimator the live node uses
        (:class:`.differentiation.RotationDifferentiator`), or, with ``zero_phase=True``, from
        the zero-phase offline estimator. ``qdot`` (N, 3), the angle rates, gives the angular
        velocity exactly (as JointState.velocity does live). With ``scapula`` (N, 3, 3), the
        measured R_thorax_scapula, ``q`` holds glenohumeral angles instead (no rhythm). The
        stability state includes the hysteresis along the motion. ``elbow_flexion`` (N,) [rad]:
        the elbow angle per sample (None: extended), as in :meth:`solve`; ``solver_state`` too.
        """
        t0 = time.perf_counter()
        t = np.asarray(t, dtype=float)
        q = _as_array(q, "q")
        if t.ndim != 1 or q.ndim != 2 or len(t) != len(q):
            raise ValueError(f"t must be (N,) and q (N, 3) with the same N, got {t.shape} and {q.shape}")
        if elbow_flexion is not None and np.shape(elbow_flexion) != (len(t),):
            raise ValueError(f"elbow_flexion must have shape ({len(t)},) [rad], got {np.shape(elbow_flexion)}")
        _elbow(elbow_flexion, len(t))
        if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
            raise ValueError("t must be finite and strictly increasing")
        if scapula is not None:
            Rs = _as_array(scapula, "scapula", (3, 3))
            if qdot is not None:
                raise ValueError("qdot cannot be combined with scapula: rates come from the rotations")
            R = Rs @ matrix_from_yxy(q)
        else:
            R = matrix_from_yxy(q)
        w_meas = None
        if qdot is not None:
            w_meas = np.einsum("nij,nj->ni", R, angular_velocity_from_yxy(q, _as_array(qdot, "qdot")))
        if zero_phase:
            w, a = zero_phase_rates(t, R, self.settings.cutoff_hz, w_meas)
        else:
            dif = RotationDifferentiator.from_settings(self.settings)
            Rl, tl = [tuple(map(tuple, r)) for r in R.tolist()], t.tolist()
            wl = [None] * len(tl) if w_meas is None else w_meas.tolist()
            rates = [dif.update_rows(tk, Rk, wk) for tk, Rk, wk in zip(tl, Rl, wl)]
            w = np.array([r[0] for r in rates])
            a = np.array([r[1] for r in rates])
        Rt = np.swapaxes(R, -1, -2)
        w_h = np.einsum("nij,nj->ni", Rt, w)
        a_h = np.einsum("nij,nj->ni", Rt, a)
        if scapula is not None:
            state = ArmState(R, Rs, w_h, a_h, yxy_from_matrix(R))
        else:
            Rs, Rc = girdle_of(self.rhythm, self.anatomy.R_thorax_scapula_rest, R, yxy_from_matrix(R)[..., 1])
            state = ArmState(R, Rs, w_h, a_h, q, Rc)
        res = self.solve_state(state, hand_load_kg=hand_load_kg, external_force=external_force,
                               external_moment=external_moment, external_point=external_point,
                               elbow_flexion=elbow_flexion, solver_state=solver_state)
        mon = StabilityMonitor.from_settings(self.settings)
        res.state = np.array([mon.update(bool(v), float(m)) for v, m in zip(*monitored(self.settings, res))],
                             dtype=np.int64)
        res.compute_time = np.full(len(t), (time.perf_counter() - t0) / len(t))
        return res

    # -- the physics: one implementation for one sample or many --------------------------------
    #
    # Each stage below is written once over a form ``f`` (:mod:`.forms`): ``f.m`` gives the
    # elementary functions of a sample's numbers (floats for one sample, (N, 1) columns for N),
    # and the form's methods map per-muscle expressions over the muscles and combine them.
    def _kernel(self, st, f, R_th, R_ts, w, al, q_ht, hl, F_e, M_e, p_e, ef=None) -> Result:
        """Everything after the kinematic state, in named stages: the girdle and joint rotations,
        the muscle paths, the inverse dynamics, the load sharing (with the mode, the stability
        demand and the capacity), the resultants, the stability measures.

        ``st``: the :class:`SolverState`; ``f``: the form (:data:`.forms.ONE`, :data:`.forms.MANY`).
        ``R_th``: R_thorax_humerus (rows); ``R_ts``: the tracked R_thorax_scapula, or None for the
        rhythm's; ``w``, ``al``: the arm's angular velocity and acceleration (humerus frame);
        ``q_ht``: the humerothoracic angles reported; ``hl``: hand load [kg]; ``F_e``, ``M_e`` (or
        None), ``p_e``: the external load and its point (humerus frame); ``ef``: the elbow
        flexion [rad] or None.
        """
        joint = self._stage_girdle(f, R_th, R_ts)
        paths = self._stage_paths(st, f, joint, ef)
        D, f0 = self._stage_dynamics(st, f, R_th, w, al, hl, F_e, M_e, p_e, ef)
        share = self._stage_load_sharing(st, f, joint, paths, D, f0)
        return self._stage_results(f, joint, paths, share, f0, w, al, D, q_ht, hl)

    def _stage_girdle(self, f, R_th, R_ts) -> "_Joint":
        """Kinematics: R_thorax_scapula (the rhythm's, or the tracked one) and R_thorax_clavicle
        (None: at rest), then the glenohumeral rotations R_scapula_humerus and R_glenoid_humerus."""
        if R_ts is None:
            R_ts, R_tc = self._girdle_rhythm.girdle_rows(R_th, f.m)
        else:  # tracked scapula: the clavicle follows the rhythm's rule
            R_tc = self._girdle_rhythm.clavicle_for_tracked_scapula_rows(R_th, R_ts, f.m)
        R_sh = mtm(R_ts, R_th)
        return _Joint(R_ts, R_tc, R_sh, mtm(self._R_sg_rows, R_sh))

    def _stage_paths(self, st, f, j: "_Joint", ef) -> "_Paths":
        """Muscle paths over the head sphere, humerus frame [m] (:func:`.compiled.kernel_paths`),
        from the origins in the scapula frame (those on the thorax and clavicle moved with the
        girdle, :meth:`_origins_scapula`): lengths, wrapping, the unit lines of action d on the
        humerus in the glenoid frame with their anterior and superior angles, the moments r x d
        about the joint centre (humerus frame), A = (r x d) F_max [N m] (the moment balance
        A a = D) and C = d F_max [N] (glenoid frame: the contact force's muscle part)."""
        if self._all_scapula:
            origins = self._origins_of_form[f.batch]
        else:  # thorax and clavicle origins move with the girdle
            origins = self._origins_scapula(f.as_matrices(j.R_ts), None if j.R_tc is None else f.as_matrices(j.R_tc))
        return _Paths(*f.paths(j.R_sh, j.R_gh, origins, self._insertions_for(st, f, ef), self._centre_a,
                               self._radius, self.max_forces))

    def _stage_dynamics(self, st, f, R_th, w, al, hl, F_e, M_e, p_e, ef):
        """Inverse dynamics, humerus frame: the moment D [N m] the muscles must supply about the
        joint centre, and the force f0 [N] on the joint that the muscles do not carry."""
        g = mtv(R_th, self._g_c)
        mp = self._mass_properties(st, f, hl, ef)
        return required_moment(mp, w, al, g, F_e, M_e, p_e), force_offset(mp, w, al, g, F_e)

    def _stage_load_sharing(self, st, f, j: "_Joint", p: "_Paths", D, f0) -> "_Sharing":
        """Load sharing: the activations a = F / F_max with A a = D of the paper's minimum squared
        stress (:meth:`SolverState.share`), then the load-sharing mode and the stability demand
        (:meth:`_region_stage`) and the anterior capacity used (:meth:`_capacity_stage`), each
        with its QP solves counted. Where the mode, the demand or the capacity need the contact
        force, it is C a + f0g in the glenoid frame, C = d F_max."""
        act, status, resid, qps = st.share(p.A, D)
        feas, demand, capacity, cap_feas = f.nothing_more(act.shape[:-1])
        if self._needs_region or self._with_capacity:
            C = p.C
            f0g, A, Dv = f.array(mv(j.R_gh, f0)), f.array(p.A), f.array(D)
            if self._needs_region:
                act, feas, demand, resid, extra = self._region_stage(st, f, act, status, resid, A, Dv, C, f0g)
                qps = qps + extra
            if self._with_capacity:
                fib = None if self._fibres is None else self._fibres.factors_rows(f.lead(p.length), p.R_sh)
                capacity, cap_feas, extra = self._capacity_stage(st, A, Dv, C, f0g, fib)
                qps = qps + extra
        return _Sharing(act, status, resid, qps, feas, demand, capacity, cap_feas)

    def _stage_results(self, f, j: "_Joint", p: "_Paths", s: "_Sharing", f0, w, al, D, q_ht, hl) -> Result:
        """The resultants, then the stability measures, in one compiled call
        (:func:`.compiled.kernel_results`).

        Resultants: the muscle forces F = a F_max [N]; the resultant force and moment (about the
        joint centre) of each muscle group, glenoid frame; the contact force f = sum F d + f0
        (glenoid frame), the force of the humerus on the glenoid.

        Measures (glenoid frame): the loci of the contact force, the rotator cuff, the deltoid
        and each group on the glenoid [m]; the force's anterior and superior angles and the
        anterior margin [rad]; inside the stability region; a valid estimate (balanced, and the
        head pressed into the glenoid by at least the least compression, not merely hanging from
        it); the instantaneous state: with the capacity measure, unstable when the capacity used
        exceeds its threshold (judged even unbalanced); otherwise, in the constrained mode, when
        the region cannot be reached, and else when the margin is below its threshold; unknown
        when not judged. Then every number of the sample(s) gathered in one row, checked finite
        at once, the fields views of it.
        """
        act = f.lead(s.act)
        N, G = act.shape[0], len(self.group_names)
        rows_, flags = np.empty((N, self._layout[-1][1])), np.empty((N, 7), dtype=bool)
        gvalid, state = np.empty((N, G), dtype=bool), np.empty(N, dtype=np.int64)
        kernel_results(act, f.vector_rows(w, al, D, f0),
                       f.scalar_rows(s.status, s.resid, s.feasible, s.demand, s.capacity), p.dg, p.mom, p.R_sh,
                       p.R_gh, f.lead(p.length), p.ap, p.si, self.max_forces, self._group_of_a, G, self._measure_kf,
                       self._measure_ki, rows_, flags, gvalid, state)
        v, (cv, rv, dv, inside, valid, finite, saturated), gvalid, state = f.fields(rows_, self._slices, flags, gvalid,
                                                                                     state)
        mag_, ap_, si_, margin_, resid_, _, _, _, cap_ = f.columns(v[12])
        dem = s.demand
        n_mus = len(self.muscle_names)
        lead = s.act.shape[:-1]
        forces = v[13]
        return Result(
            humerothoracic=q_ht, glenohumeral=v[0], omega=v[1], alpha=v[2], hand_load_kg=f.field(hl),
            required_moment=v[3], muscle_forces=forces, muscle_stresses=forces / self._pcsa, activations=s.act,
            muscle_lengths=v[14], muscle_wrapped=p.wrapped, muscle_directions=v[17].reshape(lead + (n_mus, 3)),
            muscle_anterior_angles=v[15], muscle_superior_angles=v[16], status=s.status, moment_residual=resid_,
            saturated=saturated, qp_solves=s.qp_solves, contact_force=v[4],
            contact_force_magnitude=mag_, contact_force_bw=mag_ / self._body_weight,
            contact_locus_valid=cv, contact_locus=v[9], anterior_angle=ap_, superior_angle=si_,
            anterior_margin=margin_, inside_region=inside, rotator_cuff_force=v[5],
            rotator_cuff_moment=v[6], rotator_cuff_locus_valid=rv, rotator_cuff_locus=v[10],
            deltoid_force=v[7], deltoid_moment=v[8], deltoid_locus_valid=dv, deltoid_locus=v[11],
            stability_demand=dem[..., 0], stability_demand_cuff=dem[..., 1], stability_demand_deltoid=dem[..., 2],
            group_forces=v[18].reshape(lead + (G, 3)), group_moments=v[19].reshape(lead + (G, 3)),
            group_locus_valid=gvalid, group_locus=v[20].reshape(lead + (G, 2)),
            anterior_capacity=cap_, anterior_capacity_feasible=s.capacity_feasible[()],
            stability_feasible=s.feasible[()], valid=valid, state=state,
            finite=finite, compute_time=0.0)

    def _region_stage(self, st, f, act, status, resid, A, D, C, f0g):
        """The load-sharing mode and the stability demand, for the sample(s) of form ``f``.

        ``act``, ``status``, ``resid``: the paper solution; ``A`` (..., 3, M), ``D``, ``f0g``
        (..., 3), ``C`` (..., 3, M). A sample whose balance is impossible (status beyond BOUNDED)
        cannot be kept inside; one whose paper solution f = C a + f0g already satisfies the
        region polygon, G f >= -tol (body weights), needs nothing more; the others go through
        :meth:`_region_solve` with the polygon in normalised forces, H a >= h, H = G C / BW,
        h = -G f0g / BW. Returns (activations, region feasible, (demand, cuff share, deltoid
        share) [Pa^2], moment residual, extra solves) of the samples' shape.
        """
        if st.record is not None:
            st.record.region.append((f, *(np.copy(x) for x in (act, status, resid, A, D, C, f0g))))
        act_, C_ = f.lead(act), f.lead(C)
        (N, M), P = act_.shape, self._G.shape[0]
        rows_ = np.empty(N, dtype=bool), np.zeros((N, P, M)), np.zeros((N, P))
        region_rows(act_, f.lead(np.asarray(status)), C_, f.lead(f0g), self._G, self._tol_feasible * self._body_weight,
                    self._body_weight, int(SolveStatus.BOUNDED), *rows_)
        todo, H, h = f.outside_region(rows_)
        if f.batch and len(todo) and self._mode != "penalty":
            return self._region_in_order(st, todo, act, status, resid, A, D, H, h)
        return f.solve_each(self._region_solve, st, todo, act, status, resid, A, D, H, h)

    def _region_in_order(self, st, todo, act, status, resid, A, D, H, h):
        """:meth:`_region_stage` of a batch in the constrained mode or for the demand: the
        samples ``todo`` in order, as a stream solves them, in compiled runs
        (:func:`.compiled.region_in_order`: the exact search from the last working set, the
        demand, the residual); a sample the search does not solve goes through
        :meth:`_region_solve` (DAQP) between two runs, with the working set as it stands there.
        The same five outputs as ``forms.solve_each``."""
        K, M, P = len(todo), act.shape[-1], H.shape[1]
        feasible = status <= SolveStatus.BOUNDED
        demand = np.zeros((len(act), 3))
        extra = np.zeros(len(act), dtype=np.int64)
        act, resid = act.copy(), np.array(resid, dtype=float)
        a_run, dem_run, res_run = np.empty((K, M)), np.empty((K, 3)), np.empty(K)
        solved = np.ones(K, dtype=bool)
        ws = np.zeros((3, max(M, P)), dtype=bool)

        def put(value):
            ws[0, :M], ws[1, :M], ws[2, :P] = value

        put(st.region.working_set)
        todo = np.asarray(todo, dtype=np.int64)
        A, D = np.ascontiguousarray(A), np.ascontiguousarray(D)
        k2 = self.anatomy.max_stress ** 2
        i = 0
        while True:
            i = region_in_order(A, D, H, h, todo, act, k2, *self._demand_idx, ws, st.region.tol_feasible, KKT_SLACK,
                                REGION_SEARCH_STEPS, i, a_run, dem_run, res_run)
            if i == K:
                break
            k = todo[i]
            st.region.working_set = (ws[0, :M], ws[1, :M], ws[2, :P])
            act[k], feasible[k], demand[k], resid[k], extra[k] = self._region_solve(st, act[k], resid[k], A[k], D[k],
                                                                                   H[i], h[i])
            put(st.region.working_set)
            solved[i] = False
            i += 1
        st.region.working_set = (ws[0, :M], ws[1, :M], ws[2, :P])
        idx = todo[solved]
        feasible[idx], demand[idx] = True, dem_run[solved]
        if self._mode == "constrained":
            act[idx], resid[idx] = a_run[solved], res_run[solved]
        return act, feasible, demand, resid, extra

    def _region_solve(self, st, act, resid, A, D, H, h):
        """The mode's solution and the demand for a paper solution ``act`` outside the region.

        ``H a >= h`` is the region polygon in normalised forces (see RegionLoadSharing).
        Returns (activations, feasible, demand, moment residual, extra solves) of the sample, as
        :meth:`_region_stage` does for each.
        """
        solves = 0
        cons = None
        if self._mode == "constrained" or self.settings.stability_demand:
            cons = st.region.constrained(A, D, H, h)
            solves += cons.qp_solves
        if self._mode == "penalty" and self.settings.penalty_weight == 0.0:
            chosen = None  # no cost on the violation: the paper solution
        elif self._mode == "penalty":
            chosen = st.region.penalty(A, D, H, h)
            solves += chosen.qp_solves
        else:
            chosen = cons
        if cons is not None and cons.a is not None:
            demand = region_demand(cons.a, act, self.anatomy.max_stress ** 2, *self._demand_idx)
            feasible = cons.feasible
        else:
            demand, feasible = (0.0, 0.0, 0.0), chosen is not None and chosen.feasible
        if self._mode == "paper" or chosen is None or chosen.a is None:
            return act, feasible, demand, resid, solves
        return chosen.a, feasible, demand, residual(A, chosen.a, D), solves

    def _mass_properties(self, st, f, hl, ef=None):
        """Mass properties of the arm with a load ``hl`` in the hand and the elbow at ``ef``.

        No elbow angle (None) is the straight arm, as is 0. One sample's value (form ``f``) is
        kept in the solver state ``st`` for the stream's next sample with the same (load, elbow
        angle).
        """
        if f.batch:
            return mass_properties(self.anatomy.arm, hl) if ef is None else \
                mass_properties(self.anatomy.arm, hl, ef)
        key = hl if not ef else (hl, ef)
        if key != st.mp_cache[0]:
            st.mp_cache = (key, mass_properties(self.anatomy.arm, hl) if not ef else
                           self._flexed_arm.properties(hl, ef))
        return st.mp_cache[1]

    def _insertions_for(self, st, f, ef):
        """The insertions (humerus frame) in the form's kind: the anatomy's, or with the forearm
        lines turned about the elbow at ``ef`` [rad] (one sample: kept in the state ``st``; a
        batch: (N,))."""
        if not f.batch:
            return self._insertions if not ef else self._elbow_rows(st, ef)[0]
        if ef is not None and self._forearm and np.any(ef != 0.0):
            flexed = self.insertions_at(ef)
            return tuple(np.ascontiguousarray(flexed[..., k]) for k in range(3))
        return self._insertion_c

    def _elbow_rows(self, st, ef: float):
        """(insertion rows, hand point) with the elbow at ``ef`` [rad], one sample (cached in the state ``st``)."""
        if ef != st.elbow_cache[0]:
            rows_ = self._insertion_rows
            if self._forearm:
                R = self._flexed_arm.rotation(ef)  # the arm's elbow axis is the anatomy's
                rows_ = list(rows_)
                for j, rel in self._forearm_rel:
                    rows_[j] = tuple((self._elbow_centre + R @ rel).tolist())
            st.elbow_cache = (ef, rows_, tuple(self._flexed_arm.hand_point(ef).tolist()))
        return st.elbow_cache[1], st.elbow_cache[2]

    # -- shoulder girdle: where the origins are, per sample ----------------------------------
    def _girdle_setup(self, anatomy, settings):
        """Constants of the girdle kinematics: rhythm, origin bodies and the girdle geometry."""
        n = len(self.muscle_names)
        self._bodies = tuple(getattr(anatomy, "origin_bodies", ("scapula",) * n))
        self._origins_body = np.asarray(getattr(anatomy, "origins_body", anatomy.origins), dtype=float)
        self._girdle = getattr(anatomy, "girdle", None)
        if self._girdle is None and any(b != "scapula" for b in self._bodies):
            raise ConfigError(f"anatomy {anatomy.name!r} has origins on the thorax or clavicle but no girdle geometry")
        self._all_scapula = all(b == "scapula" for b in self._bodies)
        # without girdle geometry every origin is on the scapula and the clavicle plays no part
        R_tc_rest = np.eye(3) if self._girdle is None else self._girdle.R_thorax_clavicle_rest
        #: the rhythm in component form, for the kernel (the 2:1 rhythm is bit-identical to Rhythm)
        self._girdle_rhythm = rhythm_from_settings(settings.rhythm_model, anatomy.R_thorax_scapula_rest, R_tc_rest,
                                                   ratio=settings.rhythm_ratio,
                                                   onset_rad=math.radians(settings.rhythm_onset_deg))
        if settings.rhythm_model != "inman_2to1":
            self.rhythm = self._girdle_rhythm
        if self._girdle is not None:
            self._R_tc_rest = rows(self._girdle.R_thorax_clavicle_rest, False)
            ac_c, ac_s, k = _centre_constants(self._girdle, anatomy.R_thorax_scapula_rest)
            #: the SC joint, the AC joint in the clavicle and scapula frames, the rest offset
            #: (.compiled.girdle_origins)
            self._girdle_consts = tuple(np.array(v, dtype=float) for v in (self._girdle.sc_joint, ac_c, ac_s, k))
        self._body_code = np.array([("scapula", "thorax", "clavicle").index(b) for b in self._bodies], dtype=np.int64)
        self._origins_body = np.ascontiguousarray(self._origins_body)

    def _origins_scapula(self, R_ts, R_tc):
        """Muscle origins in the scapula frame at these girdle poses, (N, M, 3)
        (:func:`.compiled.girdle_origins`): scapula origins are fixed; thorax origins o
        (relative to the rest joint centre): R_ts^T (o - c); clavicle origins o (relative to the
        SC joint): R_ts^T (sc + R_tc o - c), c the joint centre's displacement. ``R_ts``,
        ``R_tc`` (N, 3, 3) arrays; ``R_tc`` None: the clavicle at rest, the centre fixed."""
        moving = R_tc is not None
        if not moving:
            R_tc = np.broadcast_to(self._girdle.R_thorax_clavicle_rest, R_ts.shape)
        return girdle_origins(np.ascontiguousarray(R_ts), np.ascontiguousarray(R_tc), moving, self._body_code,
                              self._origins_body, *self._girdle_consts)

    # -- anterior stability capacity ----------------------------------------------------------
    def _capacity_setup(self, n):
        """The capacity problem (see :meth:`_capacity_stage`): constants here; the arrays written
        per sample are the state's copies."""
        bsa_a = math.tan(self._bsa["anterior"])
        nv = n + 1
        self._cap_H = np.diag(np.r_[np.full(n, CAPACITY_EPS), 1.0])
        self._cap_f = np.zeros(nv)
        self._cap_A = np.zeros((3 + n + 2, nv))
        self._cap_A[3:3 + n, :n] = np.eye(n)
        self._cap_A[3:3 + n, n] = -1.0
        self._cap_bu = np.r_[np.full(n, 1e30), CAPACITY_MAX, np.zeros(3), np.zeros(n), 1e30, 1e30]
        self._cap_bl = np.r_[np.zeros(n), 0.0, np.zeros(3), np.full(n, -1e30), 0.0, 0.0]
        self._cap_sense = np.r_[np.zeros(nv), np.full(3, 5), np.zeros(n + 2)].astype(np.int32)
        # the anterior-limit and compression rows, per body weight: K C (muscles) and f0 K' + k0 (bounds)
        bw = self._body_weight
        self._cap_rows = np.array([[-1.0, 0.0, -bsa_a], [0.0, 0.0, -1.0]]) / bw
        self._cap_bounds = np.array([[1.0, 0.0], [0.0, 0.0], [bsa_a, 1.0]]) / bw
        self._cap_bounds0 = np.array([0.0, self._min_compression / bw])
        self._cap_params = np.array([CAPACITY_MAX, CAPACITY_EPS, CAPACITY_TOL, KKT_SLACK, REGION_SEARCH_STEPS,
                                     CAPACITY_DUAL_STEPS])

    def _capacity_stage(self, st, A, D, C, f0g, fibres=None):
        """Anterior stability capacity used: (fraction, feasible, solves), of the samples' shape.

        One sample (A, C (3, n), D, f0g (3,), fibres (1, n) each) or many (a leading sample axis
        on all), in order, in one compiled call (:func:`.compiled.capacity_used`).

        ``fibres``: (active factors, passive forces p as fractions of the maximal forces) of the
        muscles at their current lengths, (N, n) each, N = 1 for one sample
        (:meth:`.fibres.MuscleFibres.factors_rows`), given with the
        setting muscle_force_length: each column of A and C is then scaled by the active factor and
        the passive forces move to the known side: A a = D - A p, f = C a + (f0 + C p).

        The least s such that forces 0 <= F_j <= s F_max,j balance the arm (A a = D) and keep
        the contact force f = C a + f0 compressive by at least the valid-estimate minimum and
        inside the anterior limit of the stability region (anterior angle <= the anterior
        balance stability angle: f_x <= tan(bsa_a) (-f_z)). s <= 1 means the muscles can do it
        within their maximal forces. Solved as the strictly convex QP min s^2 + eps |a|^2: the
        exact active-set search from the last sample's working set, else the dual active-set
        method from a cold start and the search from its answer, so the unique optimum computed
        on its own working set; DAQP (:meth:`_capacity_solve`, the one QP solver call counted)
        only where neither ends. s is clipped at CAPACITY_MAX, which is also the answer when no
        forces at all can do it.
        """
        lead = A.shape[:-2]
        st.cap_last = (A, D, C, f0g, fibres)
        fa, fp = (None, None) if fibres is None else fibres
        if not lead:  # one sample: the state's work arrays
            out, status = st.cap_out, st.cap_status
            capacity_used(A[None], D[None], C[None], f0g[None], fa, fp, self._cap_rows, self._cap_bounds,
                          self._cap_bounds0, self._cap_params, st.cap_set, out, status)
            s, solves = self._capacity_solve(st, A, D, C, f0g, fibres) if status[0] == 2 else (float(out[0]), 0)
            return s, np.bool_(s <= 1.0), solves
        k = int(np.prod(lead))
        A, D, C, f0g, fa, fp = (None if x is None else np.ascontiguousarray(x).reshape((k,) + x.shape[len(lead):])
                                for x in (A, D, C, f0g, fa, fp))
        out, status = np.empty(k), np.empty(k, dtype=np.int64)
        capacity_used(A, D, C, f0g, fa, fp, self._cap_rows, self._cap_bounds, self._cap_bounds0, self._cap_params,
                      st.cap_set, out, status)
        solves = np.zeros(k, dtype=np.int64)
        for i in np.flatnonzero(status == 2):  # DAQP where the compiled solves did not end
            out[i], solves[i] = self._capacity_solve(st, A[i], D[i], C[i], f0g[i],
                                                     None if fa is None else (fa[i:i + 1], fp[i:i + 1]))
        frac = out.reshape(lead)
        return frac, frac <= 1.0, solves.reshape(lead)

    def _capacity_fill(self, Ac, bu, bl, A, D, C, f0g, fibres):
        """Write the sample-dependent rows and bounds of the capacity problem into ``Ac``, ``bu``,
        ``bl``: one sample (A, C (3, n), D, f0g (3,)) or many (a leading sample axis on all,
        fibres included); the rest of the arrays is the set-up's (:meth:`_capacity_setup`).
        Compiled (:func:`.compiled.capacity_fill`): the anterior limit (-t C_z - C_x) a >=
        f0_x + t f0_z and the compression -C_z a >= f0_z + min, per body weight (t the tangent
        of the anterior balance stability angle)."""
        one = A.ndim == 2
        lead = (lambda x: x[None]) if one else (lambda x: x)  # noqa: E731
        fa, fp = (None, None) if fibres is None else fibres
        capacity_fill(lead(A), lead(D), lead(C), lead(f0g), fa, fp, self._cap_rows, self._cap_bounds, self._cap_bounds0,
                      lead(Ac), lead(bu), lead(bl))

    def _capacity_solve(self, st, A, D, C, f0g, fibres):
        """The capacity used of one sample by DAQP, and the QP solver calls (1): the problem
        written into the state's work arrays (:meth:`_capacity_fill`), s clipped to
        [0, CAPACITY_MAX], which is also the answer when no forces can do it."""
        Ac, bu, bl = st.cap_A, st.cap_bu, st.cap_bl
        self._capacity_fill(Ac, bu, bl, A, D, C, f0g, fibres)
        n = Ac.shape[-1] - 1
        x, _, flag, _ = st.region._daqp.solve(self._cap_H, self._cap_f, Ac, bu, bl, self._cap_sense)
        if flag == 1 and math.isfinite(x[n]):
            return min(max(float(x[n]), 0.0), CAPACITY_MAX), 1
        return CAPACITY_MAX, 1
