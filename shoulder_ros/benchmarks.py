"""Benchmarks of the numerical core: per-sample cost, load sharing, batch throughput, baselines.

Each function runs a measurement and returns a dictionary of figures (times in seconds);
:func:`report` formats them. ``shoulder-stability bench`` and the scripts in ``benchmarks/`` call
these; the live-node and bag parts live with their adapters. Nothing here is a test: the
figures depend on the machine and its load, and are recorded in ``docs/performance.md``.
"""

from __future__ import annotations

import math
import platform
import time

import numpy as np

from .model import ShoulderModel, SolveStatus
from .model.kinematics import ArmState
from .model.stream import DEFAULT_JOINT_NAMES, StabilityStream

__all__ = ["varied_motion", "percentiles", "bench_core", "bench_batch", "bench_slsqp", "machine", "report"]


def machine() -> dict:
    """What the figures were measured on."""
    import os  # noqa: PLC0415

    info = {"python": platform.python_version(), "machine": platform.machine(), "cpus": os.cpu_count()}
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    info["cpu"] = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    try:
        info["load_average"] = os.getloadavg()
    except OSError:
        pass
    return info


def varied_motion(n: int, rate_hz: float = 1000.0, seed: int = 0):
    """A long varied motion: (t, q) with smooth random sweeps over the whole working range.

    Plane of elevation -30..120 deg, elevation 0..160 deg (through the hanging pose),
    axial rotation -70..70 deg, each a sum of incommensurate sinusoids of 0.05-0.8 Hz.
    """
    rng = np.random.default_rng(seed)
    t = np.arange(n) / rate_hz
    q = np.empty((n, 3))
    for i, (lo, hi) in enumerate(((-30.0, 120.0), (0.0, 160.0), (-70.0, 70.0))):
        f = rng.uniform(0.05, 0.8, 3)
        ph = rng.uniform(0, 2 * math.pi, 3)
        s = sum(np.sin(2 * math.pi * fk * t + pk) for fk, pk in zip(f, ph)) / 3.0  # in [-1, 1]
        q[:, i] = np.radians(lo + (hi - lo) * 0.5 * (1.0 + s))
    return t, q


def percentiles(x) -> dict:
    a = np.asarray(x, dtype=float)
    return {"median": float(np.median(a)), "p99": float(np.percentile(a, 99)), "mean": float(a.mean()),
            "max": float(a.max()), "n": int(a.size)}


def bench_core(n: int = 20000, rate_hz: float = 1000.0, **settings) -> dict:
    """Per-sample cost of the core through the stream engine, as the node runs it.

    ``compute`` is the stream's own compute time (rate estimation, kinematics, wrapping,
    dynamics, load sharing, stability) per processed sample; ``process`` adds the input
    checks and bookkeeping of the stream. Also: the load-sharing solve alone (the same
    sequence of problems replayed), and how each sample's load sharing was found.
    """
    model = ShoulderModel.from_config(**settings)
    stream = StabilityStream(model)
    t, q = varied_motion(n, rate_hz)
    names = list(DEFAULT_JOINT_NAMES)
    problems = []
    solver = model._solver
    inner = solver.solve

    def recording(A, D):
        problems.append(([list(r) for r in A], list(D)))
        return inner(A, D)

    solver.solve = recording
    process = np.empty(n)
    compute = np.empty(n)
    status = np.empty(n, dtype=int)
    for k in range(n):
        t0 = time.perf_counter()
        out = stream.process(int(round(t[k] * 1e9)) + 1, names, q[k].tolist())
        process[k] = time.perf_counter() - t0
        compute[k] = float(out.result.compute_time)
        status[k] = int(out.result.status)
    solver.solve = inner
    osqp_solves = solver.osqp_solves
    # replay the load-sharing problems on a fresh solver, in the same order (same warm starts)
    fresh = ShoulderModel.from_config(**settings)._solver
    ls = np.empty(len(problems))
    for i, (A, D) in enumerate(problems):
        t0 = time.perf_counter()
        fresh.solve(A, D)
        ls[i] = time.perf_counter() - t0
    shares = {
        "closed_form": float(np.mean(status == SolveStatus.CLOSED_FORM)),
        "bounded": float(np.mean(status == SolveStatus.BOUNDED)),
        "best_effort": float(np.mean(status == SolveStatus.BEST_EFFORT)),
        "failed": float(np.mean(status == SolveStatus.FAILED)),
        "osqp_solves_per_sample": osqp_solves / n,
    }
    return {"samples": n, "settings": settings, "process": percentiles(process), "compute": percentiles(compute),
            "load_sharing": percentiles(ls), "shares": shares}


def bench_batch(n: int = 100000, rate_hz: float = 1000.0, **settings) -> dict:
    """Throughput of ``solve_batch`` (the offline path) on a motion of ``n`` samples."""
    model = ShoulderModel.from_config(**settings)
    t, q = varied_motion(n, rate_hz, seed=1)
    t0 = time.perf_counter()
    res = model.solve_batch(t, q)
    el = time.perf_counter() - t0
    return {"samples": n, "seconds": el, "samples_per_s": n / el, "settings": settings,
            "statuses": {s.name.lower(): int(np.sum(res.status == s)) for s in SolveStatus}}


def bench_slsqp(n: int = 300, rate_hz: float = 1000.0) -> dict:
    """A straightforward per-sample implementation of the same optimisation with SLSQP.

    What a researcher would write first: per sample, the same kinematics and muscle paths
    (NumPy), the moment balance, then ``scipy.optimize.minimize(method="SLSQP")`` for the
    minimum sum of squared stresses under the balance and the bounds, then the contact force.
    Returns its time per sample and its largest force difference from the core [N].
    """
    from scipy.optimize import minimize  # noqa: PLC0415

    from .model.dynamics import contact_force, mass_properties, required_moment  # noqa: PLC0415

    model = ShoulderModel.from_config(stability_demand=False)
    t, q = varied_motion(max(n, 2), rate_hz, seed=2)
    ref = model.solve_batch(t, q)
    an = model.anatomy
    mp = mass_properties(an.arm, 0.0)
    pcsa = an.pcsa
    fmax = model.max_forces
    times = np.empty(n)
    diffs = []
    F_prev = 0.5 * fmax
    for k in range(n):
        t0 = time.perf_counter()
        st = ArmState.from_rotation(_R(q[k]), np.zeros(3), np.zeros(3), an.R_thorax_scapula_rest, model.rhythm)
        w, a = ref.omega[k], ref.alpha[k]
        paths = model._paths(st.R_scapula_humerus)
        B = paths.moment.T
        g = st.R_thorax_humerus.T @ model.settings.gravity_thorax
        D = required_moment(mp, w, a, g)
        sol = minimize(lambda F: np.sum((F / pcsa) ** 2), F_prev, jac=lambda F: 2 * F / pcsa**2, method="SLSQP",
                       bounds=list(zip(np.zeros(6), fmax)),
                       constraints={"type": "eq", "fun": lambda F: B @ F - D, "jac": lambda F: B},
                       options={"ftol": 1e-10, "maxiter": 200})
        F = sol.x
        contact_force(mp, (F[:, None] * paths.direction).sum(0), w, a, g)
        times[k] = time.perf_counter() - t0
        F_prev = F
        if ref.status[k] <= SolveStatus.BOUNDED and sol.success:
            diffs.append(float(np.abs(F - ref.muscle_forces[k]).max()))
    return {"samples": n, "per_sample": percentiles(times),
            "max_force_difference_N": max(diffs) if diffs else float("nan"), "compared": len(diffs)}


def _R(q):
    from .model.rotations import matrix_from_yxy  # noqa: PLC0415

    return matrix_from_yxy(q)


def _us(x: float) -> str:
    return f"{x * 1e6:9.1f} us"


def report(results: dict) -> str:
    """Human-readable lines for the figures of :func:`bench_core` etc."""
    out = []
    if "machine" in results:
        out.append("machine: " + ", ".join(f"{k} {v}" for k, v in results["machine"].items()))
    for key, r in results.items():
        if key.startswith("core"):
            out.append(f"[{key}] {r['samples']} samples of a varied motion at 1 kHz, settings {r['settings'] or 'default'}")
            for part in ("compute", "process", "load_sharing"):
                p = r[part]
                out.append(f"  {part:13s} median {_us(p['median'])}  p99 {_us(p['p99'])}  max {_us(p['max'])}")
            out.append("  load sharing found by: " + ", ".join(f"{k} {v:.3g}" for k, v in r["shares"].items()))
        elif key.startswith("batch"):
            out.append(f"[{key}] solve_batch of {r['samples']} samples: {r['seconds']:.2f} s, "
                       f"{r['samples_per_s']:.0f} samples/s ({r['statuses']})")
        elif key == "slsqp":
            p = r["per_sample"]
            out.append(f"[slsqp] per-sample SLSQP baseline, {r['samples']} samples: median {_us(p['median'])}  "
                       f"p99 {_us(p['p99'])}; largest force difference from the core {r['max_force_difference_N']:.2e} N "
                       f"over {r['compared']} balanced samples")
        elif key == "ratios":
            out.append("[ratios] " + ", ".join(f"{k} {v:.1f}x" for k, v in r.items()))
    return "\n".join(out)
