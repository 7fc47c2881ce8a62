"""Inverse dynamics and load sharing against physics: balances, bounds, optimality, continuity."""

import math
import subprocess
import sys

import numpy as np
import pytest
import yaml
from scipy.optimize import lsq_linear, minimize

from shoulder_ros.model import ShoulderModel, SolveStatus, StabilityState
from shoulder_ros.model.config import DEFAULT_MODEL_FILE
from shoulder_ros.model.kinematics import ArmState, girdle_of
from shoulder_ros.model.loadsharing import LoadSharingSolver, solve_in_order
from shoulder_ros.model.rotations import matrix_from_yxy

RNG = np.random.default_rng(42)


@pytest.fixture(scope="module")
def model():
    """The default preset (every line that crosses the joint, 3-D rhythm, constrained load sharing)."""
    return ShoulderModel.from_config()


@pytest.fixture(scope="module")
def paper():
    """The paper preset (six lines, 2:1 rhythm, minimum squared stress)."""
    return ShoulderModel.from_config(preset="paper")


@pytest.fixture(scope="module", params=["paper", "default"])
def any_model(request):
    return ShoulderModel.from_config(preset=request.param)


def random_motion(n, elev=(0.0, math.radians(160)), rate=1.0, acc=3.0):
    q = np.column_stack([RNG.uniform(-0.8, 1.6, n), RNG.uniform(*elev, n), RNG.uniform(-1.0, 1.0, n)])
    return q, RNG.normal(0, rate, (n, 3)), RNG.normal(0, acc, (n, 3))


def independent_balance(model, q, qd, qdd, r, hand_load=0.0, F_ext=None, p_ext=None):
    """Recompute the moment and force balance of the arm from the result's muscle forces.

    Everything in the thorax frame, from the anatomy, without the model's dynamics code.
    """
    an = model.anatomy
    st = ArmState.from_humerothoracic(q, qd, qdd, an.R_thorax_scapula_rest, model.rhythm)
    R = st.R_thorax_humerus
    w = R @ st.omega
    a = R @ st.alpha
    arm = an.arm
    m = arm.mass + hand_load
    com_h = (arm.mass * arm.com + hand_load * arm.hand_point) / m
    I_h = arm.inertia + hand_load * (arm.hand_point @ arm.hand_point * np.eye(3) - np.outer(arm.hand_point, arm.hand_point))
    I_t = R @ I_h @ R.T
    com = R @ com_h
    g = model.settings.gravity_thorax
    paths = model._paths(st.R_scapula_humerus, st.R_thorax_scapula, st.R_thorax_clavicle)
    fm = (r.muscle_forces[:, None] * (paths.direction @ R.T))  # thorax frame
    pts = paths.point @ R.T
    M = np.cross(pts, fm).sum(0) + np.cross(com, m * g)
    F = fm.sum(0) + m * g
    if F_ext is not None:
        M = M + np.cross(R @ p_ext, R @ F_ext)
        F = F + R @ F_ext
    dL = I_t @ a + np.cross(w, I_t @ w)
    moment_residual = np.linalg.norm(M - dL)
    acc_com = np.cross(a, com) + np.cross(w, np.cross(w, com))
    # contact force on the glenoid (thorax frame) from Newton: F + R_joint = m a, contact = -R_joint
    contact_t = F - m * acc_com
    R_tg = st.R_thorax_scapula @ an.glenoid.R_scapula_glenoid
    return moment_residual, R_tg.T @ contact_t


def test_moment_and_force_balance_and_bounds(any_model):
    model = any_model
    q, qd, qdd = random_motion(300)
    n_feasible = 0
    for k in range(len(q)):
        r = model.solve(q[k], qd[k], qdd[k])
        assert np.all(np.isfinite(r.muscle_forces)) and np.all(np.isfinite(r.contact_force))
        assert np.all(r.muscle_forces >= -1e-6) and np.all(r.muscle_forces <= model.max_forces + 1e-6)
        res, contact = independent_balance(model, q[k], qd[k], qdd[k], r)
        assert res == pytest.approx(float(r.moment_residual), abs=1e-6)
        np.testing.assert_allclose(r.contact_force, contact, atol=1e-6)
        if r.solve_status in (SolveStatus.CLOSED_FORM, SolveStatus.BOUNDED):
            n_feasible += 1
            assert res < 1e-6, (q[k], r.solve_status)
    assert n_feasible > 100


def test_external_force_and_hand_load_enter_the_balance(model):
    q, qd, qdd = random_motion(40, elev=(0.3, 2.5))
    for k in range(len(q)):
        F = RNG.normal(0, 10, 3)
        p = np.array([0.01, -0.25, 0.02])
        r = model.solve(q[k], qd[k], qdd[k], hand_load_kg=1.5, external_force=F, external_point=p)
        res, contact = independent_balance(model, q[k], qd[k], qdd[k], r, hand_load=1.5, F_ext=F, p_ext=p)
        assert res == pytest.approx(float(r.moment_residual), abs=1e-6)
        np.testing.assert_allclose(r.contact_force, contact, atol=1e-6)


def test_a_robot_carrying_the_arm_weight_leaves_no_muscle_work(model):
    q = np.array([0.2, math.radians(70), -0.3])
    R = matrix_from_yxy(q)
    g_h = R.T @ model.settings.gravity_thorax
    arm = model.anatomy.arm
    r = model.solve(q, np.zeros(3), np.zeros(3), external_force=-arm.mass * g_h, external_point=arm.com)
    np.testing.assert_allclose(r.muscle_forces, 0.0, atol=1e-9)
    np.testing.assert_allclose(r.contact_force, 0.0, atol=1e-9)
    assert not r.contact_locus_valid and not r.valid
    assert r.stability_state == StabilityState.UNKNOWN


def test_closed_form_equals_the_qp_when_no_bound_is_active(paper):
    model = paper
    # Real geometry; demands D built so that the closed form lies strictly inside the bounds.
    solver = LoadSharingSolver(len(model.muscle_names))
    q, _, _ = random_motion(400, elev=(0.2, 2.6))
    checked = 0
    for k in range(len(q)):
        st = ArmState.from_humerothoracic(q[k], np.zeros(3), np.zeros(3), model.anatomy.R_thorax_scapula_rest,
                                          model.rhythm)
        A = model._paths(st.R_scapula_humerus, st.R_thorax_scapula, st.R_thorax_clavicle).moment.T * model.max_forces
        lam = RNG.normal(size=(2000, 3))
        a = lam @ A  # candidate closed-form solutions a = A^T lam
        good = np.flatnonzero(np.all(a > 0, axis=1))
        if len(good) == 0:
            continue
        a0 = a[good[0]] * (0.5 / a[good[0]].max())
        D = A @ a0
        r = solver.solve(A, D)
        assert r.status == SolveStatus.CLOSED_FORM
        x = solver._solve_balanced(A, D)
        np.testing.assert_allclose(x, r.a, atol=1e-7)
        np.testing.assert_allclose(r.a, a0, atol=1e-12)
        checked += 1
    assert checked >= 20


def test_bounded_solution_is_optimal(paper):
    model = paper
    # Compare the bounded solutions with SLSQP started from them and from the middle.
    q, qd, qdd = random_motion(200, elev=(0.2, 2.6))
    checked = 0
    for k in range(len(q)):
        r = model.solve(q[k], qd[k], qdd[k])
        if r.solve_status != SolveStatus.BOUNDED:
            continue
        st = ArmState.from_humerothoracic(q[k], qd[k], qdd[k], model.anatomy.R_thorax_scapula_rest, model.rhythm)
        A = model._paths(st.R_scapula_humerus, st.R_thorax_scapula, st.R_thorax_clavicle).moment.T * model.max_forces
        D = r.required_moment
        ref = minimize(lambda a: a @ a, np.full(6, 0.5), jac=lambda a: 2 * a, method="SLSQP",
                       bounds=[(0, 1)] * 6, constraints={"type": "eq", "fun": lambda a: A @ a - D, "jac": lambda a: A},
                       options={"ftol": 1e-14, "maxiter": 500})
        if not ref.success:
            continue
        assert r.activations @ r.activations <= ref.fun + 1e-7
        np.testing.assert_allclose(r.activations, ref.x, atol=1e-4)
        checked += 1
        if checked >= 25:
            break
    assert checked >= 10


def _adduction_sweep(model, forces):
    """Arm abducted 90 deg, a robot pushing the hand upwards (an adduction demand beyond some force)."""
    q = np.array([0.0, math.radians(90), 0.0])
    R = matrix_from_yxy(q)
    up_h = R.T @ np.array([0.0, 1.0, 0.0])
    return [model.solve(q, np.zeros(3), np.zeros(3), external_force=f * up_h) for f in forces]


def _max_step(arrays):
    return max(np.abs(np.diff(a.reshape(len(a), -1), axis=0)).max() for a in arrays)


def test_adduction_demand_gives_a_finite_continuous_best_effort(paper):
    model = paper  # the paper's six lines include no adductor
    # Continuity: halving the step of the sweep halves the largest change between neighbours
    # (a jump would keep it), through the switch from balanced to best effort.
    coarse, fine = np.linspace(0.0, 120.0, 121), np.linspace(0.0, 120.0, 241)
    steps = []
    for forces in (coarse, fine):
        res = _adduction_sweep(model, forces)
        status = np.array([int(r.status) for r in res])
        assert status[0] != SolveStatus.BEST_EFFORT and status[-1] == SolveStatus.BEST_EFFORT
        F = np.array([r.muscle_forces for r in res])
        resid = np.array([float(r.moment_residual) for r in res])
        C = np.array([r.contact_force for r in res])
        assert np.all(np.isfinite(F)) and np.all(np.isfinite(C)) and np.all(np.isfinite(resid))
        steps.append(_max_step([F, C, resid]))
        # best effort estimates are not valid stability estimates
        assert not any(bool(r.valid) for r in res if r.solve_status == SolveStatus.BEST_EFFORT)
    assert steps[1] < 0.6 * steps[0], steps


def test_the_extended_set_meets_an_adduction_demand(model):
    # the pectoralis major, latissimus dorsi and teres major adduct: the paper's best-effort case
    # (a robot pushing the abducted arm up) is balanced by the default muscle set
    res = _adduction_sweep(model, [40.0, 80.0, 120.0])
    for r in res:
        assert r.solve_status != SolveStatus.BEST_EFFORT
        assert float(r.moment_residual) < 1e-6 and bool(r.valid)
    names = model.muscle_names
    adductors = [names.index(m) for m in ("PMM", "PMI", "LDS", "LDM", "LDI", "TMJ")]
    assert res[-1].muscle_forces[adductors].sum() > 10.0


def test_best_effort_is_least_residual_then_least_stress(paper):
    model = paper
    res = _adduction_sweep(model, [80.0, 120.0])
    q = np.array([0.0, math.radians(90), 0.0])
    st = ArmState.from_humerothoracic(q, np.zeros(3), np.zeros(3), model.anatomy.R_thorax_scapula_rest, model.rhythm)
    A = model._paths(st.R_scapula_humerus).moment.T * model.max_forces
    for r in res:
        assert r.solve_status == SolveStatus.BEST_EFFORT
        D = r.required_moment
        ls = lsq_linear(A, D, bounds=(0, 1), tol=1e-14, lsmr_tol="auto", max_iter=10000)
        best = np.linalg.norm(A @ ls.x - D)
        assert float(r.moment_residual) == pytest.approx(best, abs=1e-5)
        D_star = A @ r.activations
        ref = minimize(lambda a: a @ a, ls.x, jac=lambda a: 2 * a, method="SLSQP", bounds=[(0, 1)] * 6,
                       constraints={"type": "eq", "fun": lambda a: A @ a - D_star, "jac": lambda a: A},
                       options={"ftol": 1e-14, "maxiter": 1000})
        assert r.activations @ r.activations <= ref.fun + 1e-6


def test_load_beyond_capacity_saturates_and_stays_finite(model):
    r = model.solve([0.0, math.radians(90), 0.0], np.zeros(3), np.zeros(3), hand_load_kg=150.0)
    assert r.solve_status == SolveStatus.BEST_EFFORT
    assert bool(r.saturated)
    assert np.all(np.isfinite(r.muscle_forces)) and np.all(r.muscle_forces <= model.max_forces + 1e-6)


def test_solution_independent_of_warm_start_history(model):
    q, qd, qdd = random_motion(60, elev=(0.2, 2.6))
    first = [model.solve(q[k], qd[k], qdd[k]).muscle_forces for k in range(len(q))]
    fresh = ShoulderModel.from_config()
    again = [fresh.solve(q[k], qd[k], qdd[k]).muscle_forces for k in reversed(range(len(q)))][::-1]
    np.testing.assert_allclose(np.array(first), np.array(again), rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("n", [4, 6, 17])
def test_solving_in_order_is_the_solver_sample_by_sample_bit_for_bit(n):
    """solve_in_order (a warm start tried on windows of samples at once) gives every number, status
    and the final warm start of LoadSharingSolver.solve called on each sample in turn: moment
    arms and demands that drift (active sets kept for runs of samples, then changed), demands
    beyond reach (best efforts, no warm start after them) and, with four muscles, active sets
    that leave fewer than three free."""
    rng = np.random.default_rng(n)
    N = 900
    s = np.linspace(0.0, 1.0, N)[:, None, None]
    A0, A1 = rng.normal(0.0, 0.03, (3, n)), rng.normal(0.0, 0.03, (3, n))
    A = A0 + (A1 - A0) * s + 0.004 * np.sin(40.0 * s * rng.uniform(0.5, 1.5, (3, n)))
    D = np.einsum("kij,kj->ki", A, np.clip(rng.normal(0.5, 0.5, n) + 0.6 * np.sin(9.0 * s[:, 0, :] + np.arange(n)),
                                           -0.2, 1.2))
    D[400:420] *= 40.0  # beyond reach
    D[700] = 0.0
    one, many = LoadSharingSolver(n), LoadSharingSolver(n)
    ref = [one.solve(A[k], D[k]) for k in range(N)]
    act, status, resid, qps = solve_in_order(many, A, D)
    assert np.array_equal(act, np.array([r.a for r in ref]))
    assert status.tolist() == [int(r.status) for r in ref]
    assert np.array_equal(resid, np.array([r.residual for r in ref]))
    assert qps.tolist() == [int(r.qp_solves) for r in ref]
    assert many.active_set == one.active_set
    kinds = {int(r.status) for r in ref}
    assert {int(SolveStatus.BOUNDED), int(SolveStatus.BEST_EFFORT)} <= kinds  # the cases it is meant to cover
    # a warm start given at the start is the solver's too
    one.active_set = many.active_set = ((0,), ())
    ref = [one.solve(A[k], D[k]) for k in range(50)]
    assert np.array_equal(solve_in_order(many, A[:50], D[:50])[0], np.array([r.a for r in ref]))


def test_batch_equals_per_sample_solving_of_the_same_rates(model):
    t = np.arange(0, 4.0, 0.01)
    q = np.column_stack([0.3 * np.sin(t), 1.2 - 1.1 * np.cos(1.3 * t), -0.4 * np.sin(0.7 * t)])
    b = model.solve_batch(t, q)
    fresh = ShoulderModel.from_config()
    for k in range(0, len(t), 7):
        st = fresh.state_from_rotation(matrix_from_yxy(q[k]), matrix_from_yxy(q[k]) @ b.omega[k],
                                       matrix_from_yxy(q[k]) @ b.alpha[k], angles=q[k])
        s = fresh.solve_state(st)
        bk = b.sample(k)
        for f in ("muscle_forces", "contact_force", "contact_locus", "anterior_margin", "rotator_cuff_force",
                  "deltoid_moment", "muscle_anterior_angles"):
            np.testing.assert_allclose(getattr(s, f), getattr(bk, f), rtol=1e-9, atol=1e-9, err_msg=f)
        assert int(s.status) == int(bk.status)


def test_one_sample_solve_equals_the_array_path_and_the_stream_entry(any_model):
    # solve() of one sample takes the float path of the streams (solve_rotation); the state built
    # with ArmState's array functions and solved by solve_state must give the same results
    m = any_model
    q, qd, qdd = random_motion(40, elev=(0.05, 2.9))
    st_a, st_b, st_c = m.new_state(), m.new_state(), m.new_state()
    for k in range(len(q)):
        one = m.solve(q[k], qd[k], qdd[k], hand_load_kg=1.0, solver_state=st_a)
        state = ArmState.from_humerothoracic(q[k], qd[k], qdd[k], m.anatomy.R_thorax_scapula_rest, m.rhythm)
        ref = m.solve_state(state, hand_load_kg=1.0, solver_state=st_b)
        R = state.R_thorax_humerus
        fast = m.solve_rotation(R, R @ state.omega, R @ state.alpha, q[k], hand_load_kg=1.0, solver_state=st_c)
        # the locus of a force of (nearly) nothing is its direction's rounding: compared where it is a force
        weak = {"rotator_cuff_locus": np.linalg.norm(ref.rotator_cuff_force) < 1.0,
                "deltoid_locus": np.linalg.norm(ref.deltoid_force) < 1.0,
                "group_locus": np.linalg.norm(ref.group_forces, axis=-1) < 1.0}
        for f, v in one.as_dict().items():  # every field
            if f == "compute_time":
                continue
            for other in (ref, fast):
                u, w = np.asarray(v), np.asarray(getattr(other, f))
                if f in weak:
                    keep = ~np.broadcast_to(np.asarray(weak[f])[..., None], w.shape)
                    u, w = u[keep], w[keep]
                if w.dtype.kind in "biu":
                    np.testing.assert_array_equal(u, w, err_msg=f)
                else:  # to 1e-9 of the field's scale (the demands [Pa^2]: of max_stress^2, their scale)
                    scale = m.anatomy.max_stress ** 2 if f.startswith("stability_demand") else \
                        max(1.0, float(np.max(np.abs(w), initial=0.0)))
                    np.testing.assert_allclose(u, w, rtol=0, atol=1e-9 * scale, err_msg=f)
    # the same checks and messages as the array path
    with pytest.raises(ValueError, match="q must be finite"):
        m.solve([0.1, float("nan"), 0.0], np.zeros(3), np.zeros(3))
    with pytest.raises(ValueError, match=r"qdot must have shape \(\.\.\., 3\)"):
        m.solve(np.zeros(3), np.zeros(2), np.zeros(3))
    with pytest.raises(ValueError, match="hand_load_kg must be finite, >= 0"):
        m.solve(np.zeros(3), np.zeros(3), np.zeros(3), hand_load_kg=-1.0)


def test_a_cold_solve_finds_the_exact_optimum_without_a_qp_solver():
    # a one-shot solve has no warm start: the exact active-set search from the closed form's
    # violated bounds finds the optimum (KKT-checked) where a QP solver was needed before
    paper = ShoulderModel.from_config(preset="paper", stability_demand=False)
    q, qd, qdd = random_motion(200, elev=(0.1, 2.7), acc=0.5)
    warm = paper.new_state()
    cold_qps = 0
    for k in range(len(q)):
        cold = paper.solve(q[k], qd[k], qdd[k])  # a reset spare state each call
        ref = paper.solve(q[k], qd[k], qdd[k], solver_state=warm)
        np.testing.assert_allclose(cold.muscle_forces, ref.muscle_forces, rtol=1e-9, atol=1e-9)
        cold_qps += int(cold.qp_solves > 0 and int(cold.status) <= int(SolveStatus.BOUNDED))
    assert cold_qps <= 0.1 * len(q), cold_qps  # balanced samples that needed a QP solver


def test_gravity_direction_setting(model):
    supine = ShoulderModel.from_config(gravity_direction=[-1.0, 0.0, 0.0])
    q = np.array([math.radians(90), math.radians(90), 0.0])  # forward flexion 90 deg: arm points at the ceiling when supine
    r_up = model.solve(q, np.zeros(3), np.zeros(3))
    r_sup = supine.solve(q, np.zeros(3), np.zeros(3))
    # upright, flexed arm: gravity moment ~ m g |com|; supine: the arm is vertical, almost no moment
    arm = model.anatomy.arm
    assert np.linalg.norm(r_up.required_moment) == pytest.approx(arm.mass * 9.80665 * np.linalg.norm(arm.com), rel=1e-6)
    assert np.linalg.norm(r_sup.required_moment) < 1e-9


def _tolerance(model, r):
    """Balanced solves are exact (rounding); best efforts are exact to OSQP's tolerance (1e-9 of F_max)."""
    if r.solve_status == SolveStatus.BEST_EFFORT:
        return dict(rtol=0.0, atol=1e-6 * float(model.max_forces.max()))
    return dict(rtol=1e-9, atol=1e-9)


def _mirrored_anatomy_file(tmp_path):
    src = DEFAULT_MODEL_FILE().parent / "anatomy_default.yaml"
    data = yaml.safe_load(src.read_text())
    M = np.diag([1.0, 1.0, -1.0])
    data["side"] = "left"
    data["scapula"]["R_thorax_scapula_rest"] = (M @ np.array(data["scapula"]["R_thorax_scapula_rest"]) @ M).tolist()
    data["humeral_head"]["centre_m"] = (M @ np.array(data["humeral_head"]["centre_m"])).tolist()
    g = data["girdle"]
    g["R_thorax_clavicle_rest"] = (M @ np.array(g["R_thorax_clavicle_rest"]) @ M).tolist()
    for k in ("sc_joint_m", "ac_joint_clavicle_m", "ac_joint_scapula_m"):
        g[k] = (M @ np.array(g[k])).tolist()
    for m in data["muscles"].values():
        m["origin_m"] = (M @ np.array(m["origin_m"])).tolist()
        m["insertion_m"] = (M @ np.array(m["insertion_m"])).tolist()
    # the left elbow: its centre mirrored, its axis the mirror image's (-M a: flexion stays anterior)
    data["elbow"]["centre_m"] = (M @ np.array(data["elbow"]["centre_m"])).tolist()
    data["elbow"]["flexion_axis"] = (-(M @ np.array(data["elbow"]["flexion_axis"]))).tolist()
    out = tmp_path / "left.yaml"
    out.write_text(yaml.safe_dump(data))
    return out


def test_left_shoulder_mirrors_the_right(model, tmp_path):
    """Default preset: thorax, clavicle and scapula origins and the girdle are mirrored too."""
    left_file = _mirrored_anatomy_file(tmp_path)
    left = ShoulderModel.from_config(left_file, side="left")  # a left shoulder given in left-side coordinates
    right_from_left = ShoulderModel.from_config(left_file, side="right")  # its mirror image as a right shoulder
    assert left.anatomy.side == "left"
    # the file's left coordinates (lateral = negative z) were mirrored into the ISB mirrored frame
    np.testing.assert_allclose(left.anatomy.origins, model.anatomy.origins, atol=1e-15)
    q, qd, qdd = random_motion(30, elev=(0.2, 2.5))
    for k in range(len(q)):
        a = model.solve(q[k], qd[k], qdd[k])
        b = left.solve(q[k], qd[k], qdd[k])
        c = right_from_left.solve(q[k], qd[k], qdd[k])
        tol = _tolerance(model, a)
        np.testing.assert_allclose(a.muscle_forces, b.muscle_forces, **tol, err_msg=str(a.solve_status))
        np.testing.assert_allclose(a.contact_force, b.contact_force, **tol)
        np.testing.assert_allclose(a.muscle_forces, c.muscle_forces, **tol)
    # the default (right) anatomy computed as a left shoulder gives the same numbers
    flipped = ShoulderModel.from_config(side="left")
    np.testing.assert_allclose(flipped.anatomy.origins, model.anatomy.origins, atol=1e-15)
    # physically, a left-side file holds the mirror image of the right-side points
    raw_left = yaml.safe_load(left_file.read_text())
    assert raw_left["muscles"]["MD"]["insertion_m"][2] == pytest.approx(-model.anatomy.insertions[1, 2], abs=1e-12)
    assert raw_left["muscles"]["LDM"]["origin_m"][2] == pytest.approx(-model.anatomy.origins_body[
        model.muscle_names.index("LDM"), 2], abs=1e-12)


def test_outputs_finite_for_extreme_inputs(model):
    for q in ([0.0, 0.0, 0.0], [0.0, math.pi, 0.0], [10.0, -3.0, 7.0], [0.0, 1e-13, 0.0]):
        r = model.solve(q, [50.0, -50.0, 30.0], [500.0, 300.0, -800.0])
        for name, v in r.as_dict().items():
            assert np.all(np.isfinite(np.asarray(v, dtype=float))), name


def test_non_finite_input_is_a_clear_error(model):
    with pytest.raises(ValueError, match="q must be finite"):
        model.solve([0.0, float("nan"), 0.0], np.zeros(3), np.zeros(3))
    with pytest.raises(ValueError, match="qdot must have shape"):
        model.solve(np.zeros(3), np.zeros(2), np.zeros(3))
    with pytest.raises(ValueError, match="hand_load_kg"):
        model.solve(np.zeros(3), np.zeros(3), np.zeros(3), hand_load_kg=-1.0)


def test_importing_the_core_does_not_import_ros():
    code = ("import sys, shoulder_ros.model, shoulder_ros.model.core; "
            "bad = [m for m in sys.modules if m.split('.')[0] in ('rclpy', 'sensor_msgs', 'std_msgs', "
            "'geometry_msgs', 'shoulder_msgs', 'rosidl_runtime_py')]; print(bad); sys.exit(1 if bad else 0)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr


def test_tracked_scapula_path_equals_the_rhythm_path(any_model):
    model = any_model
    # Motion capture that tracks the scapula: glenohumeral angles plus R_thorax_scapula. Fed the
    # scapula the rhythm would give, it must reproduce the humerothoracic path exactly.
    from shoulder_ros.model.rotations import yxy_from_matrix

    t = np.arange(0.0, 3.0, 0.01)
    q = np.column_stack([0.2 + 0.1 * t, 0.2 + 0.7 * t, -0.3 * np.sin(t)])
    R = matrix_from_yxy(q)
    Rs, _ = girdle_of(model.rhythm, model.anatomy.R_thorax_scapula_rest, R, q[:, 1])
    q_gh = yxy_from_matrix(np.swapaxes(Rs, -1, -2) @ R)
    a = model.solve_batch(t, q)
    b = model.solve_batch(t, q_gh, scapula=Rs)
    for f in ("muscle_forces", "contact_force", "glenohumeral", "omega", "alpha", "anterior_margin"):
        np.testing.assert_allclose(getattr(b, f), getattr(a, f), rtol=1e-9, atol=1e-9, err_msg=f)
    np.testing.assert_allclose(b.humerothoracic, a.humerothoracic, atol=1e-9)
