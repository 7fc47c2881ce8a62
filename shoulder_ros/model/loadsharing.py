"""Load sharing: muscle forces that balance the required moment with least squared stress.

Problem (the paper's Eq. 7 and Eq. 8 merged into one bounded quadratic programme):

    minimise   sum_j (F_j / PCSA_j)^2
    subject to B F = D,   0 <= F <= k PCSA

with B (3 x 6) the moment of each muscle per newton about the joint centre and D the moment the
muscles must supply. It is solved in normalised variables a = F / F_max (F_max = k PCSA), where
the objective is sum a_j^2 (k only enters through the bounds) and the constraint A a = D with
A = B diag(F_max).

1. Closed form (Eq. 7): a = A^T (A A^T)^-1 D. Used when it satisfies the bounds.
2. Otherwise the bounded QP, solved with OSQP (set up once, updated per sample, warm started,
   polished). The active set OSQP finds is then refined by solving the equality-constrained
   problem on the free variables exactly and checking the KKT conditions, so the result is
   exact to rounding and independent of the warm start.
3. When no forces within the bounds balance D (a load beyond the muscles' capacity, or an
   adduction demand: the six lines include no adductor), the best effort is lexicographic and
   therefore unique: first the least moment residual |A a - D| over the box (its image
   D* = A a* is unique), then the least stress among the forces reaching D*. D* depends
   continuously on D, and so do the forces. Feasibility is decided by that first stage, and
   both stages are solved with DAQP, a dual active-set method that is exact and certifies
   infeasibility in microseconds (OSQP, an ADMM method, needs hundreds of iterations, i.e.
   milliseconds, to certify it, and would stall a live stream).

Every returned force is finite and within the bounds.
"""

from __future__ import annotations

import enum
import functools
import math
from dataclasses import dataclass

import numpy as np
import osqp
import scipy.sparse as sp

from .compiled import exact_qp, refine_active_set, residual, share_exact

__all__ = ["SolveStatus", "LoadSharingResult", "LoadSharingSolver", "solve_many", "RegionLoadSharing"]


class SolveStatus(enum.IntEnum):
    """How the muscle forces were found (values shared with the StabilityEstimate message)."""

    CLOSED_FORM = 0  #: Eq. 7, no bound active
    BOUNDED = 1  #: bounded QP, some bound active, balance met
    BEST_EFFORT = 2  #: balance impossible within the bounds: least residual, then least stress
    FAILED = 3  #: the solver failed; forces are zero (finite) and the estimate is invalid


@dataclass
class LoadSharingResult:
    a: np.ndarray  # (6,) normalised forces F / F_max in [0, 1]
    status: SolveStatus
    residual: float  # N m, |A a - D|
    qp_solves: int  # number of OSQP solves used (0 for the closed form)


_OK = (osqp.SolverStatus.OSQP_SOLVED, osqp.SolverStatus.OSQP_SOLVED_INACCURATE)
#: how far an exact active-set solution may pass a bound, or a bound's multiplier have the wrong
#: sign, and still pass the KKT test (normalised forces)
KKT_SLACK = 1e-9
#: a 3x3 Gram matrix counts as singular below this determinant relative to its mean diagonal cubed
SINGULAR_DET = 1e-12
#: steps of the constrained problem's exact active-set search before DAQP takes over
REGION_SEARCH_STEPS = 40


def _dense_csc(blocks_rows: int, cols: int):
    """Column-major index arrays of a dense (rows x cols) CSC pattern."""
    indices = np.tile(np.arange(blocks_rows, dtype=np.int64), cols)
    indptr = np.arange(0, blocks_rows * cols + 1, blocks_rows, dtype=np.int64)
    return indices, indptr


class LoadSharingSolver:
    """Bounded least-squared-stress load sharing for ``n`` muscles and 3 moment equations.

    Parameters
    ----------
    n : number of muscles.
    tol_residual : a solution counts as balancing D when |A a - D| <= tol_residual [N m].
    eps : OSQP absolute and relative tolerances (normalised variables).
    max_iter : OSQP iteration limit per solve.
    """

    def __init__(self, n: int = 6, *, tol_residual: float = 1e-7, eps: float = 1e-9, max_iter: int = 20000):
        self.n = n
        self.tol_residual = float(tol_residual)
        settings = dict(verbose=False, polishing=True, warm_starting=True, eps_abs=eps, eps_rel=eps,
                        eps_prim_inf=1e-7, eps_dual_inf=1e-7, max_iter=max_iter, polish_refine_iter=5)
        # QP 1: min 1/2 |a|^2  s.t. [A; I] a in [D; 0] .. [D; 1]. Dense A block, fixed pattern.
        rows = 3 + n
        indices = np.concatenate([np.r_[0:3, 3 + j] for j in range(n)]).astype(np.int64)
        indptr = np.arange(0, 4 * n + 1, 4, dtype=np.int64)
        self._Ax = np.zeros(4 * n)
        self._Ax[3::4] = 1.0
        self._l1 = np.r_[np.zeros(3), np.zeros(n)]
        self._u1 = np.r_[np.zeros(3), np.ones(n)]
        # OSQP is set up on its first use (most streams never need it; its setup costs about
        # 0.7 ms, more than a whole sample)
        self._qp_setup = (rows, indices, indptr, settings)
        self._qp = None
        # the warm start: the active set of the last bounded solve as boolean masks (lower,
        # upper), used by the compiled exact solutions (.compiled.share_exact) when _warm
        self._warm = False
        self._lo, self._up = np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)
        self.osqp_solves = 0  # OSQP solves so far (for benchmarks)
        # best effort (DAQP): box bounds as simple bounds, then the moment rows as ranges
        import daqp  # noqa: PLC0415

        self._daqp = daqp
        self._no_rows = np.zeros((0, n))
        self._ones, self._zeros = np.ones(n), np.zeros(n)
        self._eye = np.eye(n)
        self._box_sense = np.zeros(n, dtype=np.int32)
        self._range_sense = np.zeros(n + 3, dtype=np.int32)

    @property
    def active_set(self):
        """The warm start's active set, (lower, upper) index tuples of the last bounded solve, or
        None. Assigning one saved earlier makes the next solves start from it (a stream's
        snapshot and restore); OSQP's iterates are not part of it."""
        if not self._warm:
            return None
        return tuple(np.flatnonzero(self._lo).tolist()), tuple(np.flatnonzero(self._up).tolist())

    @active_set.setter
    def active_set(self, value):
        if value is not None and not (isinstance(value, tuple) and len(value) == 2
                                      and all(isinstance(x, tuple) for x in value)):
            raise ValueError(f"active_set must be None or (lower, upper) tuples of indices, got {value!r}")
        if value is None:
            self._warm = False
            return
        lo, up = np.zeros(self.n, dtype=bool), np.zeros(self.n, dtype=bool)
        lo[list(value[0])] = True
        up[list(value[1])] = True
        self._set_active(lo, up)

    def _set_active(self, lower, upper):
        """The warm start from the masks of an active set."""
        self._lo, self._up, self._warm = lower, upper, True

    def reset(self):
        """Forget the warm start: the active set and OSQP's iterates (OSQP stays set up)."""
        self._warm = False
        self.osqp_solves = 0
        if self._qp is not None:
            self._qp.warm_start(x=np.zeros(self.n), y=np.zeros(3 + self.n))

    def _osqp(self):
        """The OSQP problem of the bounded QP, set up on first use."""
        if self._qp is None:
            rows, indices, indptr, settings = self._qp_setup
            n = self.n
            A1 = sp.csc_matrix((np.ones(4 * n), indices, indptr), shape=(rows, n))
            P1 = sp.csc_matrix(sp.eye(n, format="csc"))
            qp = osqp.OSQP()
            qp.setup(P1, np.zeros(n), A1, np.r_[np.zeros(3), np.zeros(n)], np.r_[np.zeros(3), np.ones(n)], **settings)
            self._qp = qp
        return self._qp

    # -- helpers -----------------------------------------------------------------------------
    def _refine(self, A, D, a):
        """Exact optimum near ``a`` (OSQP's solution): a short active-set search
        (:func:`.compiled.refine_active_set`: the bounds ``a`` meets or violates within 1e-7
        start it; each step solves the equality-constrained problem on the free variables
        exactly and moves the most violating variable into or out of the active set, until the
        KKT conditions hold). Returns None when no exact optimum is found within 12 steps (the
        caller keeps OSQP's answer)."""
        found, x, lo, up = refine_active_set(A, D, a, 1e-7, 12, KKT_SLACK, SINGULAR_DET)
        if not found:
            return None
        self._set_active(lo, up)
        return x

    def _solve_balanced(self, A, D, delta=0.0):
        """The bounded QP with OSQP for target D (equality relaxed by ``delta``); returns a or None."""
        self.osqp_solves += 1
        self._Ax.reshape(self.n, 4)[:, :3] = A.T
        self._l1[:3] = D - delta
        self._u1[:3] = D + delta
        qp = self._osqp()
        qp.update(Ax=self._Ax, l=self._l1, u=self._u1)
        res = qp.solve(raise_error=False)
        if res.info.status_val not in _OK or res.x is None or not np.all(np.isfinite(res.x)):
            return None
        return np.clip(res.x, 0.0, 1.0)

    def _project(self, A, D):
        """Stage 1 of the best effort: a minimising |A a - D| over the box (DAQP, proximal)."""
        x, _, flag, _ = self._daqp.solve(A.T @ A, -(A.T @ D), self._no_rows, self._ones, self._zeros, self._box_sense,
                                         eps_prox=-1e-6)
        if flag != 1 or not np.all(np.isfinite(x)):
            return None
        return np.clip(x, 0.0, 1.0)

    def _least_stress(self, A, D, delta):
        """Stage 2: least sum a^2 with |A a - D| <= delta per component, within the box (DAQP)."""
        bu = np.r_[self._ones, D + delta]
        bl = np.r_[self._zeros, D - delta]
        x, _, flag, _ = self._daqp.solve(self._eye, self._zeros, A, bu, bl, self._range_sense)
        if flag != 1 or not np.all(np.isfinite(x)):
            return None
        return np.clip(x, 0.0, 1.0)

    # -- public ------------------------------------------------------------------------------
    def solve(self, A, D) -> LoadSharingResult:
        """Normalised forces for the moment constraint ``A a = D`` (A: (3, n), D: (3,) N m).

        Order of attempts: the exact optimum on the active set of the previous solve; the
        closed form; the exact optimum on the active set the closed form suggests; the exact
        active-set search from there (:meth:`_refine`; each accepted only if it passes the KKT
        test, so the result is the unique optimum either way, whatever the history); the feasibility
        stage (least residual over the box, DAQP); OSQP on the bounded QP when feasible; the
        best effort otherwise. ``A`` may be an array or three lists (rows). ``qp_solves``
        counts the QP solver calls (OSQP or DAQP) used for this sample.
        """
        A = np.ascontiguousarray(A, dtype=float)
        D = np.ascontiguousarray(D, dtype=float)
        tol = self.tol_residual
        # The previous sample's active set first (a stream's usual case), then the closed form,
        # the active set it suggests and the exact search from there (.compiled.share_exact).
        # Each is accepted only if it passes the KKT test, so it is the unique optimum; with no
        # bound active it is the closed form itself.
        code, a, status, r, lo, up = share_exact(A, D, self._lo, self._up, self._warm, tol, KKT_SLACK,
                                                 SINGULAR_DET)
        if code == 1:
            return LoadSharingResult(a, SolveStatus(status), r, 0)
        if code == 2 or code == 3:
            self._set_active(lo, up)
        if code == 2:
            return LoadSharingResult(a, SolveStatus(status), r, 0)
        # Feasibility: the least residual over the box (zero when D can be balanced).
        p = self._project(A, D)
        solves = 1
        if p is None:
            return LoadSharingResult(np.zeros(self.n), SolveStatus.FAILED, residual(A, np.zeros(self.n), D), solves)
        D_star = A @ p
        feasible = residual(A, p, D) <= tol
        if feasible:
            solves += 1
            x = self._solve_balanced(A, D)
            refined = None if x is None else self._refine(A, D, x)
            if refined is not None:
                r = residual(A, refined, D)
                if r <= tol:
                    return LoadSharingResult(refined, SolveStatus.BOUNDED, r, solves)
            # OSQP's answer could not be made exact: the exact dual active-set solution instead,
            # so that the result never depends on OSQP's iterates (nor on the warm start)
            solves += 1
            x = self._least_stress(A, D, 1e-12 * (1.0 + np.abs(D)))
            if x is not None:
                r = residual(A, x, D)
                if r <= tol:
                    return LoadSharingResult(x, SolveStatus.BOUNDED, r, solves)
        # Best effort: least stress among the forces reaching D* (lexicographic, unique).
        self._warm = False
        solves += 1
        x = self._least_stress(A, D_star, 1e-9 * (1.0 + np.abs(D_star)))
        if x is None:
            x = p
        return LoadSharingResult(x, SolveStatus.BEST_EFFORT, residual(A, x, D), solves)


def solve_many(solver: "LoadSharingSolver", A, D, max_iter: int = 12):
    """:meth:`LoadSharingSolver.solve` for many samples at once: A (N, 3, n), D (N, 3).

    The closed form and an exact active-set search (from the bounds the closed form violates;
    each step moves the most violating variable into or out of the active set, as
    :meth:`LoadSharingSolver._refine` does) run vectorised over all samples. A sample is
    accepted only when its solution passes the KKT test, so it is the unique optimum, the
    result of the per-sample method up to rounding; the samples left (no exact solution within
    ``max_iter`` steps, fewer than three free variables, infeasible) go through ``solver.solve``.
    Returns (a (N, n), status (N,), residual (N,), qp_solves (N,)).
    """
    A = np.asarray(A, dtype=float)
    D = np.asarray(D, dtype=float)
    N, _, n = A.shape
    act = np.zeros((N, n))
    status = np.full(N, int(SolveStatus.BOUNDED), dtype=np.int64)
    qps = np.zeros(N, dtype=np.int64)
    slack, tol = KKT_SLACK, solver.tol_residual
    lower = np.zeros((N, n), dtype=bool)
    upper = np.zeros((N, n), dtype=bool)
    todo = np.ones(N, dtype=bool)
    for it in range(max_iter + 1):
        idx = np.flatnonzero(todo)
        if idx.size == 0:
            break
        L, U = lower[idx], upper[idx]
        free = ~(L | U)
        Ai = A[idx]
        Af = Ai * free[:, None, :]
        b = D[idx] - (Ai * U[:, None, :]).sum(axis=-1)
        M = Af @ np.swapaxes(Af, -1, -2)
        tr = np.trace(M, axis1=-2, axis2=-1) / 3.0
        regular = (np.linalg.det(M) > SINGULAR_DET * tr**3) & (free.sum(axis=-1) >= 3)
        g = np.zeros((idx.size, n))
        if regular.any():
            lam = np.linalg.solve(M[regular], b[regular][..., None])[..., 0]
            g[regular] = np.einsum("kij,ki->kj", Ai[regular], lam)
        # violation of each variable: primal for the free ones, the multiplier's sign for the bound ones
        viol = np.where(free, np.maximum(-g, g - 1.0), np.where(L, g, 1.0 - g))
        worst = viol.argmax(axis=-1)
        ok = regular & (viol.max(axis=-1) <= slack)
        if it == 0:  # the closed form: accept where it is inside the bounds, else start from its violations
            cf_in = ok
            lower[idx] = regular[:, None] & (g < 0.0)
            upper[idx] = regular[:, None] & (g > 1.0)
            ok_idx = idx[cf_in]
            status[ok_idx] = int(SolveStatus.CLOSED_FORM)
            act[ok_idx] = np.clip(g[cf_in], 0.0, 1.0)
            todo[ok_idx] = False
            todo[idx[~regular]] = False  # singular: per-sample method
            status[idx[~regular]] = -1
            continue
        ok_idx = idx[ok]
        a = np.where(free[ok], np.clip(g[ok], 0.0, 1.0), np.where(U[ok], 1.0, 0.0))
        act[ok_idx] = a
        todo[ok_idx] = False
        bad = idx[~regular]
        status[bad] = -1
        todo[bad] = False
        # move the most violating variable of the others
        mv_idx = np.flatnonzero(~ok & regular)
        rows, cols = idx[mv_idx], worst[mv_idx]
        was_free = free[mv_idx, cols]
        go_low = was_free & (g[mv_idx, cols] < 0.0)
        go_up = was_free & ~go_low
        lower[rows[go_low], cols[go_low]] = True
        upper[rows[go_up], cols[go_up]] = True
        lower[rows[~was_free], cols[~was_free]] = False
        upper[rows[~was_free], cols[~was_free]] = False
    status[todo] = -1
    resid = np.linalg.norm(np.einsum("nij,nj->ni", A, act) - D, axis=-1)
    status[(status >= 0) & (resid > tol)] = -1
    for k in np.flatnonzero(status < 0):
        r = solver.solve(A[k], D[k])
        act[k], status[k], resid[k], qps[k] = r.a, int(r.status), r.residual, r.qp_solves
    return act, status, resid, qps


def solve_in_order(solver: "LoadSharingSolver", A, D, first_window: int = 32):
    """:meth:`LoadSharingSolver.solve` on each of many samples in order, A (N, 3, n), D (N, 3):
    the results and the final warm start of the calls one by one, bit for bit.

    A stream keeps its active set for most samples (98 % of a varied motion with the default
    muscles): the warm start's exact solution is tried on a window of the following samples at
    once (:func:`_try_active_set_many`, the arithmetic of the warm start's exact solution in
    :func:`.compiled.share_exact` in the same order, elementwise), accepted up to the first sample it fails on, which goes
    through ``solver.solve``; the window doubles while every sample in it is accepted. Returns
    (a (N, n), status (N,), residual (N,), qp_solves (N,)).
    """
    N, _, n = A.shape
    act = np.empty((N, n))
    status = np.empty(N, dtype=np.int64)
    resid = np.empty(N)
    qps = np.zeros(N, dtype=np.int64)
    k, window = 0, first_window
    while k < N:
        active = solver.active_set
        if active is not None:
            stop = min(N, k + window)
            tried = _try_active_set_many(A[k:stop], D[k:stop], *active, solver.tol_residual)
            if tried is not None:
                ok, x, r = tried
                took = int(np.argmin(ok)) if not ok.all() else stop - k
                act[k:k + took], resid[k:k + took] = x[:took], r[:took]
                status[k:k + took] = int(SolveStatus.BOUNDED if (active[0] or active[1]) else SolveStatus.CLOSED_FORM)
                window = 2 * window if k + took == stop else first_window
                k += took
                if k == N:
                    break
        r = solver.solve(A[k], D[k])
        act[k], status[k], resid[k], qps[k] = r.a, int(r.status), r.residual, r.qp_solves
        k += 1
    return act, status, resid, qps


def _try_active_set_many(A, D, lower, upper, tol: float):
    """The warm start's exact solution (:func:`.compiled.share_exact`) of one active set on many samples, A (N, 3, n),
    D (N, 3): (accepted (N,), a (N, n), residual (N,)), or None when the set leaves fewer than
    three free variables. The same operations in the same order as the float code, elementwise
    over the samples (the float code's running sums as cumulative sums, which add in the same
    order), so the numbers and the decisions are the same bit for bit."""
    n = A.shape[-1]
    layout = _active_layout(n, lower, upper)
    if layout is None:
        return None
    free, lo, hi, is_free, bound_value = layout
    N = A.shape[0]
    b = D.T
    for j in upper:
        b = b - A[:, :, j].T
    b0, b1, b2 = b
    F = A[:, :, free]
    terms = np.zeros((N, 3, 3, len(free) + 1))  # a leading zero: the float sums start at 0.0
    np.multiply(F[:, :, None, :], F[:, None, :, :], out=terms[..., 1:])
    M = np.cumsum(terms, axis=-1)[..., -1]  # the Gram matrix, summed in muscle order
    a, b_, c, d, e, f = M[:, 0, 0], M[:, 0, 1], M[:, 0, 2], M[:, 1, 1], M[:, 1, 2], M[:, 2, 2]
    # the 3x3 solve by cofactors (compiled._spd3)
    c00 = d * f - e * e
    c01 = c * e - b_ * f
    c02 = b_ * e - c * d
    det = a * c00 + b_ * c01 + c * c02
    scale = (a + d + f) / 3.0
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        regular = (det > SINGULAR_DET * scale * scale * scale) & np.isfinite(det)
        c11 = a * f - c * c
        c12 = b_ * c - a * e
        c22 = a * d - b_ * b_
        inv = 1.0 / det
        l0 = ((c00 * b0 + c01 * b1 + c02 * b2) * inv)[:, None]
        l1 = ((c01 * b0 + c11 * b1 + c12 * b2) * inv)[:, None]
        l2 = ((c02 * b0 + c12 * b1 + c22 * b2) * inv)[:, None]
        g = l0 * A[:, 0, :] + l1 * A[:, 1, :] + l2 * A[:, 2, :]  # A^T lambda
        ok = regular & ~((g < lo) | (g > hi)).any(axis=1)  # the free ones in the box, the bound ones' signs
        out = np.where(is_free, np.minimum(np.maximum(g, 0.0), 1.0), bound_value)
        terms = np.zeros((N, 3, n + 1))
        np.multiply(A, out[:, None, :], out=terms[..., 1:])
        e_ = np.cumsum(terms, axis=-1)[..., -1] - D  # |A a - D|, rows summed in muscle order
        e_ = e_ * e_
        r = np.sqrt(((0.0 + e_[:, 0]) + e_[:, 1]) + e_[:, 2])
        ok &= ~(r > tol)
    return ok, out, r


@functools.lru_cache(maxsize=4096)
def _active_layout(n: int, lower, upper):
    """For an active set of ``n`` variables: (free indices, lower and upper limits of the exact
    solution's entries that pass the KKT test (:meth:`LoadSharingSolver._kkt`'s), which entries
    are free, the bound entries' values), or None with fewer than three free variables; kept
    for the sets met before (the arrays are shared: read only)."""
    free = [j for j in range(n) if j not in lower and j not in upper]
    if len(free) < 3:
        return None
    lo, hi = np.full(n, -KKT_SLACK), np.full(n, 1.0 + KKT_SLACK)
    lo[list(lower)], hi[list(lower)] = -np.inf, KKT_SLACK
    lo[list(upper)], hi[list(upper)] = 1.0 - KKT_SLACK, np.inf
    is_free = np.zeros(n, dtype=bool)
    is_free[free] = True
    bound_value = np.zeros(n)
    bound_value[list(upper)] = 1.0
    for x in (lo, hi, is_free, bound_value):
        x.flags.writeable = False
    return tuple(free), lo, hi, is_free, bound_value


@dataclass
class RegionResult:
    a: np.ndarray  # (6,) normalised forces
    feasible: bool  # the force direction could be kept inside the polygon
    qp_solves: int


class RegionLoadSharing:
    """Load sharing that keeps the contact-force direction in the stability region.

    The contact force on the glenoid is affine in the normalised forces, f = C a + f0 (glenoid
    frame); the region is the polygonal cone G f >= 0 (:func:`.stability.region_polygon`),
    i.e. ``H a >= h`` with H = G C / BW and h = -G f0 / BW (rows scaled to body weights BW).

    * constrained: minimise sum a^2 subject to A a = D, 0 <= a <= 1 and H a >= h;
    * penalty: minimise sum a^2 + w sum s^2 subject to A a = D, 0 <= a <= 1, H a + s >= h,
      s >= 0 (s: how far the force lies outside each face, in body weights; zero cost inside).

    When no bounded forces keep the force inside (the constrained problem is infeasible), the
    answer is the penalty solution with a very large weight (``w_infeasible``): the least
    violation, then the least stress, and ``feasible`` is False.

    These small dense problems are solved with DAQP, a dual active-set method: the solutions
    are exact (active-set, no iteration tolerance) and infeasibility is detected exactly, in
    microseconds. (An ADMM solver such as OSQP needs hundreds to thousands of iterations to
    certify infeasibility, which happens here for a fifth of the samples of a slow abduction.)
    """

    def __init__(self, n: int, sides: int, penalty_weight: float, *, w_infeasible: float = 1e6,
                 tol_feasible: float = 1e-7):
        import daqp  # noqa: PLC0415 - only needed when a region mode or the demand is used

        self._daqp = daqp
        self.n, self.k = n, sides
        self.penalty_weight = float(penalty_weight)
        self.w_infeasible = float(w_infeasible)
        self.tol_feasible = float(tol_feasible)
        k = sides
        # constrained: simple bounds on a, then [A (equalities); H (inequalities)]
        self._c_H = np.eye(n)
        self._c_f = np.zeros(n)
        self._c_A = np.zeros((3 + k, n))
        self._c_bu = np.r_[np.ones(n), np.zeros(3), np.full(k, 1e30)]
        self._c_bl = np.r_[np.zeros(n), np.zeros(3), np.zeros(k)]
        self._c_sense = np.r_[np.zeros(n), np.full(3, 5), np.zeros(k)].astype(np.int32)
        self._pen = {}
        # the constrained problem's working set (bounds at 0, at 1, polygon faces held) of the
        # last solve, where the exact search (.compiled.exact_qp) starts
        self.reset()
        self._zeros, self._ones = np.zeros(n), np.ones(n)

    @property
    def working_set(self):
        """The constrained problem's working set of the last solve, where the next exact search
        starts: (lower, upper, faces) boolean masks (copies)."""
        return self._lo.copy(), self._up.copy(), self._faces.copy()

    @working_set.setter
    def working_set(self, value):
        lo, up, fa = (np.array(x, dtype=bool) for x in value)
        if lo.shape != (self.n,) or up.shape != (self.n,) or fa.shape != (self.k,):
            raise ValueError(f"working_set must be masks of shapes ({self.n},), ({self.n},), ({self.k},)")
        self._lo, self._up, self._faces = lo, up, fa

    def reset(self):
        """Forget the working set (the next search starts from nothing held)."""
        self._lo, self._up, self._faces = (np.zeros(self.n, dtype=bool), np.zeros(self.n, dtype=bool),
                                           np.zeros(self.k, dtype=bool))

    def _penalty_problem(self, w):
        """Arrays of the penalty QP for weight ``w`` (built on first use)."""
        if w not in self._pen:
            n, k = self.n, self.k
            H = np.diag(np.r_[np.ones(n), np.full(k, w)])
            A = np.zeros((3 + k, n + k))
            A[3:, n:] = np.eye(k)
            bu = np.r_[np.ones(n), np.full(k, 1e30), np.zeros(3), np.full(k, 1e30)]
            bl = np.r_[np.zeros(n), np.zeros(k), np.zeros(3), np.zeros(k)]
            sense = np.r_[np.zeros(n + k), np.full(3, 5), np.zeros(k)].astype(np.int32)
            self._pen[w] = (H, np.zeros(n + k), A, bu, bl, sense)
        return self._pen[w]

    def inside(self, H, h, a) -> bool:
        return bool(np.all(H @ a - h >= -self.tol_feasible))

    def constrained(self, A, D, H, h) -> RegionResult:
        """Least squared activations balancing D (``A a = D``) with the force inside the polygon
        (``H a >= h``), within the bounds: first the exact active-set search from the last
        working set (:func:`.compiled.exact_qp`, KKT-checked, so the unique optimum, no QP
        solver), else DAQP then the exact solution on its active set (:func:`_polish`); when
        infeasible, the penalty solution with a large weight (``feasible`` False)."""
        found, a, lo, up, fa = exact_qp(A, D, H, h, self._zeros, self._ones, self._ones, self._lo, self._up, self._faces,
                                        self.tol_feasible, KKT_SLACK, REGION_SEARCH_STEPS)
        if found:
            self._lo, self._up, self._faces = lo, up, fa
            return RegionResult(a, True, 0)
        n = self.n
        self._c_A[:3] = A
        self._c_A[3:] = H
        self._c_bu[n:n + 3] = D
        self._c_bl[n:n + 3] = D
        self._c_bl[n + 3:] = h
        x, _, flag, _ = self._daqp.solve(self._c_H, self._c_f, self._c_A, self._c_bu, self._c_bl, self._c_sense)
        if flag == 1 and np.all(np.isfinite(x)):
            a = _polish(A, D, H, h, np.clip(x, 0.0, 1.0), self.tol_feasible)
            # the next search starts from this solution's working set
            self._lo, self._up, self._faces = a <= 1e-9, a >= 1.0 - 1e-9, H @ a - h <= 1e-9
            return RegionResult(a, True, 1)
        a, solves = self._penalty(A, D, H, h, self.w_infeasible)
        return RegionResult(a, False, 1 + solves)

    def penalty(self, A, D, H, h, w=None) -> RegionResult:
        """Penalty-mode solution; ``a`` is None when the solver fails."""
        w = self.penalty_weight if w is None else w
        a, solves = self._penalty(A, D, H, h, w)
        return RegionResult(a, a is not None and self.inside(H, h, a), solves)

    def _penalty(self, A, D, H, h, w):
        n, k = self.n, self.k
        Hq, f, Ac, bu, bl, sense = self._penalty_problem(float(w))
        Ac[:3, :n] = A
        Ac[3:, :n] = H
        bu[n + k:n + k + 3] = D
        bl[n + k:n + k + 3] = D
        bl[n + k + 3:] = h
        x, _, flag, _ = self._daqp.solve(Hq, f, Ac, bu, bl, sense)
        if flag == 1 and np.all(np.isfinite(x[:n])):
            return np.clip(x[:n], 0.0, 1.0), 1
        return None, 1


def _polish(A, D, H, h, a, tol):
    """The exact minimum-norm solution on the active set of a near-optimal region solution ``a``.

    DAQP's answer meets the equalities to its own tolerance (about 1e-5 N m here) and leaves its
    active faces over-satisfied by as much; the solution of the equality-constrained problem on
    the same active set (bounds at 0 or 1 and the polygon faces met with equality fixed, the rest
    free) is exact to rounding. The faces within 1e-9, then 1e-6, then 1e-4 body weights of being
    met are tried as the active set; the first solution that keeps every bound and face and
    balances better is returned, otherwise ``a`` stands.
    """
    r0 = A @ a - D
    r0 = math.sqrt(r0 @ r0)
    if r0 < 1e-9:
        return a
    lo, hi = a <= 1e-9, a >= 1.0 - 1e-9
    fixed = lo | hi
    free = ~fixed
    if not free.any():
        return a
    a_fix = np.where(hi, 1.0, 0.0)
    slack = H @ a - h
    for face_tol in (1e-9, 1e-6, 1e-4):
        act = slack <= face_tol
        E = np.vstack([A[:, free], H[act][:, free]])
        e = np.r_[D - A[:, fixed] @ a_fix[fixed], h[act] - H[act][:, fixed] @ a_fix[fixed]]
        try:  # the minimum-norm solution of E x = e: x = E^T (E E^T)^-1 e (E of full row rank)
            x = E.T @ np.linalg.solve(E @ E.T, e)
        except np.linalg.LinAlgError:
            continue
        b = a_fix.copy()
        b[free] = x
        if (np.all(np.isfinite(b)) and b.min() >= -1e-12 and b.max() <= 1.0 + 1e-12 and (H @ b - h).min() >= -tol
                and np.linalg.norm(A @ b - D) < r0):
            return np.clip(b, 0.0, 1.0)
    return a
