"""Per-sample cost of the core, for each load-sharing setting, and of the output messages.

    .venv/bin/python benchmarks/core.py                  # 30 000 samples per setting
    .venv/bin/python benchmarks/core.py --samples 100000 --json core.json

Prints, per setting (paper without and with the stability demand, constrained, penalty), the
median and p99 of the core's compute time per sample through StabilityStream.process over a
long varied motion at 1 kHz, the load-sharing solves alone, the extra cost of the mode and the
stability demand, and how each sample's load sharing was found (closed form, exact active set,
QP solver), and the cost of the output messages of one sample. Same figures as
``shoulder-stability bench --part core``; :func:`bench_core` is also the reference the baselines
(``baselines.py``) are measured against.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from _common import SIZES, finish, machine, percentiles, stamps_ns, us

from shoulder_ros.model import ShoulderModel, SolveStatus
from shoulder_ros.model.stream import DEFAULT_JOINT_NAMES, StabilityStream
from shoulder_ros.motions import varied_motion

#: load-sharing settings compared by :func:`bench_modes` (name -> model settings)
MODES = {
    "paper, no stability demand": {"preset": "paper", "stability_demand": False},
    "paper preset": {"preset": "paper"},
    "paper preset, constrained": {"preset": "paper", "load_sharing_mode": "constrained"},
    "paper preset, penalty": {"preset": "paper", "load_sharing_mode": "penalty"},
    "default preset": {"preset": "default"},
}


def bench_core(n: int = 20000, rate_hz: float = 1000.0, *, motion=None, **settings) -> dict:
    """Per-sample cost of the core through the stream engine, as the node runs it.

    ``process``: the time of ``StabilityStream.process`` per sample (input checks, rate
    estimation, kinematics, wrapping, dynamics, load sharing, stability, bookkeeping);
    ``compute``: the stream's own compute time (the same without the input checks). Both are
    timed on a stream as the node runs it; the shares and the replays come from a second pass
    over the same samples with the solver state recording (not timed).
    ``load_sharing``: the paper's load-sharing solves alone, the same sequence of problems
    replayed on a new solver state (same warm starts); ``region``: the extra solves of the mode and
    the stability demand alone, replayed likewise. ``shares``: how each sample's paper load
    sharing was found (closed form; exact solution on a guessed active set, no QP solver;
    QP solver calls, OSQP or DAQP), and the share of samples that called a QP solver at all
    (paper solve, mode or stability demand). ``motion``: (t, q), default :func:`varied_motion`.
    """
    model = ShoulderModel.from_config(**settings)
    t, q = varied_motion(n, rate_hz) if motion is None else motion
    n = len(t)
    names = list(DEFAULT_JOINT_NAMES)
    stamps = stamps_ns(t)
    rows = np.asarray(q, dtype=float).tolist()
    # timed: the stream as the node runs it
    stream = StabilityStream(model)
    process = np.empty(n)
    compute = np.empty(n)
    for k in range(n):
        t0 = time.perf_counter()
        out = stream.process(stamps[k], names, rows[k])
        process[k] = time.perf_counter() - t0
        compute[k] = float(out.result.compute_time) if hasattr(out, "result") else np.nan
    # not timed: the same samples through a second stream whose solver state records its
    # load-sharing problems (SolverState.start_recording), for the shares and the replays
    stream = StabilityStream(model)
    solver_state = stream.solver_state
    record = solver_state.start_recording()
    status = np.empty(n, dtype=np.int64)
    qp_any = np.zeros(n, dtype=bool)
    qp_paper = np.zeros(n, dtype=bool)
    rejected = 0
    for k in range(n):
        before = len(record.load_sharing)
        out = stream.process(stamps[k], names, rows[k])
        if not hasattr(out, "result"):
            rejected += 1
            process[k] = compute[k] = np.nan
            status[k] = -1
            continue
        status[k] = int(out.result.status)
        qp_any[k] = int(out.result.qp_solves) > 0
        qp_paper[k] = len(record.load_sharing) > before and record.load_sharing[-1][2] > 0
    ok = status >= 0
    # replay the load-sharing problems on a new state of the same model, in the same order (same warm starts)
    ls, rg = record.replay(model)
    ps = status[ok]
    shares = {
        "closed_form": float(np.mean(ps == SolveStatus.CLOSED_FORM)),
        "active_set_no_qp": float(np.mean((ps != SolveStatus.CLOSED_FORM) & ~qp_paper[ok])),
        "qp_solver_paper": float(np.mean(qp_paper[ok])),
        "qp_solver_any": float(np.mean(qp_any[ok])),
        "bounded": float(np.mean(ps == SolveStatus.BOUNDED)),
        "best_effort": float(np.mean(ps == SolveStatus.BEST_EFFORT)),
        "failed": float(np.mean(ps == SolveStatus.FAILED)),
        "osqp_solves_per_sample": solver_state.osqp_solves / max(int(ok.sum()), 1),
    }
    # the region solves happen only for samples whose paper solution lies outside the region
    region = percentiles(rg)
    region["per_sample_mean"] = float(rg.sum() / max(int(ok.sum()), 1))
    # a user's own loop over the public one-shot solve (no solver state carried) on the same
    # samples, with the angle rates and accelerations of the motion (central differences)
    qa = np.asarray(q, dtype=float)
    qd = np.gradient(qa, t, axis=0)
    qdd = np.gradient(qd, t, axis=0)
    m_solve = min(n, 5000)
    one_shot = np.empty(m_solve)
    for k in range(m_solve):
        t0 = time.perf_counter()
        model.solve(qa[k], qd[k], qdd[k])
        one_shot[k] = time.perf_counter() - t0
    solve = percentiles(one_shot)
    solve["over_process_median"] = solve["median"] / float(np.median(process[ok][:m_solve]))
    return {"samples": n, "rejected": rejected, "settings": settings, "process": percentiles(process[ok]),
            "compute": percentiles(compute[ok]), "load_sharing": percentiles(ls), "region": region,
            "shares": shares, "solve": solve}


def bench_modes(n: int = 20000, rate_hz: float = 1000.0, modes=None) -> dict:
    """:func:`bench_core` for each load-sharing setting of ``modes`` (default :data:`MODES`).

    Adds ``extra_vs_paper``: the difference of the median and mean compute time per sample
    from the first setting (the paper's solve alone) [s].
    """
    modes = MODES if modes is None else modes
    out = {name: bench_core(n, rate_hz, **settings) for name, settings in modes.items()}
    base = next(iter(out.values()))["compute"]
    for r in out.values():
        r["extra_vs_paper"] = {"median": r["compute"]["median"] - base["median"],
                               "mean": r["compute"]["mean"] - base["mean"]}
    return out


def bench_outputs(n: int = 300, seed: int = 4) -> dict:
    """Cost per sample of the output messages, from a stream output (no DDS).

    ``dicts``: :func:`shoulder_ros.outputs.sample_messages` (the six per-sample topics);
    ``cdr``: their CDR bytes with the compiled writer (:func:`shoulder_ros.bag.codec.serialize`,
    what the node publishes and ``bag process`` writes); ``cdr_checked``: the same bytes through
    rosbags' message objects (the checked path); ``rclpy_messages``: rclpy message objects
    (:func:`shoulder_ros.node.messages.to_message`, skipped without rclpy); ``marker_*``: the
    same for one marker array.
    """
    from shoulder_ros import codec, outputs  # noqa: PLC0415

    model = ShoulderModel.from_config()
    stream = StabilityStream(model)
    t, q = varied_motion(max(n, 50), 100.0, seed=seed)
    outs = [o for o in (stream.process(s, DEFAULT_JOINT_NAMES, qk.tolist()) for s, qk in zip(stamps_ns(t), q))
            if hasattr(o, "result")]
    store = codec.typestore()
    mode = model.settings.load_sharing_mode

    def timed(fn, items):
        fn(items[0])
        times = np.empty(len(items))
        for i, it in enumerate(items):
            t0 = time.perf_counter()
            fn(it)
            times[i] = time.perf_counter() - t0
        return percentiles(times)

    msgs = [outputs.sample_messages(o, "glenoid", mode) for o in outs]
    markers = [outputs.marker_array(o, model.anatomy) for o in outs[:100]]
    res = {
        "samples": len(outs),
        "dicts": timed(lambda o: outputs.sample_messages(o, "glenoid", mode), outs),
        "cdr": timed(lambda m: [codec.serialize(ty, f, store) for _, ty, f in m], msgs),
        "cdr_checked": timed(lambda m: [bytes(store.serialize_cdr(codec.build(ty, f, store), ty)) for _, ty, f in m],
                             msgs[:100]),
        "marker_dict": timed(lambda o: outputs.marker_array(o, model.anatomy), outs[:100]),
        "marker_cdr": timed(lambda m: codec.serialize(outputs.MARKERS_TYPE, m, store), markers),
        "marker_cdr_checked": timed(lambda m: bytes(store.serialize_cdr(codec.build(outputs.MARKERS_TYPE, m, store),
                                                                        outputs.MARKERS_TYPE)), markers[:30]),
    }
    try:
        from shoulder_ros.node.messages import to_message  # noqa: PLC0415

        res["rclpy_messages"] = timed(lambda m: [to_message(ty, f) for _, ty, f in m], msgs)
        res["marker_rclpy"] = timed(lambda m: to_message(outputs.MARKERS_TYPE, m), markers[:30])
    except ImportError as err:
        res["rclpy_skipped"] = f"rclpy or shoulder_msgs not importable: {err}"
    return res


def report_lines(results: dict) -> list[str]:
    """The report lines of this part's figures in ``results`` (none when it has none)."""
    out = []
    core = results.get("core")
    if core:
        first = next(iter(core.values()))
        out.append(f"[core] per sample through StabilityStream.process, {first['samples']} samples of a varied "
                   "motion at 1 kHz")
        for name, r in core.items():
            c, p, ls = r["compute"], r["process"], r["load_sharing"]
            out.append(f"  {name:28s} compute median {us(c['median'])}  p99 {us(c['p99'])}  "
                       f"(process median {us(p['median'])}  p99 {us(p['p99'])}); "
                       f"extra vs paper {us(r['extra_vs_paper']['median'])} median, "
                       f"{us(r['extra_vs_paper']['mean'])} mean")
            sh = r["shares"]
            out.append(f"  {'':28s} paper load sharing alone median {us(ls['median'])}  p99 {us(ls['p99'])}; "
                       f"mode and demand step alone {us(r['region']['per_sample_mean'])} per sample "
                       f"(median of its {r['region']['n']} calls {us(r['region']['median'])})")
            out.append(f"  {'':28s} found by: closed form {sh['closed_form']:.1%}, exact active set without QP "
                       f"{sh['active_set_no_qp']:.1%}, QP solver {sh['qp_solver_paper']:.1%} (paper solve), "
                       f"{sh['qp_solver_any']:.1%} (any solve); best effort {sh['best_effort']:.1%}")
            if "solve" in r:
                sv = r["solve"]
                out.append(f"  {'':28s} model.solve(q, qdot, qddot) one-shot median {us(sv['median'])}  "
                           f"p99 {us(sv['p99'])}: {sv['over_process_median']:.2f}x the stream's process median "
                           f"(first {sv['n']} samples)")
    o = results.get("outputs")
    if o:
        line = (f"[outputs] per sample: dictionaries {us(o['dicts']['median'])}, CDR bytes {us(o['cdr']['median'])} "
                f"(checked rosbags path {us(o['cdr_checked']['median'])}")
        if "rclpy_messages" in o:
            line += f", rclpy messages {us(o['rclpy_messages']['median'])}"
        line += (f"); one marker array: dictionary {us(o['marker_dict']['median'])}, CDR "
                 f"{us(o['marker_cdr']['median'])} (checked {us(o['marker_cdr_checked']['median'])}"
                 + (f", rclpy {us(o['marker_rclpy']['median'])}" if "marker_rclpy" in o else "") + ")")
        out.append(line)
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--samples", type=int, default=SIZES["full"]["core"], help="samples per setting")
    p.add_argument("--json", type=Path, default=None, help="also write the figures as JSON")
    a = p.parse_args(argv)
    if a.samples < 1:
        p.error(f"--samples must be a positive number, got {a.samples}")
    res = {"machine": machine(), "core": bench_modes(a.samples), "outputs": bench_outputs()}
    return finish(res, a.json, (report_lines,))


if __name__ == "__main__":
    sys.exit(main())
