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

figures (--figures DIR): PNG files. With a built-in motion the paper's set is drawn, running the
companion motion with the same options: from abduction fig3_contact_force.png,
fig4_muscle_forces.png and fig5_contact_locus_abduction.png; from abduction with external
rotation fig6_contact_locus_combined.png, fig7_rotator_cuff_locus.png, fig8_deltoid_locus.png
and fig9_balance_angles.png. With --input, your motion is drawn in contact_force.png,
muscle_forces.png, contact_locus.png, rotator_cuff_locus.png, deltoid_locus.png and
balance_angles.png.

examples:
  shoulder-stability simulate --motion abduction --csv abduction.csv --figures figures/
  shoulder-stability simulate --motion abduction_external_rotation --hand-load-kg 2
  shoulder-stability simulate --input my_motion.csv --radians --body-mass-kg 82 --side left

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
    subj.add_argument("--load-sharing", choices=LOAD_SHARING_MODES, default=None, metavar="MODE",
                      help="load-sharing mode: %(choices)s (default: the model file's, paper: the paper's minimum "
                           "squared stress; see the model file for the others)")
    subj.add_argument("--zero-phase", action="store_true",
                      help="estimate angular velocity and acceleration with the offline zero-phase estimator "
                           "(central differences on rotations, forward-backward low-pass) instead of the causal "
                           "one the live node uses")
    out = p.add_argument_group("output")
    out.add_argument("--csv", type=Path, default=None, metavar="OUT",
                     help="write one row per sample with every output of the model (columns below)")
    out.add_argument("--figures", type=Path, default=None, metavar="DIR",
                     help="write PNG figures analogous to the paper's Figs. 3-9 into DIR (created if needed)")
    out.add_argument("--quiet", action="store_true", help="print nothing but errors")
    p.set_defaults(func=run, _parser=p)
    return p


class _UsageError(Exception):
    pass


def _motion_options(args) -> dict:
    return {k: getattr(args, k) for k in MOTION_OPTIONS if getattr(args, k) is not None}


def _summary(label, t, res, body_weight, model, describe) -> str:
    import numpy as np  # noqa: PLC0415

    from ..model import SolveStatus, StabilityState  # noqa: PLC0415

    el = np.degrees(res.humerothoracic[:, 1])
    mag = res.contact_force_magnitude
    k = int(np.argmax(mag))
    lines = [f"motion: {label}: {describe}",
             f"subject: {model.anatomy.arm.body_mass:g} kg ({body_weight:.1f} N), {model.anatomy.side} side, "
             f"hand load {float(np.max(res.hand_load_kg)):g} kg; anatomy: {model.anatomy.name}",
             f"contact force: peak {mag[k]:.0f} N ({100 * mag[k] / body_weight:.0f} %BW) at {el[k]:.0f} deg "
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
    return "\n".join(lines)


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


def _run(args) -> int:
    import numpy as np  # noqa: PLC0415

    from ..model import ShoulderModel  # noqa: PLC0415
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
    overrides = {k: v for k, v in (("body_mass_kg", args.body_mass_kg), ("side", args.side),
                                   ("load_sharing_mode", args.load_sharing)) if v is not None}
    if args.config is not None and not args.config.is_file():
        raise OSError(f"--config: no such file: {args.config}")
    try:
        model = ShoulderModel.from_config(args.config, **overrides)
    except ValueError as err:
        msg = str(err)
        for flat, option in (("body_mass_kg", "--body-mass-kg"), ("side", "--side"),
                             ("load_sharing_mode", "--load-sharing")):
            msg = msg.replace(f"{flat} (in overrides)", f"{option} ({flat})")
        raise ValueError(msg) from err
    hand = model.settings.hand_load_kg if args.hand_load_kg is None else args.hand_load_kg
    if hand > 200.0:
        raise _UsageError(f"--hand-load-kg must be <= 200 kg, got {hand:g}")
    if args.csv is not None and args.csv.is_dir():
        raise _UsageError(f"--csv {args.csv} is a directory; give a file name")
    if args.csv is not None and not args.csv.parent.is_dir():
        raise _UsageError(f"--csv {args.csv}: the directory {args.csv.parent} does not exist")
    if args.figures is not None and args.figures.exists() and not args.figures.is_dir():
        raise _UsageError(f"--figures {args.figures} exists and is not a directory")

    def solve(t, q):
        try:
            return model.solve_batch(t, q, zero_phase=args.zero_phase, hand_load_kg=hand)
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
    res = solve(t, q)
    elapsed = time.perf_counter() - t0
    for name in ("contact_force", "muscle_forces", "anterior_margin", "contact_locus"):
        if not np.all(np.isfinite(getattr(res, name))):
            raise ValueError(f"the model produced non-finite {name}; please report this with the input motion")
    say(_summary(label, t, res, model.body_weight, model, describe))
    say(f"rates: {'zero-phase offline estimator' if args.zero_phase else 'causal estimator (as the live node)'}, "
        f"cutoff {model.settings.cutoff_hz:g} Hz; computed in {elapsed:.2f} s "
        f"({1e3 * elapsed / len(t):.2f} ms per sample)")
    if args.csv is not None:
        from ..table import write_csv  # noqa: PLC0415

        try:
            n = write_csv(args.csv, t, res)
        except OSError as err:
            raise OSError(f"--csv: cannot write {args.csv}: {err.strerror or err}") from err
        say(f"wrote {args.csv} ({n} rows)")
    if args.figures is not None:
        paths = _figures(args, model, motion, label, t, res, hand, solve, mopts)
        say(f"wrote {len(paths)} figures to {args.figures}: " + ", ".join(p.name for p in paths.values()))
    return 0


def _figures(args, model, motion, label, t, res, hand, solve, mopts) -> dict:
    from .. import figures  # noqa: PLC0415
    from ..motions import builtin_motion  # noqa: PLC0415

    hand_text = f", {hand:g} kg in the hand" if hand else ""
    extra = (f"Subject {model.anatomy.arm.body_mass:g} kg, {model.anatomy.side} side; anatomy: {model.anatomy.name}; "
             f"rates from the {'zero-phase' if args.zero_phase else 'causal'} estimator.")
    this = figures.ResultSet(label + hand_text, res, t, model.body_weight)
    if motion is None:
        return figures.motion_figures(args.figures, [this], model.anatomy, caption_extra=extra)
    other = "abduction_external_rotation" if motion == "abduction" else "abduction"
    t2, q2 = builtin_motion(other, **mopts)
    companion = figures.ResultSet(other + hand_text, solve(t2, q2), t2, model.body_weight)
    pure, combined = (this, companion) if motion == "abduction" else (companion, this)
    return figures.paper_figures(args.figures, [pure], [combined], model.anatomy, caption_extra=extra)
