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
   continuously on D, and so do the forces.

Every returned force is finite and within the bounds.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np
import osqp
import scipy.sparse as sp

__all__ = ["SolveStatus", "LoadSharingResult", "LoadSharingSolver"]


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
        A1 = sp.csc_matrix((np.ones(4 * n), indices, indptr), shape=(rows, n))
        P1 = sp.csc_matrix(sp.eye(n, format="csc"))
        self._l1 = np.r_[np.zeros(3), np.zeros(n)]
        self._u1 = np.r_[np.zeros(3), np.ones(n)]
        self._qp = osqp.OSQP()
        self._qp.setup(P1, np.zeros(n), A1, self._l1, self._u1, **settings)
        # QP 2 (best effort, stage 1): min 1/2 a^T A^T A a - (A^T D)^T a  s.t. 0 <= a <= 1.
        tri_idx = np.concatenate([np.arange(j + 1) for j in range(n)]).astype(np.int64)
        tri_ptr = np.r_[0, np.cumsum(np.arange(1, n + 1))].astype(np.int64)
        self._tri = (tri_idx, np.repeat(np.arange(n), np.arange(1, n + 1)))
        P2 = sp.csc_matrix((np.ones(len(tri_idx)), tri_idx, tri_ptr), shape=(n, n))
        self._ls = osqp.OSQP()
        self._ls.setup(P2, np.zeros(n), sp.csc_matrix(sp.eye(n, format="csc")), np.zeros(n), np.ones(n), **settings)

    # -- helpers -----------------------------------------------------------------------------
    @staticmethod
    def closed_form(A, D):
        """Eq. 7 in normalised variables, or None when A A^T is singular."""
        M = A @ A.T
        if not np.all(np.isfinite(M)) or np.linalg.cond(M) > 1e12:
            return None
        return A.T @ np.linalg.solve(M, D)

    def _refine(self, A, D, a, tol=1e-7):
        """Exact solution on OSQP's active set, if it passes the KKT check; else None."""
        lower = a <= tol
        upper = a >= 1.0 - tol
        free = ~(lower | upper)
        if free.sum() < 3:
            return None
        Af = A[:, free]
        b = D - A[:, upper].sum(axis=1)
        M = Af @ Af.T
        if np.linalg.cond(M) > 1e12:
            return None
        lam = np.linalg.solve(M, b)
        g = A.T @ lam  # stationarity: a_free = g_free
        slack = 1e-9
        if np.any(g[free] < -slack) or np.any(g[free] > 1.0 + slack):
            return None
        if np.any(g[lower] > slack) or np.any(g[upper] < 1.0 - slack):
            return None
        out = np.zeros_like(a)
        out[upper] = 1.0
        out[free] = np.clip(g[free], 0.0, 1.0)
        return out

    def _solve_balanced(self, A, D, delta=0.0):
        """QP 1 for target D (equality relaxed by ``delta``); returns a or None."""
        self._Ax.reshape(self.n, 4)[:, :3] = A.T
        self._l1[:3] = D - delta
        self._u1[:3] = D + delta
        self._qp.update(Ax=self._Ax, l=self._l1, u=self._u1)
        res = self._qp.solve(raise_error=False)
        if res.info.status_val not in _OK or res.x is None or not np.all(np.isfinite(res.x)):
            return None
        return np.clip(res.x, 0.0, 1.0)

    def _project(self, A, D):
        """Stage 1 of the best effort: a minimising |A a - D| over the box (or None)."""
        H = A.T @ A
        self._ls.update(Px=H[self._tri], q=-(A.T @ D))
        res = self._ls.solve(raise_error=False)
        if res.info.status_val not in _OK or res.x is None or not np.all(np.isfinite(res.x)):
            return None
        return np.clip(res.x, 0.0, 1.0)

    # -- public ------------------------------------------------------------------------------
    def solve(self, A, D) -> LoadSharingResult:
        """Normalised forces for the moment constraint ``A a = D`` (A: (3, n), D: (3,) N m)."""
        A = np.asarray(A, dtype=float)
        D = np.asarray(D, dtype=float)
        tol = self.tol_residual
        a = self.closed_form(A, D)
        if a is not None and np.all(a >= 0.0) and np.all(a <= 1.0):
            return LoadSharingResult(a, SolveStatus.CLOSED_FORM, float(np.linalg.norm(A @ a - D)), 0)
        solves = 1
        x = self._solve_balanced(A, D)
        if x is not None:
            refined = self._refine(A, D, x)
            x = refined if refined is not None else x
            r = float(np.linalg.norm(A @ x - D))
            if r <= tol:
                return LoadSharingResult(x, SolveStatus.BOUNDED, r, solves)
        # Best effort: least residual first, then least stress at the reachable moment D*.
        solves += 1
        p = self._project(A, D)
        if p is None:
            return LoadSharingResult(np.zeros(self.n), SolveStatus.FAILED, float(np.linalg.norm(D)), solves)
        D_star = A @ p
        solves += 1
        delta = 1e-9 * (1.0 + np.abs(D_star))
        x = self._solve_balanced(A, D_star, delta)
        if x is None or np.linalg.norm(A @ x - D_star) > np.linalg.norm(A @ p - D_star) + 1e-6:
            x = p
        return LoadSharingResult(x, SolveStatus.BEST_EFFORT, float(np.linalg.norm(A @ x - D)), solves)
