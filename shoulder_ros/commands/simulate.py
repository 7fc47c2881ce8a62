"""``shoulder-stability simulate``: a built-in or a user's motion through the model, offline.

Runs the paper's motions (or a CSV of humerothoracic angles) through the same model the live
node uses, prints a summary, and writes the per-sample table (``--csv``) and the paper's
figures (``--figures``). No ROS import.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

DESCRIPTION = """\
Run a motion of the arm through the six-muscle glenohumeral model and report the muscle
forces, the glenohumeral contact force and the stability measures.

A built-in motion (--motion) is the paper's slow abduction of the straight arm: elevation from 0
to 150 deg on a raised-cosine profile over 10 s, in the coronal plane by default (abduction), or
the same with the arm turning to 35 deg of external rotation on the same profile
(abduction_external_rotation, the paper's end-range motion). --input runs your own motion
instead.

Angles are humerothoracic ISB YXY angles: plane of elevation (0 = coronal plane, 90 deg =
forward flexion), elevation (0 = arm at the side), axial rotation (positive = internal). The
scapula follows by the scapulohumeral rhythm of the model file.
"""

EPILOG = """\
input CSV (--input): a header row, then one row per sample, comma-separated, with the columns
  time                 time [s], strictly increasing
  plane_of_elevation   (or plane, phi)
  elevation            (or theta)
  axial_rotation       (or axial, psi)
Angles in degrees unless --radians. Names are case-insensitive and may carry a unit suffix
(time_s, elevation_deg); other columns are ignored. --zero-phase needs a uniform sampling.

output CSV (--csv): one row per sample: time, humerothoracic and glenohumeral angles [deg],
hand load, muscle forces [N], stresses [kPa], activations, lengths [mm], wrapping flags, lines of
action (anterior and superior angles [deg]), contact force vector [N], magnitude [N and %BW],
loci of the contact force, rotator cuff and deltoid [mm, glenoid frame: X anterior, Y superior],
group resultant forces [N] and moments [N m], contact-force angles, anterior margin [deg],
stability region flag, validity, stability state, anterior-instability flag, solver status,
moment residual, angular velocity and acceleration [rad/s, rad/s^2, humerus frame], required
moment [N m], compute time.

stability demand (every mode): the extra sum of squared muscle stresses [MPa^2 in the CSV] the
constrained solution needs over the paper solution to keep the contact force inside the glenoid's
stability region, in total and per muscle group, and stability_feasible, whether bounded muscle
forces can keep it inside at all.

figures (--figures DIR): PNG files. With a built-in motion the paper's set is drawn, running the
companion motion with the same options: from abduction fig3_contact_force.png,
fig4_muscle_forces.png and fig5_contact_locus_abduction.png; from abduction with external
rotation fig6_contact_locus_combined.png, fig7_rotator_cuff_locus.png, fig8_deltoid_locus.png
and fig9_balance_angles.png; and stability_demand.png (the stability demand and where the
region can be reached, both motions). With --input, your motion is drawn in contact_force.png,
muscle_forces.png, contact_locus.png, rotator_cuff_locus.png, deltoid_locus.png,
balance_angles.png and stability_demand.png.

several load-sharing modes (--load-sharing all, or a list such as paper,penalty): the motion is
computed in each mode; the summary has one block per mode; --csv OUT.csv writes one table per
mode, OUT_paper.csv, OUT_constrained.csv, OUT_penalty.csv; --figures draws every figure with the
modes side by side (curves overlaid, one locus or balance-angle panel per mode), with the
polygon that the constrained and penalty modes enforce on the loci.

examples:
  shoulder-stability simulate --motion abduction --csv abduction.csv --figures figures/
  shoulder-stability simulate --motion abduction_external_rotation --hand-load-kg 2
  shoulder-stability simulate --input my_motion.csv --radians --body-mass-kg 82 --side left
  shoulder-stability simulate --motion abduction --load-sharing all --csv abd.csv --figures modes/
  shoulder-stability simulate --load-sharing paper,penalty --penalty-weight 10

exit status: 0 on success, 2 on a usage or input error (the message names the option or file).
"""


def _finite(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"must be finite, got {text!r}")
    return v


def _positive(text: str) -> float:
    v = _finite(text)
    if not v > 0.0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text!r}")
    return v


def _non_negative(text: str) -> float:
    v = _finite(text)
    if v < 0.0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {text!r}")
    return v


#: options that shape a built-in motion (refused with --input)
MOTION_OPTIONS = ("plane_deg", "duration", "rate_hz", "max_elevation_deg", "external_rotation_deg")


def _modes(text: str) -> tuple:
    """--load-sharing: one mode, a comma-separated list of modes, or ``all``."""
    from ..model.config import LOAD_SHARING_MODES  # noqa: PLC0415

    names = [t.strip() for t in text.split(",")]
    if names == ["all"]:
        return tuple(LOAD_SHARING_MODES)
    bad = [n for n in names if n not in LOAD_SHARING_MODES]
    if bad or not names:
        raise argparse.ArgumentTypeError(
            f"unknown mode {bad[0] if bad else text!r}; give {', '.join(LOAD_SHARING_MODES)}, a comma-separated "
            "list of them, or all")
    if len(set(names)) != len(names):
        raise argparse.ArgumentTypeError(f"a mode is repeated in {text!r}")
    return tuple(names)


def add_parser(subparsers) -> argparse.ArgumentParser:
    from ..model.config import LOAD_SHARING_MODES  # noqa: PLC0415 - light, no ROS
    from ..motions import MOTIONS  # noqa: PLC0415

    p = subparsers.add_parser(
        "simulate", help="run a built-in or your own motion through the model (CSV table, figures)",
        description=DESCRIPTION, epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    src = p.add_argument_group("motion")
    which = src.add_mutually_exclusive_group()
    which.add_argument("--motion", choices=MOTIONS, default=None,
                       help="built-in motion (default: abduction): %(choices)s")
    which.add_argument("--input", metavar="FILE.csv", type=Path, default=None,
                       help="your own motion: CSV of time [s] and the three humerothoracic angles (format below)")
    src.add_argument("--radians", action="store_true",
                     help="the angles in --input are in radians (default: degrees)")
    src.add_argument("--plane-deg", type=_finite, default=None, metavar="DEG",
                     help="built-in motion: plane of elevation [deg] (default 0, the coronal plane; 90 = forward "
                          "flexion)")
    src.add_argument("--duration", type=_positive, default=None, metavar="S",
                     help="built-in motion: duration of the raised-cosine profile [s] (default 10)")
    src.add_argument("--rate-hz", type=_positive, default=None, metavar="HZ",
                     help="built-in motion: sample rate [Hz] (default 100)")
    src.add_argument("--max-elevation-deg", type=_finite, default=None, metavar="DEG",
                     help="built-in motion: elevation at the end [deg] (default 150)")
    src.add_argument("--external-rotation-deg", type=_finite, default=None, metavar="DEG",
                     help="abduction_external_rotation: external rotation at the end [deg] (default 35)")
    subj = p.add_argument_group("subject and model")
    subj.add_argument("--config", type=Path, default=None, metavar="FILE",
                      help="model file (config/model.yaml schema) or anatomy file (config/anatomy_default.yaml "
                           "schema); default: the package's config/model.yaml")
    subj.add_argument("--body-mass-kg", type=_positive, default=None, metavar="KG",
                      help="body mass [kg] (scales the arm segments; default: the anatomy's, 75 kg)")
    subj.add_argument("--hand-load-kg", type=_non_negative, default=None, metavar="KG",
                      help="mass held in the hand [kg] (default: the model file's, 0)")
    subj.add_argument("--side", choices=("right", "left"), default=None,
                      help="shoulder computed (default: the model file's, right); the same angles mean the same "
                           "anatomical motion on both sides")
    subj.add_argument("--load-sharing", type=_modes, default=None, metavar="MODE[,MODE...]",
                      help=f"load-sharing mode: {', '.join(LOAD_SHARING_MODES)} (default: the model file's, paper: the "
                           "paper's minimum squared stress; constrained: the contact force also kept inside the "
                           "stability region; penalty: a cost on the force outside it), a comma-separated list of "
                           "modes, or all: computed side by side (see below)")
    subj.add_argument("--penalty-weight", type=_non_negative, default=None, metavar="W",
                      help="penalty mode: weight of the squared distance of the contact force outside the stability "
                           "region, in body weights (default: the model file's, 1; 0 gives the paper mode)")
    subj.add_argument("--zero-phase", action="store_true",
                      help="estimate angular velocity and acceleration with the offline zero-phase estimator "
                           "(central differences on rotations, forward-backward low-pass) instead of the causal "
                           "one the live node uses")
    out = p.add_argument_group("output")
    out.add_argument("--csv", type=Path, default=None, metavar="OUT",
                     help="write one row per sample with every output of the model (columns below); with several "
                          "load-sharing modes one file per mode, OUT_<mode>.csv")
    out.add_argument("--figures", type=Path, default=None, metavar="DIR",
                     help="write PNG figures analogous to the paper's Figs. 3-9 into DIR (created if needed)")
    out.add_argument("--quiet", action="store_true", help="print nothing but errors")
    p.set_defaults(func=run, _parser=p)
    return p


class _UsageError(Exception):
    pass


def _motion_options(args) -> dict:
    return {k: getattr(args, k) for k in MOTION_OPTIONS if getattr(args, k) is not None}


def _spans(mask, el):
    import numpy as np  # noqa: PLC0415

    idx = np.flatnonzero(mask)
    if not len(idx):
        return []
    runs = np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1)
    return [(float(el[r[0]]), float(el[r[-1]])) for r in runs]


def _summary_head(label, res, body_weight, model, describe) -> list:
    import numpy as np  # noqa: PLC0415

    return [f"motion: {label}: {describe}",
            f"subject: {model.anatomy.arm.body_mass:g} kg ({body_weight:.1f} N), {model.anatomy.side} side, "
            f"hand load {float(np.max(res.hand_load_kg)):g} kg; anatomy: {model.anatomy.name}"]


def _summary_mode(res, body_weight) -> list:
    """Contact force, margin and solver lines of one run."""
    import numpy as np  # noqa: PLC0415

    from ..model import SolveStatus, StabilityState  # noqa: PLC0415

    el = np.degrees(res.humerothoracic[:, 1])
    mag = res.contact_force_magnitude
    k = int(np.argmax(mag))
    lines = [f"contact force: peak {mag[k]:.0f} N ({100 * mag[k] / body_weight:.0f} %BW) at {el[k]:.0f} deg "
             "of elevation"]
    if len(el) > 1 and np.all(np.diff(el) > 0):
        parts = [f"{e:g} deg {np.interp(e, el, mag):.0f} N ({100 * np.interp(e, el, mag) / body_weight:.0f} %BW)"
                 for e in (30.0, 60.0, 90.0) if el[0] <= e <= el[-1]]
        if parts:
            lines.append("  at " + ", ".join(parts))
    valid = res.valid.astype(bool)
    if valid.any():
        margin = np.degrees(res.anterior_margin)
        km = int(np.argmin(np.where(valid, margin, np.inf)))
        lines.append(f"anterior margin: smallest {margin[km]:+.1f} deg at {el[km]:.0f} deg of elevation; "
                     f"{int(np.sum(res.state == StabilityState.UNSTABLE))} of {len(el)} samples unstable, "
                     f"{int(np.sum(~valid))} without a valid estimate")
    else:
        lines.append(f"anterior margin: no sample has a valid estimate ({len(el)} samples)")
    counts = {s.name.lower(): int(np.sum(res.status == s)) for s in SolveStatus}
    lines.append("load sharing: " + ", ".join(f"{k} {v}" for k, v in counts.items() if v))
    return lines


def _summary_region(res, model) -> list:
    """Where the stability region is out of reach, and the stability demand (the same in every mode)."""
    import numpy as np  # noqa: PLC0415

    if not model.settings.stability_demand:
        return ["stability demand: not computed (stability_demand is false in the model file)"]
    el = np.degrees(res.humerothoracic[:, 1])
    feas = res.stability_feasible.astype(bool)
    spans = _spans(~feas, el)
    where = "" if not spans else " (elevation " + ", ".join(f"{a:.0f}-{b:.0f} deg" for a, b in spans[:4]) + \
        (", ..." if len(spans) > 4 else "") + ")"
    lines = [f"stability region: out of reach on {int((~feas).sum())} of {len(feas)} samples{where}"]
    total = res.stability_demand / 1e6  # kPa^2
    if feas.any():
        cuff = res.stability_demand_cuff / 1e6
        k = int(np.flatnonzero(feas)[np.argmax(total[feas])])
        mean = float(total[feas].mean())
        share = 100.0 * float(cuff[feas].mean()) / mean if mean > 0 else 0.0
        lines.append(f"stability demand (extra sum of squared stresses to keep the force inside): mean {mean:,.0f} "
                     f"kPa^2 where reachable, rotator cuff {share:.0f} %; largest {total[k]:,.0f} kPa^2 at "
                     f"{el[k]:.0f} deg of elevation")
    return lines


def run(args) -> int:
    parser = args._parser
    try:
        return _run(args)
    except _UsageError as err:
        parser.error(str(err))  # exits with status 2
    except Exception as err:  # noqa: BLE001 - every known error type below gets a clean message
        from ..model.validation import ConfigError  # noqa: PLC0415
        from ..motions import MotionError  # noqa: PLC0415

        if isinstance(err, (ConfigError, MotionError, ValueError, OSError)):
            print(f"shoulder-stability simulate: error: {err}", file=sys.stderr)
            return 2
        raise
    return 0


#: flat setting name -> command-line option, for error messages
_OPTION_NAMES = (("body_mass_kg", "--body-mass-kg"), ("side", "--side"), ("load_sharing_mode", "--load-sharing"),
                 ("penalty_weight", "--penalty-weight"))


def _models(args, modes) -> dict:
    """mode -> ShoulderModel (``modes`` None: the model file's own mode)."""
    from ..model import ShoulderModel  # noqa: PLC0415

    overrides = {k: v for k, v in (("body_mass_kg", args.body_mass_kg), ("side", args.side),
                                   ("penalty_weight", args.penalty_weight)) if v is not None}
    out = {}
    for mode in (modes or (None,)):
        o = dict(overrides) if mode is None else {**overrides, "load_sharing_mode": mode}
        try:
            model = ShoulderModel.from_config(args.config, **o)
        except ValueError as err:
            msg = str(err)
            for flat, option in _OPTION_NAMES:
                msg = msg.replace(f"{flat} (in overrides)", f"{option} ({flat})")
            raise ValueError(msg) from err
        out[model.settings.load_sharing_mode] = model
    return out


def _csv_paths(csv, modes) -> dict:
    """mode -> output path: ``csv`` itself for one mode, ``<stem>_<mode><suffix>`` for several."""
    if len(modes) == 1:
        return {modes[0]: csv}
    return {m: csv.with_name(f"{csv.stem}_{m}{csv.suffix}") for m in modes}


def _run(args) -> int:
    import numpy as np  # noqa: PLC0415

    from ..figures import mode_summary  # noqa: PLC0415
    from ..motions import builtin_motion, read_motion_csv  # noqa: PLC0415

    say = (lambda *a: None) if args.quiet else print  # noqa: E731
    mopts = _motion_options(args)
    if args.input is not None and mopts:
        raise _UsageError("--" + ", --".join(k.replace("_", "-") for k in mopts)
                          + " shape(s) the built-in motions and cannot be used with --input")
    if args.radians and args.input is None:
        raise _UsageError("--radians applies to --input only")
    motion = args.motion or ("abduction" if args.input is None else None)
    if "external_rotation_deg" in mopts and motion != "abduction_external_rotation" and args.figures is None:
        raise _UsageError("--external-rotation-deg applies to --motion abduction_external_rotation "
                          "(or to the companion motion of --figures)")
    if args.config is not None and not args.config.is_file():
        raise OSError(f"--config: no such file: {args.config}")
    models = _models(args, args.load_sharing)
    modes = tuple(models)
    if args.penalty_weight is not None and "penalty" not in modes:
        raise _UsageError("--penalty-weight applies to the penalty mode (--load-sharing penalty, a list with penalty, "
                          f"or all); the mode computed is {', '.join(modes)}")
    model = models[modes[0]]
    hand = model.settings.hand_load_kg if args.hand_load_kg is None else args.hand_load_kg
    if hand > 200.0:
        raise _UsageError(f"--hand-load-kg must be <= 200 kg, got {hand:g}")
    if args.csv is not None and args.csv.is_dir():
        raise _UsageError(f"--csv {args.csv} is a directory; give a file name")
    if args.csv is not None and not args.csv.parent.is_dir():
        raise _UsageError(f"--csv {args.csv}: the directory {args.csv.parent} does not exist")
    csv_paths = {} if args.csv is None else _csv_paths(args.csv, modes)
    for path in csv_paths.values():
        if path.is_dir():
            raise _UsageError(f"--csv: {path} is a directory")
    if args.figures is not None and args.figures.exists() and not args.figures.is_dir():
        raise _UsageError(f"--figures {args.figures} exists and is not a directory")

    def solve(m, t, q):
        try:
            return m.solve_batch(t, q, zero_phase=args.zero_phase, hand_load_kg=hand)
        except ValueError as err:
            if args.zero_phase:
                raise ValueError(f"--zero-phase: {err}") from err
            raise

    t0 = time.perf_counter()
    if args.input is not None:
        t, q = read_motion_csv(args.input, degrees=not args.radians)
        label = args.input.name
        describe = f"{len(t)} samples over {t[-1] - t[0]:.3g} s from {args.input}"
    else:
        t, q = builtin_motion(motion, **mopts)
        label = motion
        o = {"plane_deg": 0.0, "duration": 10.0, "rate_hz": 100.0, "max_elevation_deg": 150.0,
             "external_rotation_deg": 35.0, **mopts}
        describe = (f"plane {o['plane_deg']:g} deg, elevation 0 to {o['max_elevation_deg']:g} deg"
                    + (f" with 0 to {o['external_rotation_deg']:g} deg external rotation"
                       if motion == "abduction_external_rotation" else "")
                    + f" over {o['duration']:g} s, {len(t)} samples at {o['rate_hz']:g} Hz")
    results = {m: solve(mod, t, q) for m, mod in models.items()}
    elapsed = time.perf_counter() - t0
    for mode, res in results.items():
        for name in ("contact_force", "muscle_forces", "anterior_margin", "contact_locus", "stability_demand"):
            if not np.all(np.isfinite(getattr(res, name))):
                raise ValueError(f"the model produced non-finite {name} in the {mode} mode; please report this with "
                                 "the input motion")
    first = results[modes[0]]
    lines = _summary_head(label, first, model.body_weight, model, describe)
    if len(modes) == 1:
        lines.append(f"load-sharing mode: {modes[0]} ({mode_summary(modes[0], model.settings)})")
        lines += _summary_mode(first, model.body_weight)
        lines += _summary_region(first, model)
    else:
        for mode, res in results.items():
            lines.append(f"{mode} mode ({mode_summary(mode, models[mode].settings)}):")
            lines += ["  " + x for x in _summary_mode(res, model.body_weight)]
        lines += [x.replace("stability region:", "stability region (the same in every mode):", 1)
                  for x in _summary_region(first, model)]
    say("\n".join(lines))
    n_solved = len(t) * len(modes)
    say(f"rates: {'zero-phase offline estimator' if args.zero_phase else 'causal estimator (as the live node)'}, "
        f"cutoff {model.settings.cutoff_hz:g} Hz; computed in {elapsed:.2f} s "
        f"({1e3 * elapsed / n_solved:.2f} ms per sample"
        + (f" and mode, {len(modes)} modes)" if len(modes) > 1 else ")"))
    if args.csv is not None:
        from ..table import write_csv  # noqa: PLC0415

        for mode, path in csv_paths.items():
            try:
                n = write_csv(path, t, results[mode])
            except OSError as err:
                raise OSError(f"--csv: cannot write {path}: {err.strerror or err}") from err
            say(f"wrote {path} ({n} rows" + (f", {mode} mode)" if len(modes) > 1 else ")"))
    if args.figures is not None:
        paths = _figures(args, models, motion, label, t, results, hand, solve, mopts)
        say(f"wrote {len(paths)} figures to {args.figures}: " + ", ".join(p.name for p in paths.values()))
    return 0


def _figures(args, models, motion, label, t, results, hand, solve, mopts) -> dict:
    from .. import figures  # noqa: PLC0415
    from ..motions import builtin_motion  # noqa: PLC0415

    modes = tuple(models)
    model = models[modes[0]]
    several = len(modes) > 1
    hand_text = f", {hand:g} kg in the hand" if hand else ""
    extra = (f"Subject {model.anatomy.arm.body_mass:g} kg, {model.anatomy.side} side; anatomy: {model.anatomy.name}; "
             f"rates from the {'zero-phase' if args.zero_phase else 'causal'} estimator.")
    sides = model.settings.region_sides if (several or modes[0] != "paper") else None
    demand = model.settings.stability_demand

    def sets_of(name, res_by_mode, tt):
        return [figures.ResultSet((figures.mode_label(m, models[m].settings) if several else name) + hand_text,
                                  res_by_mode[m], tt,
                                  model.body_weight, m) for m in modes]

    def demand_set(name, res, tt):
        return figures.ResultSet(name + hand_text, res, tt, model.body_weight, modes[0])

    this = sets_of(label, results, t)
    if motion is None:
        return figures.motion_figures(args.figures, this, model.anatomy, caption_extra=extra, region_sides=sides,
                                      demand_sets=[demand_set(label, results[modes[0]], t)] if demand else None)
    other = "abduction_external_rotation" if motion == "abduction" else "abduction"
    t2, q2 = builtin_motion(other, **mopts)
    res2 = {m: solve(mod, t2, q2) for m, mod in models.items()}
    companion = sets_of(other, res2, t2)
    pure, combined = (this, companion) if motion == "abduction" else (companion, this)
    d_this, d_other = demand_set(label, results[modes[0]], t), demand_set(other, res2[modes[0]], t2)
    d_sets = ([d_this, d_other] if motion == "abduction" else [d_other, d_this]) if demand else None
    return figures.paper_figures(args.figures, pure, combined, model.anatomy, caption_extra=extra, region_sides=sides,
                                 demand_sets=d_sets, title_note=" (load-sharing modes)" if several else "")
