"""The compiled kernels (shoulder_ros.model.compiled) against NumPy and an independent QP solver."""

import daqp
import numpy as np
import pytest

from shoulder_ros.model.compiled import _column_sum, share_exact
from shoulder_ros.model.loadsharing import KKT_SLACK, SINGULAR_DET

RNG = np.random.default_rng(11)


@pytest.mark.parametrize("k", range(1, 18))
def test_column_sums_add_as_numpy_does(k):
    # the active-set search subtracts the saturated columns as the float code did with NumPy
    for _ in range(200):
        A = RNG.normal(size=(3, 17)) * 10.0 ** RNG.uniform(-3, 3, size=(3, 17))
        up = np.sort(RNG.choice(17, k, replace=False)).astype(np.int64)
        ref = A[:, up].sum(axis=1)
        got = np.array([_column_sum(A, r, up, k) for r in range(3)])
        assert np.array_equal(ref, got)


def _qp(A, D):
    """min |a|^2 subject to A a = D, 0 <= a <= 1, with DAQP (a dual active-set method)."""
    n = A.shape[1]
    bu = np.r_[np.ones(n), D]
    bl = np.r_[np.zeros(n), D]
    sense = np.r_[np.zeros(n), np.full(3, 5)].astype(np.int32)
    x, _, flag, _ = daqp.solve(np.eye(n), np.zeros(n), A, bu, bl, sense)
    return x, flag


@pytest.mark.parametrize("n", [6, 17])
def test_exact_load_sharing_is_the_qp_optimum_cold_or_warm(n):
    found_bounded = 0
    lo0, up0 = np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)
    for _ in range(300):
        A = RNG.normal(size=(3, n)) * 20.0
        D = A @ RNG.uniform(0.0, 1.3, n)  # some bounds active, most problems feasible
        code, a, status, r, lo, up = share_exact(A, D, lo0, up0, False, 1e-7, KKT_SLACK, SINGULAR_DET)
        if code != 2:
            continue
        x, flag = _qp(A, D)
        assert flag == 1
        np.testing.assert_allclose(a, x, atol=1e-8)
        assert r <= 1e-7 and np.all((a >= 0.0) & (a <= 1.0))
        assert (status == 1) == bool(lo.any() or up.any())
        found_bounded += status == 1
        # warm started from its own active set: the same solution (to rounding: the search and
        # the warm start subtract the saturated columns in a different order), the warm start kept
        code2, a2, status2, r2, lo2, up2 = share_exact(A, D, lo, up, True, 1e-7, KKT_SLACK, SINGULAR_DET)
        assert code2 == 1 and status2 == status and lo2 is lo and up2 is up
        np.testing.assert_allclose(a2, a, rtol=0, atol=1e-12)
    assert found_bounded >= 50


@pytest.mark.parametrize("n", [3, 6, 8, 9, 17, 30])
def test_square_sums_add_as_numpy_does(n):
    from shoulder_ros.model.compiled import _square_sum  # noqa: PLC0415
    for _ in range(200):
        a = RNG.uniform(0.0, 1.0, n) * 10.0 ** RNG.uniform(-4, 0, n)
        idx = np.sort(RNG.choice(n, RNG.integers(1, n + 1), replace=False)).astype(np.int64)
        assert _square_sum(a, idx) == (a * a)[idx].sum()


def test_the_constrained_search_finds_the_qp_optimum_or_hands_over():
    # the exact active-set search of the constrained load sharing against DAQP on the same
    # problems: min |a|^2, A a = D, H a >= h, 0 <= a <= 1; warm started from the last solution
    from shoulder_ros.model.compiled import exact_qp  # noqa: PLC0415
    from shoulder_ros.model.loadsharing import REGION_SEARCH_STEPS  # noqa: PLC0415
    n, P = 17, 8
    lo, up, fa = np.zeros(n, bool), np.zeros(n, bool), np.zeros(P, bool)
    found = compared = 0
    for _ in range(400):
        A = RNG.normal(size=(3, n)) * 20.0
        H = RNG.normal(size=(P, n))
        a0 = RNG.uniform(0.0, 1.0, n)
        D = A @ a0
        h = H @ a0 - RNG.uniform(0.0, 0.5, P)  # a0 is feasible: the problem is
        ok, a, lo2, up2, fa2 = exact_qp(A, D, H, h, np.zeros(n), np.ones(n), np.ones(n), lo, up, fa, 1e-9, KKT_SLACK,
                                        REGION_SEARCH_STEPS)
        bu = np.r_[np.ones(n), D, np.full(P, 1e30)]
        bl = np.r_[np.zeros(n), D, h]
        sense = np.r_[np.zeros(n), np.full(3, 5), np.zeros(P)].astype(np.int32)
        x, _, flag, _ = daqp.solve(np.eye(n), np.zeros(n), np.vstack([A, H]), bu, bl, sense)
        assert flag == 1
        if ok:
            found += 1
            np.testing.assert_allclose(a, x, atol=1e-7)
            assert np.abs(A @ a - D).max() < 1e-9 and (H @ a - h).min() > -1e-9
            assert a.min() >= 0.0 and a.max() <= 1.0
            lo, up, fa = lo2, up2, fa2
        compared += 1
    assert found >= 0.8 * compared


def test_warm_up_loads_the_stages_and_changes_no_result():
    from shoulder_ros.model import ShoulderModel  # noqa: PLC0415
    from shoulder_ros.model.stream import DEFAULT_JOINT_NAMES, StabilityStream  # noqa: PLC0415
    from shoulder_ros.motions import varied_motion  # noqa: PLC0415

    t, q = varied_motion(200, 1000.0, seed=4)

    def run(model):
        stream = StabilityStream(model)
        out = [stream.process(int(tk * 1e9) + 10**9, list(DEFAULT_JOINT_NAMES), list(qk)) for tk, qk in zip(t, q)]
        return np.array([o.result.muscle_forces for o in out if hasattr(o, "result")])

    model = ShoulderModel.from_config()
    before = run(model)
    seconds = model.warm_up()
    assert 0.0 < seconds < 60.0
    np.testing.assert_array_equal(run(model), before)


def _daqp_ineq(h, N, b, meq, **settings):
    """min sum h x^2 / 2, N[:meq] x = b[:meq], N[meq:] x >= b[meq:], with DAQP."""
    m = N.shape[0]
    bu = np.r_[b[:meq], np.full(m - meq, 1e30)]
    sense = np.r_[np.full(meq, 5), np.zeros(m - meq)].astype(np.int32)
    x, _, flag, _ = daqp.solve(np.diag(h), np.zeros(len(h)), N, bu, b.copy(), sense, **settings)
    return x, flag


def test_dual_method_finds_the_qp_optimum_with_dependent_rows_and_detects_infeasibility():
    # Goldfarb-Idnani from a cold start (compiled.dual_qp) against DAQP: weights over six decades,
    # three equalities, bounds and general rows, with repeated and redundant rows among them
    from shoulder_ros.model.compiled import dual_qp  # noqa: PLC0415
    from scipy.optimize import nnls  # noqa: PLC0415
    n = 12
    solved = compared = 0
    for trial in range(300):
        h = 10.0 ** RNG.uniform(-6, 0, n)
        E = RNG.normal(size=(3, n))
        G = np.vstack([np.eye(n), RNG.normal(size=(8, n))])
        G = np.vstack([G, G[RNG.integers(0, len(G), 4)], G[:2] + G[2:4]])  # repeated and dependent rows
        x0 = RNG.uniform(0.0, 1.0, n)
        g = G @ x0 - RNG.uniform(0.0, 0.3, len(G)) * (RNG.uniform(size=len(G)) < 0.6)  # some rows active at x0
        N, b = np.vstack([E, G]), np.r_[E @ x0, g]
        status, x, steps, held = dual_qp(h, N, b, 3, 1e-12, 500)
        assert status == 0, (trial, status)
        solved += 1
        assert np.abs(E @ x - E @ x0).max() < 1e-9 and (G @ x - g).min() > -1e-9
        # optimal: h x = E^T v + G_active^T u with u >= 0 (the KKT conditions, by non-negative least squares)
        act = G @ x - g <= 1e-9
        K = np.hstack([E.T, -E.T, G[act].T])
        mult, res = nnls(K, h * x)
        assert res <= 1e-7 * max(1.0, np.linalg.norm(h * x)), (trial, res)
        ref, flag = _daqp_ineq(h, N, b, 3)
        if flag == 1:  # DAQP, where its own search ends on these rows
            compared += 1
            np.testing.assert_allclose(x, ref, rtol=1e-5, atol=1e-7)
        assert held[:3].all() and np.linalg.matrix_rank(N[held]) == held.sum()  # independent rows held
    assert solved == 300 and compared >= 250
    # infeasible: x_0 >= 1 and x_0 + x_1 <= 0.5 with x_1 >= 0
    h = np.ones(3)
    N = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [-1.0, -1.0, 0.0], [0.0, 1.0, 0.0]])
    b = np.array([0.2, 1.0, -0.5, 0.0])
    assert dual_qp(h, N, b, 1, 1e-12, 500)[0] == 1
    assert _daqp_ineq(h, N, b, 1)[1] != 1


def _capacity_problems(n_samples):
    """The capacity problems (A, D, C, f0g, fibres) of a stream of the default preset."""
    from shoulder_ros.model import ShoulderModel  # noqa: PLC0415
    from shoulder_ros.model.stream import DEFAULT_JOINT_NAMES, StabilityStream  # noqa: PLC0415
    from shoulder_ros.motions import varied_motion  # noqa: PLC0415

    model = ShoulderModel.from_config()
    stream = StabilityStream(model)
    t, q = varied_motion(n_samples, 1000.0, seed=5)
    got = []
    for tk, qk in zip(t, q):
        stream.process(int(tk * 1e9) + 10**9, list(DEFAULT_JOINT_NAMES), list(qk))
        last = stream.solver_state.cap_last
        if last is not None and (not got or last is not got[-1]):
            got.append(last)
    return model, got


def test_capacity_is_the_qp_optimum_and_independent_of_the_working_set():
    # compiled.capacity_used (exact search from the last working set, else the dual method and the
    # search from its answer) against DAQP with tight tolerances, and the same bits from any start
    from shoulder_ros.model.compiled import capacity_used  # noqa: PLC0415
    from shoulder_ros.model.core import CAPACITY_MAX  # noqa: PLC0415
    model, problems = _capacity_problems(1500)
    n = len(model.muscle_names)
    assert len(problems) > 1000
    warm = np.zeros((3, n + 2), dtype=bool)
    out, status = np.empty(1), np.empty(1, dtype=np.int64)
    seen = np.zeros(5, dtype=int)
    for A, D, C, f0g, (fa, fp) in problems:
        args = (A[None], D[None], C[None], f0g[None], fa, fp, model._cap_rows, model._cap_bounds, model._cap_bounds0,
                model._cap_params)
        capacity_used(*args, warm, out, status)
        s, code = float(out[0]), int(status[0])
        seen[code] += 1
        cold = np.zeros_like(warm)
        out2, status2 = np.empty(1), np.empty(1, dtype=np.int64)
        capacity_used(*args, cold, out2, status2)
        assert out2[0] == s  # bit for bit, whichever working set it started from
        assert code == 1 or np.array_equal(cold, warm)  # the optimum's working set (kept when infeasible)
        Ac, bu, bl = model._cap_A.copy(), model._cap_bu.copy(), model._cap_bl.copy()
        model._capacity_fill(Ac, bu, bl, A, D, C, f0g, (fa, fp))
        x, _, flag, _ = daqp.solve(model._cap_H, model._cap_f, Ac, bu, bl, model._cap_sense, primal_tol=1e-12,
                                   dual_tol=1e-12)
        if code == 1:
            assert flag != 1 and s == CAPACITY_MAX
            continue
        assert code in (0, 3) and flag == 1
        assert abs(s - x[n]) <= (1e-9 if s <= 1.0 else 1e-6 * s), (s, x[n])
    assert seen[0] > 500 and seen[1] > 0 and seen[3] > 0  # all three ways taken on this motion


@pytest.mark.parametrize("batch", [False, True])
def test_capacity_hands_a_sample_the_compiled_solves_do_not_end_to_daqp(batch):
    # no steps allowed to the search and the dual method: every capacity problem goes to DAQP,
    # counted as a QP solver call, with the same capacity
    from shoulder_ros.model import ShoulderModel  # noqa: PLC0415
    from shoulder_ros.motions import varied_motion  # noqa: PLC0415

    t, q = varied_motion(120, 1000.0, seed=3)
    model, starved = ShoulderModel.from_config(), ShoulderModel.from_config()
    params = starved._cap_params.copy()
    params[4:] = 0
    object.__setattr__(starved, "_cap_params", params)  # the model is immutable; a test's stand-in
    if batch:
        runs = [m.solve_batch(t, q) for m in (model, starved)]
        (s_ref, n_ref), (s_got, n_got) = ((np.asarray(r.anterior_capacity), np.asarray(r.qp_solves)) for r in runs)
    else:
        def stream(m):
            st = m.new_state()
            rs = [m.solve(qk, np.zeros(3), np.zeros(3), solver_state=st) for qk in q]
            return np.array([float(r.anterior_capacity) for r in rs]), np.array([int(r.qp_solves) for r in rs])
        (s_ref, n_ref), (s_got, n_got) = stream(model), stream(starved)
    np.testing.assert_allclose(s_got, s_ref, rtol=1e-6, atol=1e-9)
    assert np.all(n_got >= n_ref + 1)  # one DAQP call more per sample
