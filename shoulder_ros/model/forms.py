"""How the kernel's quantities are held and combined, for one sample or a batch.

The kernel (:meth:`.core.ShoulderModel._kernel`) is written once, in stages, over a *form*:

* :data:`ONE` (one sample): a sample's numbers are floats (:data:`.vec3.FLOAT`), its
  rotations rows of floats;
* :data:`MANY` (N samples): a sample's numbers are (N, 1) columns (:data:`.vec3.ARRAY`).

The work over the muscles runs compiled (:mod:`.compiled`): one function for both forms, taking
arrays with a leading sample axis (one sample is a batch of one). A form's methods are the only
places where the two differ: how their numbers become those arrays and back, how the samples
that need the region's solve are picked and solved one by one, and how a sample's numbers
become result fields. Every expression of the physics is written once: in the stages (float or
array arithmetic on a sample's few numbers) or in the compiled functions.
"""

from __future__ import annotations

import numpy as np

from .loadsharing import SolveStatus
from .vec3 import ARRAY, FLOAT
from .compiled import kernel_paths, kernel_paths_into

__all__ = ["ONE", "MANY"]

_ZERO3 = np.zeros(3)
_ZERO3.flags.writeable = False


def _points(c):
    """Point components (x, y, z), each (M,) or (N, M), as one (1, M, 3) or (N, M, 3) array (an
    (N, M, 3) array as it is)."""
    if isinstance(c, np.ndarray):
        return np.ascontiguousarray(c)
    p = np.stack(np.broadcast_arrays(*c), -1)
    return np.ascontiguousarray(p if p.ndim == 3 else p[None])


class _One:
    """One sample: floats, per-muscle lists."""

    #: elementary functions of the sample's numbers
    m = FLOAT
    batch = False

    @staticmethod
    def as_matrices(R):
        """A matrix in rows as the compiled stages take it: (1, 3, 3)."""
        return np.array(R)[None]

    @staticmethod
    def paths(R_sh, R_gh, origins_s, insertions, centre, radius, fmax):
        """The muscle paths of the sample (:func:`.compiled.kernel_paths`; ``R_sh``, ``R_gh`` rows,
        ``origins_s`` (scapula frame) and ``insertions`` (humerus frame) (M, 3) arrays or lists of
        triples, or (1, M, 3) arrays): the fields of ``core._Paths``, length (M,), wrapped (M,), moments r x d and lines
        of action in the glenoid frame (1, M, 3), A (3, M), C (3, M), the lines' anterior and
        superior angles (1, M), the two rotations (1, 3, 3)."""
        R, G = _One.as_matrices(R_sh), _One.as_matrices(R_gh)
        o = np.asarray(origins_s, dtype=float)
        M = o.shape[-2]
        length, wrapped, ap, si = np.empty(M), np.empty(M, dtype=bool), np.empty((1, M)), np.empty((1, M))
        dg, mom, A, C = np.empty((1, M, 3)), np.empty((1, M, 3)), np.empty((3, M)), np.empty((3, M))
        kernel_paths_into(R, G, o if o.ndim == 3 else o[None], np.asarray(insertions, dtype=float)[None], centre,
                          radius, fmax, length[None], wrapped[None], dg, mom, A[None], C[None], ap, si)
        return length, wrapped, mom, dg, A, C, ap, si, R, G

    @staticmethod
    def array(x):
        """A matrix (an array already: as it is) or a vector (a float triple) as an array, (3, M) or (3,)."""
        return x if isinstance(x, np.ndarray) else np.array(x, dtype=float)

    @staticmethod
    def field(x):
        """A sample's number as a result field."""
        return x

    @staticmethod
    def lead(x):
        """A per-muscle array of the sample, (M,), with the leading sample axis of the compiled stages: (1, M)."""
        return x[None]

    @staticmethod
    def vector_rows(*vs):
        """Vectors (float triples) as the compiled stages take them: one, (1, 3); several, (1, k, 3)."""
        return np.array([vs[0]] if len(vs) == 1 else [vs], dtype=float)

    @staticmethod
    def scalar_rows(*xs):
        """The sample's load-sharing numbers (status, residual, region feasible, demand (3,),
        capacity used) as one (1, 7) row."""
        status, resid, feasible, demand, capacity = xs
        d0, d1, d2 = demand.tolist()
        return np.array([[status, resid, feasible, d0, d1, d2, capacity]], dtype=float)

    @staticmethod
    def fields(rows_, slices, flags, gvalid, state):
        """The compiled measures of the sample as result fields: the views of ``slices`` into its
        row, its flags as bools (the last, saturated, as numpy's), the groups' locus flags (G,),
        the state as an int."""
        r, fl = rows_[0], flags[0]
        bools = fl.tolist()
        bools[-1] = fl[-1]
        return [r[x] for x in slices], bools, gvalid[0], int(state[0])

    @staticmethod
    def columns(x):
        """The numbers of a field (k,) as k result fields (floats)."""
        return x.tolist()

    @staticmethod
    def nothing_more(lead):
        """(region feasible, demand (3,), capacity used, capacity feasible) where no solve says more."""
        return np.True_, _ZERO3, 0.0, np.True_

    @staticmethod
    def outside_region(rows_):
        """The samples to solve for the stability region and their polygon rows, from
        :func:`.compiled.region_rows` of the sample: (indices, H (k, P, M), h (k, P)); k is 0 or 1."""
        todo, H, h = rows_
        return ((0,), H, h) if todo[0] else ((), None, None)

    @staticmethod
    def solve_each(solve, st, todo, act, status, resid, A, D, H, h):
        """``solve(st, a, resid, A, D, H, h)`` -> (a, feasible, demand, resid, solves) for the
        samples ``todo`` of :meth:`outside_region`; the paper solution stands for the others
        (feasible when balanced). Returns those five of the samples' shape."""
        if not todo:
            return act, np.bool_(status <= SolveStatus.BOUNDED), _ZERO3, resid, 0
        a, feasible, demand, resid, solves = solve(st, act, resid, A, D, H[0], h[0])
        return a, np.bool_(feasible), np.array(demand), resid, solves


class _Many:
    """N samples: (N, 1) columns, (N, M) arrays over the muscles."""

    m = ARRAY
    batch = True

    @staticmethod
    def as_matrices(R):
        """Matrices in rows of (N, 1) columns as (N, 3, 3)."""
        return np.ascontiguousarray(np.moveaxis(np.asarray(R, dtype=float)[..., 0], -1, 0))

    @staticmethod
    def paths(R_sh, R_gh, origins_s, insertions, centre, radius, fmax):
        """The same for N samples (``R_sh``, ``R_gh`` rows of (N, 1) columns; ``origins_s`` and
        ``insertions`` components of (M,) or (N, M), or (N, M, 3) arrays): length and wrapped (N, M), the moments and
        lines of action (N, M, 3), A and C (N, 3, M), the angles (N, M), the rotations (N, 3, 3)."""
        R, G = _Many.as_matrices(R_sh), _Many.as_matrices(R_gh)
        length, wrapped, dg, mom, A, C, ap, si = kernel_paths(R, G, _points(origins_s), _points(insertions), centre,
                                                              radius, fmax)
        return length, wrapped, mom, dg, A, C, ap, si, R, G

    @staticmethod
    def array(x):
        """A (N, 3, M) matrix as it is; a vector of (N, 1) columns as (N, 3)."""
        return x if isinstance(x, np.ndarray) else np.hstack(x)

    @staticmethod
    def field(x):
        return x[:, 0] if np.ndim(x) == 2 else x

    @staticmethod
    def lead(x):
        return np.ascontiguousarray(x)

    @staticmethod
    def vector_rows(*vs):
        """Vectors (components of (N, 1) columns): one, (N, 3); several, (N, k, 3)."""
        if len(vs) == 1:
            return np.hstack(vs[0])
        return np.stack([np.hstack(v) for v in vs], 1)

    @staticmethod
    def scalar_rows(*xs):
        status, resid, feasible, demand, capacity = xs
        return np.column_stack([status, resid, feasible, demand, capacity]).astype(float)

    @staticmethod
    def fields(rows_, slices, flags, gvalid, state):
        return [rows_[:, x] for x in slices], [flags[:, k] for k in range(flags.shape[1])], gvalid, state

    @staticmethod
    def columns(x):
        return [x[:, k] for k in range(x.shape[1])]

    @staticmethod
    def nothing_more(lead):
        return np.ones(lead, dtype=bool), np.zeros(lead + (3,)), np.zeros(lead), np.ones(lead, dtype=bool)

    @staticmethod
    def outside_region(rows_):
        todo, H, h = rows_
        idx = np.flatnonzero(todo)
        return idx, H[idx], h[idx]

    @staticmethod
    def solve_each(solve, st, todo, act, status, resid, A, D, H, h):
        """The same, sample by sample."""
        feasible = status <= SolveStatus.BOUNDED
        demand = np.zeros((len(act), 3))
        extra = np.zeros(len(act), dtype=np.int64)
        if len(todo):
            act, resid = act.copy(), np.array(resid, dtype=float)
        for i, k in enumerate(todo.tolist()):
            act[k], feasible[k], demand[k], resid[k], extra[k] = solve(st, act[k], resid[k], A[k], D[k], H[i], h[i])
        return act, feasible, demand, resid, extra


#: the form of one sample
ONE = _One()
#: the form of a batch of samples
MANY = _Many()
