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
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from .anatomy import SCHEMA as ANATOMY_SCHEMA
from .anatomy import DELTOID, MUSCLE_NAMES, ROTATOR_CUFF, Anatomy, anatomy_from_dict, load_anatomy
from .config import DEFAULT_MODEL_FILE, Settings, load_model_file
from .differentiation import RotationDifferentiator, zero_phase_rates
from .dynamics import contact_force, mass_properties, required_moment
from .kinematics import ArmState, Rhythm
from .loadsharing import LoadSharingSolver, SolveStatus
from .rotations import angular_velocity_from_yxy, matrix_from_yxy, partial_velocities, yxy_from_matrix
from .stability import StabilityMonitor, StabilityState, force_angles, inside_region, instantaneous_state, locus
from .validation import ConfigError
from .wrapping import MusclePaths, muscle_paths

__all__ = ["ShoulderModel", "Result"]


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
    muscle_forces: np.ndarray  # (6,) N
    muscle_stresses: np.ndarray  # (6,) Pa
    activations: np.ndarray  # (6,) F / F_max
    muscle_lengths: np.ndarray  # (6,) m
    muscle_wrapped: np.ndarray  # (6,) bool
    muscle_directions: np.ndarray  # (6, 3) unit line of action on the humerus, glenoid frame
    muscle_anterior_angles: np.ndarray  # (6,) rad
    muscle_superior_angles: np.ndarray  # (6,) rad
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
    valid: np.ndarray  # () bool: balanced solve and compressive contact force
    state: np.ndarray  # () StabilityState value (with hysteresis in streams and batches)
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


def _as_array(x, name, shape_tail=(3,)):
    a = np.asarray(x, dtype=float)
    if a.shape[a.ndim - len(shape_tail):] != shape_tail:
        raise ValueError(f"{name} must have shape (..., {', '.join(map(str, shape_tail))}), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite, got {a.tolist() if a.size <= 12 else 'non-finite values'}")
    return a


class ShoulderModel:
    """The glenohumeral model with a fixed anatomy and settings.

    Build it with :meth:`from_config`. It keeps one OSQP problem set up for the whole life of
    the object (warm started from sample to sample); it is not thread-safe.
    """

    def __init__(self, anatomy: Anatomy, settings: Settings):
        self.anatomy = anatomy
        self.settings = settings
        self.rhythm = Rhythm(settings.rhythm_ratio, math.radians(settings.rhythm_onset_deg))
        self.muscle_names = MUSCLE_NAMES
        self.max_forces = anatomy.max_forces
        self._origins = anatomy.origins
        self._insertions = anatomy.insertions
        self._R_sg = anatomy.glenoid.R_scapula_glenoid
        self._R_gs = self._R_sg.T
        self._bsa = anatomy.glenoid.balance_stability_angles
        self._g_thorax = settings.gravity_thorax
        self._body_weight = anatomy.arm.body_mass * settings.gravity_mps2 if settings.gravity_mps2 > 0 else \
            anatomy.arm.body_mass * 9.80665
        self._solver = LoadSharingSolver(len(MUSCLE_NAMES))
        self.default_external_point = anatomy.arm.hand_point.copy()

    # -- construction ----------------------------------------------------------------------
    @classmethod
    def from_config(cls, path=None, **overrides) -> "ShoulderModel":
        """Model from a model file (or an anatomy file), the default when ``path`` is None.

        ``overrides`` are settings by their flat names (see :mod:`.config`), e.g.
        ``body_mass_kg=80, side="left", hand_load_kg=2.0, max_stress=6e5``.
        """
        path = Path(DEFAULT_MODEL_FILE() if path is None else path)
        try:
            head = yaml.safe_load(path.read_text())
        except OSError as err:
            raise ConfigError(f"cannot read config file {path}: {err.strerror or err}") from err
        except yaml.YAMLError as err:
            raise ConfigError(f"config file {path} is not valid YAML: {err}") from err
        if isinstance(head, dict) and (head.get("schema") == ANATOMY_SCHEMA or "humeral_head" in head):
            # an anatomy file on its own: default settings
            settings, anatomy_ref = Settings(side=head.get("side", "right")).validated(str(path)), path
        else:
            settings, anatomy_ref = load_model_file(path)
        settings = settings.with_overrides(source="overrides", **overrides)
        kw = dict(side=settings.side, max_stress=settings.max_stress, geometry_scale=settings.geometry_scale,
                  head_radius=settings.head_radius_m, sex=settings.sex, body_mass=settings.body_mass_kg,
                  arm_length=settings.arm_length_m)
        if isinstance(anatomy_ref, dict):
            anatomy = anatomy_from_dict(anatomy_ref, source=f"{path} (inline anatomy)", **kw)
        else:
            anatomy = load_anatomy(anatomy_ref, **kw)
        settings = dataclasses.replace(settings, body_mass_kg=anatomy.arm.body_mass, sex=anatomy.arm.sex,
                                       arm_length_m=anatomy.arm.arm_length, max_stress=anatomy.max_stress,
                                       geometry_scale=anatomy.geometry_scale, head_radius_m=anatomy.head_radius)
        return cls(anatomy, settings)

    def with_settings(self, **overrides) -> "ShoulderModel":
        """A new model with some settings changed (the anatomy is re-derived where needed)."""
        s = self.settings.with_overrides(**overrides)
        anatomy_keys = {"side", "max_stress", "geometry_scale", "head_radius_m", "sex", "body_mass_kg", "arm_length_m"}
        if anatomy_keys & set(overrides):
            raise ConfigError("anatomy-dependent settings ("
                              + ", ".join(sorted(anatomy_keys & set(overrides)))
                              + ") need ShoulderModel.from_config")
        return ShoulderModel(self.anatomy, s)

    # -- helpers for streams ---------------------------------------------------------------
    def make_differentiator(self) -> RotationDifferentiator:
        return RotationDifferentiator(self.settings.cutoff_hz, self.settings.max_gap_s)

    def make_monitor(self) -> StabilityMonitor:
        return StabilityMonitor(self.settings.threshold, self.settings.hysteresis)

    @property
    def body_weight(self) -> float:
        """Body weight [N] used for %BW."""
        return self._body_weight

    # -- geometry --------------------------------------------------------------------------
    def _paths(self, R_scapula_humerus) -> MusclePaths:
        # origins (scapula frame) into the humerus frame: o_h = R_sh^T o_s
        o_h = np.einsum("...ji,mj->...mi", R_scapula_humerus, self._origins)
        return muscle_paths(o_h, self._insertions, self.anatomy.head_centre, self.anatomy.head_radius)

    def muscle_paths(self, q_gh) -> MusclePaths:
        """Muscle paths at glenohumeral angles ``q_gh`` (..., 3) [rad], humerus frame."""
        return self._paths(matrix_from_yxy(_as_array(q_gh, "q_gh")))

    def muscle_lengths(self, q_gh) -> np.ndarray:
        """Path lengths [m], shape (..., 6), at glenohumeral angles ``q_gh``."""
        return self.muscle_paths(q_gh).length

    def moment_arms(self, q_gh) -> np.ndarray:
        """Generalised moment arms [m] about the three glenohumeral coordinates, shape (..., 3, 6).

        Entry (i, j) is -d(length_j)/d(q_i) with the scapula fixed: the moment of muscle j per
        newton (humerus frame) projected on the partial velocity e_i.
        """
        q = _as_array(q_gh, "q_gh")
        paths = self._paths(matrix_from_yxy(q))
        E = partial_velocities(q)  # columns e_i
        return np.einsum("...ki,...jk->...ij", E, paths.moment)

    # -- solving ---------------------------------------------------------------------------
    def _loads(self, n, hand_load_kg, external_force, external_moment, external_point):
        hl = self.settings.hand_load_kg if hand_load_kg is None else hand_load_kg
        hl = np.broadcast_to(np.asarray(hl, dtype=float), (n,)) if n is not None else np.asarray(hl, dtype=float)
        if not np.all(np.isfinite(hl)) or np.any(hl < 0):
            raise ValueError(f"hand_load_kg must be finite and >= 0, got {hl.tolist() if hl.size < 8 else '...'}")
        F = None if external_force is None else _as_array(external_force, "external_force")
        M = None if external_moment is None else _as_array(external_moment, "external_moment")
        p = self.default_external_point if external_point is None else _as_array(external_point, "external_point")
        return hl, F, M, p

    def solve(self, q, qdot, qddot, *, hand_load_kg=None, external_force=None, external_moment=None,
              external_point=None) -> Result:
        """One sample from humerothoracic angles, rates and accelerations (rad, rad/s, rad/s^2).

        ``hand_load_kg``: mass held in the hand (default: the setting). ``external_force``,
        ``external_moment``: a load on the arm in the humerus frame [N, N m], the force applied
        at ``external_point`` (humerus frame [m], default the hand's centre of mass).
        The stability state is the instantaneous one (threshold only); streams add hysteresis.
        """
        q = _as_array(q, "q")
        state = ArmState.from_humerothoracic(q, _as_array(qdot, "qdot"), _as_array(qddot, "qddot"),
                                             self.anatomy.R_thorax_scapula_rest, self.rhythm)
        return self.solve_state(state, hand_load_kg=hand_load_kg, external_force=external_force,
                                external_moment=external_moment, external_point=external_point)

    def state_from_rotation(self, R_thorax_humerus, omega_thorax, alpha_thorax, angles=None) -> ArmState:
        """Kinematic state from the arm's orientation and rates (thorax frame), rhythm applied."""
        return ArmState.from_rotation(R_thorax_humerus, omega_thorax, alpha_thorax,
                                      self.anatomy.R_thorax_scapula_rest, self.rhythm, angles)

    def solve_state(self, state: ArmState, *, hand_load_kg=None, external_force=None, external_moment=None,
                    external_point=None) -> Result:
        """One sample (or a batch, leading axis) from a kinematic state."""
        t0 = time.perf_counter()
        single = np.ndim(state.omega) == 1
        st = state if not single else ArmState(*(np.asarray(getattr(state, f.name))[None]
                                                 for f in dataclasses.fields(ArmState)))
        n = st.omega.shape[0]
        hl, F, M, p = self._loads(n, hand_load_kg, external_force, external_moment, external_point)
        res = self._evaluate(st, hl, F, M, p)
        res.compute_time = np.full(n, (time.perf_counter() - t0) / n)
        return res.sample(0) if single else res

    def solve_batch(self, t, q, qdot=None, *, zero_phase=False, scapula=None, hand_load_kg=None,
                    external_force=None, external_moment=None, external_point=None) -> Result:
        """A whole motion: samples at times ``t`` (N,) [s] with angles ``q`` (N, 3) [rad].

        Rates come from the rotations with the same causal estimator the live node uses
        (:class:`.differentiation.RotationDifferentiator`), or, with ``zero_phase=True``, from
        the zero-phase offline estimator. ``qdot`` (N, 3), the angle rates, gives the angular
        velocity exactly (as JointState.velocity does live). With ``scapula`` (N, 3, 3), the
        measured R_thorax_scapula, ``q`` holds glenohumeral angles instead (no rhythm). The
        stability state includes the hysteresis along the motion.
        """
        t0 = time.perf_counter()
        t = np.asarray(t, dtype=float)
        q = _as_array(q, "q")
        if t.ndim != 1 or q.ndim != 2 or len(t) != len(q):
            raise ValueError(f"t must be (N,) and q (N, 3) with the same N, got {t.shape} and {q.shape}")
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
            dif = self.make_differentiator()
            w = np.empty((len(t), 3))
            a = np.empty((len(t), 3))
            for k in range(len(t)):
                w[k], a[k] = dif.update(t[k], R[k], None if w_meas is None else w_meas[k])
        Rt = np.swapaxes(R, -1, -2)
        if scapula is not None:
            state = ArmState(R, Rs, np.einsum("nij,nj->ni", Rt, w), np.einsum("nij,nj->ni", Rt, a),
                             yxy_from_matrix(R))
        else:
            state = self.state_from_rotation(R, w, a, angles=q)
        hl, F, M, p = self._loads(len(t), hand_load_kg, external_force, external_moment, external_point)
        res = self._evaluate(state, hl, F, M, p)
        mon = self.make_monitor()
        res.state = np.array([mon.update(bool(v), float(m)) for v, m in zip(res.valid, res.anterior_margin)],
                             dtype=np.int64)
        res.compute_time = np.full(len(t), (time.perf_counter() - t0) / len(t))
        return res

    # -- the pipeline (batched over a leading sample axis) ----------------------------------
    def _evaluate(self, st: ArmState, hand_load, F_ext, M_ext, p_ext) -> Result:
        an = self.anatomy
        n = st.omega.shape[0]
        R_th = st.R_thorax_humerus
        R_sh = st.R_scapula_humerus
        paths = self._paths(R_sh)
        g_h = np.einsum("nji,j->ni", R_th, self._g_thorax)
        mp = mass_properties(an.arm, hand_load)
        D = required_moment(mp, st.omega, st.alpha, g_h, F_ext, M_ext, p_ext if F_ext is not None else None)
        A = np.swapaxes(paths.moment, -1, -2) * self.max_forces  # (n, 3, 6)
        act, status, resid, qps = self._share(A, D)
        forces = act * self.max_forces
        fvec = forces[..., None] * paths.direction  # (n, 6, 3) humerus frame
        mvec = forces[..., None] * paths.moment
        total = fvec.sum(axis=1)
        f_h = contact_force(mp, total, st.omega, st.alpha, g_h, F_ext)
        R_gh = self._R_gs @ R_sh  # humerus -> glenoid
        to_g = lambda v: np.einsum("nij,n...j->n...i", R_gh, v)  # noqa: E731
        f_g = to_g(f_h)
        cuff_f = to_g(fvec[:, ROTATOR_CUFF].sum(axis=1))
        cuff_m = to_g(mvec[:, ROTATOR_CUFF].sum(axis=1))
        delt_f = to_g(fvec[:, DELTOID].sum(axis=1))
        delt_m = to_g(mvec[:, DELTOID].sum(axis=1))
        dirs_g = to_g(paths.direction)
        r_gl = an.glenoid.radius
        cv, cx, cy = locus(f_g, r_gl)
        rv, rx, ry = locus(cuff_f, r_gl)
        dv, dx, dy = locus(delt_f, r_gl)
        ap, si = force_angles(f_g)
        m_ap, m_si = force_angles(dirs_g)
        margin = self._bsa["anterior"] - ap
        mag = np.linalg.norm(f_g, axis=-1)
        balanced = status <= SolveStatus.BOUNDED
        valid = balanced & cv
        inside = inside_region(ap, si, self._bsa) & cv
        return Result(
            humerothoracic=np.asarray(st.humerothoracic, dtype=float), glenohumeral=st.glenohumeral,
            omega=st.omega, alpha=st.alpha, hand_load_kg=np.asarray(hand_load, dtype=float),
            required_moment=D, muscle_forces=forces, muscle_stresses=forces / an.pcsa, activations=act,
            muscle_lengths=paths.length, muscle_wrapped=paths.wrapped, muscle_directions=dirs_g,
            muscle_anterior_angles=m_ap, muscle_superior_angles=m_si, status=status, moment_residual=resid,
            saturated=np.any(act >= 1.0 - 1e-9, axis=-1), qp_solves=qps, contact_force=f_g,
            contact_force_magnitude=mag, contact_force_bw=mag / self._body_weight, contact_locus_valid=cv,
            contact_locus=np.stack([cx, cy], -1), anterior_angle=ap, superior_angle=si, anterior_margin=margin,
            inside_region=inside, rotator_cuff_force=cuff_f, rotator_cuff_moment=cuff_m,
            rotator_cuff_locus_valid=rv, rotator_cuff_locus=np.stack([rx, ry], -1), deltoid_force=delt_f,
            deltoid_moment=delt_m, deltoid_locus_valid=dv, deltoid_locus=np.stack([dx, dy], -1), valid=valid,
            state=instantaneous_state(valid, margin, self.settings.threshold).astype(np.int64),
            compute_time=np.zeros(n))

    def _share(self, A, D):
        n = A.shape[0]
        act = np.zeros((n, A.shape[2]))
        status = np.full(n, int(SolveStatus.CLOSED_FORM), dtype=np.int64)
        resid = np.zeros(n)
        qps = np.zeros(n, dtype=np.int64)
        # Closed form for all samples at once; the QP only where it violates a bound.
        M = A @ np.swapaxes(A, -1, -2)
        ok = np.linalg.cond(M) < 1e12
        cf = np.zeros_like(act)
        if np.any(ok):
            lam = np.linalg.solve(M[ok], D[ok][..., None])[..., 0]
            cf[ok] = np.einsum("nij,ni->nj", A[ok], lam)
        inb = ok & np.all(cf >= 0.0, axis=-1) & np.all(cf <= 1.0, axis=-1)
        act[inb] = cf[inb]
        resid[inb] = np.linalg.norm(np.einsum("nij,nj->ni", A[inb], cf[inb]) - D[inb], axis=-1)
        for k in np.flatnonzero(~inb):
            r = self._solver.solve(A[k], D[k])
            act[k], status[k], resid[k], qps[k] = r.a, int(r.status), r.residual, r.qp_solves
        return act, status, resid, qps
