"""The core against two baselines in the same run: per-sample SLSQP, and OpenSim 4.6.

    .venv/bin/python benchmarks/baselines.py
    .venv/bin/python benchmarks/baselines.py --slsqp-samples 5000 --opensim-frames 201

(a) the same optimisation solved per sample with scipy.optimize.minimize(method="SLSQP"), the
first implementation a researcher would write; (b) OpenSim static optimisation plus joint
reaction analysis on the reference model (data/reference/thoracoscapular_shoulder.osim) for the
paper's abduction, time per frame (skipped with a message when opensim is not installed).
Prints both and their ratios to the core's time per sample on the same motion. Same figures
as ``shoulder-stability bench --part baselines``.
"""

from __future__ import annotations

import argparse
import math
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from _common import SIZES, finish, machine, percentiles, stamps_ns, us
from core import bench_core

from shoulder_ros.model import ShoulderModel, SolveStatus
from shoulder_ros.model.kinematics import ArmState
from shoulder_ros.model.stream import DEFAULT_JOINT_NAMES, StabilityStream
from shoulder_ros.motions import varied_motion


def bench_slsqp(n: int = 2000, rate_hz: float = 1000.0) -> dict:
    """A straightforward per-sample implementation of the same optimisation with SLSQP, against the core.

    What a researcher would write first: per sample, the kinematics and muscle paths with NumPy,
    the moment balance, then ``scipy.optimize.minimize(method="SLSQP")`` for the least sum of
    squared stresses under the balance and the bounds, warm started from the previous sample,
    then the contact force. It is solved in normalised forces a = F / F_max (objective sum a^2,
    the same minimiser: sum (F/PCSA)^2 = k^2 sum a^2): in newtons SLSQP fails at once
    ("Inequality constraints incompatible") for these scales. The rates are the core's (the
    same samples); ``core`` is the core's stream on the same motion with the same optimisation
    (the paper preset, no stability demand). Forces are compared where both balance the moment.
    """
    from scipy.optimize import minimize  # noqa: PLC0415

    from shoulder_ros.model.dynamics import force_offset, mass_properties, required_moment  # noqa: PLC0415
    from shoulder_ros.model.rotations import matrix_from_yxy  # noqa: PLC0415

    t, q = varied_motion(max(n, 2), rate_hz, seed=2)
    core = bench_core(len(t), rate_hz, motion=(t, q), preset="paper", stability_demand=False)
    # the default preset (every line, the 3-D rhythm, the constrained load sharing, the capacity
    # measure) on the same samples: the second per-sample target is stated against it
    core_default = bench_core(len(t), rate_hz, motion=(t, q))
    model = ShoulderModel.from_config(preset="paper", stability_demand=False)
    stream = StabilityStream(model)
    ref = [o.result for o in (stream.process(s, DEFAULT_JOINT_NAMES, qk.tolist()) for s, qk in zip(stamps_ns(t), q))]
    an = model.anatomy
    mp = mass_properties(an.arm, 0.0)
    fmax = np.asarray(model.max_forces, dtype=float)
    bounds = [(0.0, 1.0)] * len(fmax)
    times = np.empty(len(t))
    diffs, failures, compared = [], 0, 0
    a_prev = np.full(len(fmax), 0.5)
    for k in range(len(t)):
        r = ref[k]
        t0 = time.perf_counter()
        st = ArmState.from_rotation(matrix_from_yxy(q[k]), np.zeros(3), np.zeros(3), an.R_thorax_scapula_rest,
                                    model.rhythm)
        w, al = tuple(np.asarray(r.omega, float)), tuple(np.asarray(r.alpha, float))
        paths = model._paths(st.R_scapula_humerus)
        A = paths.moment.T * fmax  # (3, 6): moment per unit activation
        g = tuple(st.R_thorax_humerus.T @ model.settings.gravity_thorax)
        D = np.array(required_moment(mp, w, al, g))
        sol = minimize(lambda a: a @ a, a_prev, jac=lambda a: 2.0 * a, method="SLSQP", bounds=bounds,
                       constraints={"type": "eq", "fun": lambda a, A=A, D=D: A @ a - D, "jac": lambda a, A=A: A},
                       options={"ftol": 1e-10, "maxiter": 200})
        F = np.clip(sol.x, 0.0, 1.0) * fmax
        _ = (F[:, None] * paths.direction).sum(0) + np.array(force_offset(mp, w, al, g))  # contact force
        times[k] = time.perf_counter() - t0
        balanced = sol.success and np.linalg.norm(A @ sol.x - D) <= 1e-6
        failures += not balanced
        a_prev = sol.x if balanced else a_prev
        if balanced and int(r.status) <= SolveStatus.BOUNDED:
            compared += 1
            diffs.append(float(np.abs(F - np.asarray(r.muscle_forces)).max()))
    d = np.asarray(diffs)
    return {"samples": len(t), "per_sample": percentiles(times), "core": core["compute"],
            "core_process": core["process"], "core_default_process": core_default["process"],
            "unbalanced_or_failed": failures, "compared": compared,
            "max_force_difference_N": float(d.max()) if d.size else float("nan"),
            "median_force_difference_N": float(np.median(d)) if d.size else float("nan")}


#: OpenSim set-ups of :func:`bench_opensim`: which coordinates stay free (the others are locked)
OPENSIM_VARIANTS = {
    "glenohumeral": "the three glenohumeral coordinates free, every other coordinate locked at its default "
                    "(the same three degrees of freedom as this model: the fastest set-up for OpenSim)",
    "shoulder girdle": "clavicle, scapula and glenohumeral coordinates free (the scapula held at its rest "
                       "posture by the muscles, as the reference model is meant to be used), thorax, elbow "
                       "and forearm locked",
    "all coordinates": "every coordinate of the model free (thorax, shoulder girdle, glenohumeral, elbow, "
                       "forearm), with a reserve actuator (CoordinateActuator, optimal force 1000) on each of "
                       "the six thorax coordinates, which no muscle spans",
}


def _opensim_coordinates(model: ShoulderModel, q_ht, reference):
    """OpenSim's glenohumeral coordinates giving the model's scapula -> humerus rotation at each sample."""
    from scipy.optimize import least_squares  # noqa: PLC0415

    from shoulder_ros.model.rotations import log_map  # noqa: PLC0415

    an = model.anatomy
    x = np.array([0.0, 0.3, 0.0])
    out, worst = [], 0.0
    for qk in q_ht:
        st = ArmState.from_humerothoracic(qk, np.zeros(3), np.zeros(3), an.R_thorax_scapula_rest, model.rhythm)
        R = np.asarray(st.R_scapula_humerus)
        sol = least_squares(lambda c, R=R: log_map(R.T @ reference.set_pose(*c)), x, xtol=1e-12, ftol=1e-12)
        x = sol.x
        worst = max(worst, float(np.abs(sol.fun).max()))
        out.append(x.copy())
    return np.array(out), worst


def bench_opensim(frames: int = 101, variants=tuple(OPENSIM_VARIANTS), *, duration_s: float = 10.0,
                  workdir=None) -> dict:
    """OpenSim 4.6 static optimisation plus joint reaction analysis, time per frame, against the core.

    The paper's abduction (0 -> 150 deg over ``duration_s``), ``frames`` frames, mapped to
    OpenSim's glenohumeral coordinates at the same scapula -> humerus rotation
    (:mod:`shoulder_ros.validation.opensim_reference` for the frames), on the reference model
    ``data/reference/thoracoscapular_shoulder.osim``. For each of ``variants``
    (:data:`OPENSIM_VARIANTS`): an AnalyzeTool run with StaticOptimization (muscle physiology
    on), then one with JointReaction (GlenoHumeral, on the humerus, in its frame) reading the
    forces of the first; ``per_frame_s`` is the time of both ``run()`` calls over the frames
    (the model loading is reported apart). ``core`` is the stream on the same motion sampled at
    1 kHz. Returns ``{"skipped": reason}`` when OpenSim cannot be imported.
    """
    from shoulder_ros.motions import builtin_motion  # noqa: PLC0415
    from shoulder_ros.validation.opensim_reference import (  # noqa: PLC0415
        COORDINATES, OpenSimUnavailable, ReferenceModel, default_osim_path, import_opensim)

    if not (isinstance(frames, int) and frames >= 6):  # OpenSim's spline of the coordinates needs six
        raise ValueError(f"frames must be an integer of at least 6, got {frames!r}")
    unknown = sorted(set(variants) - set(OPENSIM_VARIANTS))
    if unknown:
        raise ValueError(f"unknown OpenSim variant(s) {', '.join(unknown)}; known: {', '.join(OPENSIM_VARIANTS)}")
    try:
        osim = import_opensim()
    except OpenSimUnavailable as err:
        return {"skipped": str(err)}
    saved_ld = os.environ.get("LD_LIBRARY_PATH")  # the opensim import may overwrite it
    model = ShoulderModel.from_config(preset="paper")
    t, q = builtin_motion("abduction", duration=duration_s, rate_hz=(frames - 1) / duration_s)
    reference = ReferenceModel()
    coords, residual = _opensim_coordinates(model, q, reference)
    own = workdir is None
    work = Path(tempfile.mkdtemp(prefix="shoulder_bench_opensim_") if own else workdir)
    result = {"frames": len(t), "motion": f"abduction 0-150 deg over {duration_s:g} s",
              "opensim": getattr(osim, "__version__", "4.x"), "pose_residual_rad": residual, "variants": {}}
    try:
        base = osim.Model(str(default_osim_path()))
        cs = base.getCoordinateSet()
        names = [cs.get(k).getName() for k in range(cs.getSize())]
        rotational = {cs.get(k).getName(): cs.get(k).getMotionType() == 1 for k in range(cs.getSize())}
        defaults = {cs.get(k).getName(): cs.get(k).getDefaultValue() for k in range(cs.getSize())}
        mot = work / "abduction.mot"
        with open(mot, "w") as fh:
            fh.write(f"abduction\nversion=1\nnRows={len(t)}\nnColumns={len(names) + 1}\ninDegrees=yes\nendheader\n")
            fh.write("time\t" + "\t".join(names) + "\n")
            for k in range(len(t)):
                vals = [coords[k, COORDINATES.index(c)] if c in COORDINATES else defaults[c] for c in names]
                vals = [math.degrees(v) if rotational[c] else v for v, c in zip(vals, names)]
                fh.write(f"{t[k]:.6f}\t" + "\t".join(f"{v:.12g}" for v in vals) + "\n")

        def load(variant):
            m = osim.Model(str(default_osim_path()))
            cset = m.getCoordinateSet()
            for k in range(cset.getSize()):
                c = cset.get(k)
                name = c.getName()
                free = name in COORDINATES or variant == "all coordinates" or (
                    variant == "shoulder girdle" and name.startswith(("clav_", "scapula_")))
                c.setDefaultLocked(not free)
                if variant == "all coordinates" and name.startswith("ground_thorax"):
                    reserve = osim.CoordinateActuator(name)
                    reserve.setName(f"reserve_{name}")
                    reserve.setOptimalForce(1000.0)
                    reserve.setMinControl(-math.inf)
                    reserve.setMaxControl(math.inf)
                    m.addForce(reserve)
            m.finalizeConnections()
            return m

        def analyze(variant, analysis, name):
            t0 = time.perf_counter()
            m = load(variant)
            tool = osim.AnalyzeTool()
            tool.setName(name)
            tool.setModel(m)
            tool.setCoordinatesFileName(str(mot))
            tool.setLowpassCutoffFrequency(-1)
            tool.setInitialTime(float(t[0]))
            tool.setFinalTime(float(t[-1]))
            tool.setResultsDir(str(work))
            tool.getAnalysisSet().cloneAndAppend(analysis)
            tool.addAnalysisSetToModel()
            tool.setStatesFromMotion(m.initSystem(), osim.Storage(str(mot)), True)
            setup = time.perf_counter() - t0
            t0 = time.perf_counter()
            tool.run()
            return setup, time.perf_counter() - t0

        for variant in variants:
            tag = variant.replace(" ", "_")
            so = osim.StaticOptimization()
            so.setName("so")
            so.setStartTime(float(t[0]))
            so.setEndTime(float(t[-1]))
            so.setUseMusclePhysiology(True)
            setup_so, t_so = analyze(variant, so, f"{tag}_so")
            forces = work / f"{tag}_so_so_force.sto"
            if not forces.exists():
                raise RuntimeError(f"OpenSim static optimisation wrote no forces ({forces})")
            jr = osim.JointReaction()
            jr.setName("jr")
            jr.setStartTime(float(t[0]))
            jr.setEndTime(float(t[-1]))
            jr.setForcesFileName(str(forces))
            for setter, value in ((jr.setJointNames, "GlenoHumeral"), (jr.setOnBody, "child"),
                                  (jr.setInFrame, "child")):
                arr = osim.ArrayStr()
                arr.append(value)
                setter(arr)
            setup_jr, t_jr = analyze(variant, jr, f"{tag}_jr")
            loads = _read_sto(work / f"{tag}_jr_jr_ReactionLoads.sto")
            result["variants"][variant] = {
                "description": OPENSIM_VARIANTS[variant], "static_optimization_s": t_so, "joint_reaction_s": t_jr,
                "per_frame_s": (t_so + t_jr) / len(t), "setup_s": setup_so + setup_jr,
                "frames_written": int(loads.shape[0]) if loads is not None else 0}
    finally:
        if saved_ld is not None:
            os.environ["LD_LIBRARY_PATH"] = saved_ld
        if own:
            shutil.rmtree(work, ignore_errors=True)
    t1, q1 = builtin_motion("abduction", duration=duration_s, rate_hz=1000.0)
    result["core"] = bench_core(len(t1), motion=(t1, q1))["compute"]
    return result


def _read_sto(path: Path):
    """The numeric rows of an OpenSim .sto file, or None when missing."""
    if not path.exists():
        return None
    lines = path.read_text().splitlines()
    try:
        start = lines.index("endheader") + 2
    except ValueError:
        return None
    return np.array([[float(x) for x in line.split()] for line in lines[start:] if line.strip()])


def ratios(res: dict) -> dict:
    """Baseline time per sample or frame over the core's, on the same samples (mean over mean)."""
    out = {}
    s = res.get("slsqp")
    if s:
        out["slsqp_over_core"] = s["per_sample"]["mean"] / s["core"]["mean"]
        out["slsqp_over_core_median"] = s["per_sample"]["median"] / s["core"]["median"]
        if "core_process" in s:  # per-sample cost through the stream over one SLSQP solve (medians)
            out["stream_paper_no_demand_over_slsqp"] = s["core_process"]["median"] / s["per_sample"]["median"]
            out["stream_default_over_slsqp"] = s["core_default_process"]["median"] / s["per_sample"]["median"]
    o = res.get("opensim")
    if o and "skipped" not in o:
        for name, v in o["variants"].items():
            out[f"opensim_{name.replace(' ', '_')}_over_core"] = v["per_frame_s"] / o["core"]["mean"]
    return out


def report_lines(results: dict) -> list[str]:
    """The report lines of this part's figures in ``results`` (none when it has none)."""
    out = []
    s = results.get("slsqp")
    if s:
        p = s["per_sample"]
        out.append(f"[slsqp] per-sample SLSQP, {s['samples']} samples: median {us(p['median'])}  p99 {us(p['p99'])}  "
                   f"mean {us(p['mean'])}; core on the same samples median {us(s['core']['median'])}  mean "
                   f"{us(s['core']['mean'])}; forces differ by at most {s['max_force_difference_N']:.2e} N "
                   f"(median {s['median_force_difference_N']:.1e} N) over {s['compared']} balanced samples; "
                   f"{s['unbalanced_or_failed']} SLSQP solves failed or left the moment unbalanced")
        if "core_process" in s:
            sl = s["per_sample"]["median"]
            out.append(f"[slsqp] through StabilityStream.process, same samples, medians: paper load sharing without "
                       f"the stability demand {us(s['core_process']['median'])} = "
                       f"{s['core_process']['median'] / sl:.3f}x one SLSQP solve; default preset "
                       f"{us(s['core_default_process']['median'])} = {s['core_default_process']['median'] / sl:.3f}x")
    op = results.get("opensim")
    if op:
        if "skipped" in op:
            out.append(f"[opensim] skipped: {op['skipped']}")
        else:
            out.append(f"[opensim] OpenSim {op['opensim']} static optimisation + joint reaction, {op['motion']}, "
                       f"{op['frames']} frames; core on the same motion at 1 kHz: median {us(op['core']['median'])}"
                       f"  mean {us(op['core']['mean'])}")
            for name, v in op["variants"].items():
                out.append(f"  {name:16s} {v['per_frame_s'] * 1e3:8.1f} ms per frame (static optimisation "
                           f"{v['static_optimization_s']:.2f} s + joint reaction {v['joint_reaction_s']:.2f} s; "
                           f"set-up {v['setup_s']:.2f} s)")
    r = results.get("ratios")
    if r:
        out.append("[ratios] baseline time per sample / core time per sample, same run: "
                   + ", ".join(f"{k} {v:.3g}x" for k, v in r.items()))
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--slsqp-samples", type=int, default=SIZES["full"]["slsqp"])
    p.add_argument("--opensim-frames", type=int, default=SIZES["full"]["opensim_frames"])
    p.add_argument("--variant", action="append", choices=list(OPENSIM_VARIANTS), default=None,
                   help="OpenSim set-up (repeat; default: all)")
    p.add_argument("--json", type=Path, default=None, help="also write the figures as JSON")
    a = p.parse_args(argv)
    if a.slsqp_samples < 2 or a.opensim_frames < 6:
        p.error("--slsqp-samples must be at least 2 and --opensim-frames at least 6")
    res = {"machine": machine(), "slsqp": bench_slsqp(a.slsqp_samples),
           "opensim": bench_opensim(a.opensim_frames, tuple(a.variant or OPENSIM_VARIANTS))}
    res["ratios"] = ratios(res)
    return finish(res, a.json, (report_lines,))


if __name__ == "__main__":
    sys.exit(main())
