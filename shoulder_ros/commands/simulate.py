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
Run a motion of the arm through the glenohumeral model (the muscle lines of its muscle set) and
report the muscle forces, the glenohumeral contact force and the stability measures.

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
--input by extension: .csv (below); .mot/.sto OpenSim coordinates (MoBL-ARMS elv_angle,
shoulder_elv, shoulder_rot; or the thoracoscapular model's plane_elv, shoulder_elv, axial_rot with
its scapula coordinates, read as a tracked scapula; needs opensim); .c3d/.trc markers IJ, PX, C7,
T8 and GH, EL, EM (GH estimated from AA, AI, TS, PC, AC when absent; --marker NAME=LABEL maps
names; the recorded arm is --side). Details: docs/inputs.md.

elbow (--elbow): a .csv column elbow_flexion (or elbow, elbow_angle; elbow_flexion_deg,
elbow_flexion_rad) or the OpenSim coordinate elbow_flexion gives the elbow flexion per sample (0
extended, positive flexion, -10 to 160 deg): the forearm, hand, held load and the biarticular
lines follow it, and --csv writes it back as elbow_flexion_deg. auto (default): used when the
file has it, else the elbow extended; input: required (an error without it); extended: ignored.

input CSV (--input): UTF-8 text (a byte-order mark, as Excel writes it, is fine), a header row,
then one row per sample, comma-separated, with the columns
  time                 (or t, stamp) time, strictly increasing
  plane_of_elevation   (or plane, phi)
  elevation            (or theta)
  axial_rotation       (or axial, psi)
Names are case-insensitive and may start with ht_, so the table --csv writes is itself an input.
A unit suffix decides its column's unit: time_s or time_ms; elevation_deg or elevation_rad (also
written "elevation [deg]", "elevation (rad)"). Columns without a suffix are in seconds and in
degrees, or in radians with --radians; --radians with a _deg column is an error (and a warning
says when unsuffixed "degrees" all lie within +/-pi, as radians would). Other columns are
ignored; two columns of the same name, or two for the same angle, are an error. Every row has as
many fields as the header; values are finite, angles within one turn. An error names the file,
the line and the column. The file is read in chunks: memory stays that of one chunk however long
the recording (except with --zero-phase or --figures, which need the whole motion at once); a
progress bar is drawn on a terminal. --zero-phase needs a uniform sampling.

output CSV (--csv): one row per sample: time, humerothoracic and glenohumeral angles [deg],
hand load; for every muscle line of the model (model.muscle_names: 17 with the default preset, 6
with --preset paper) its force [N], stress [kPa], length [mm], wrapping flag, activation and line
of action (anterior and superior angles [deg]); contact force vector [N], magnitude [N and %BW],
loci of the contact force, rotator cuff and deltoid [mm, glenoid frame: X anterior, Y superior];
for every muscle group its resultant force [N], moment [N m] and locus [mm] (group_<name>_...);
contact-force angles, anterior margin [deg], stability region flag, stability demand [kPa^2],
anterior capacity used (fraction of the muscles' capacity needed to keep the force inside the
anterior limit; above 1 they cannot) and its feasibility, validity, stability state,
anterior-instability flag, solver status, moment residual, angular velocity and acceleration
[rad/s, rad/s^2, humerus frame], required moment [N m], compute time. The file appears only when
complete (written under a temporary name, then renamed); an existing file needs --overwrite.

stability demand (every mode): the extra sum of squared muscle stresses, in kPa^2 (summary, CSV
and figures alike; the ROS message carries Pa^2), that the constrained solution needs over the
paper solution to keep the contact force inside the glenoid's stability region, in total and per
muscle group, and stability_feasible, whether bounded muscle forces can keep it inside at all.

summary: the peak contact force is taken over balanced samples only; samples where no muscle
forces within their bounds balance the arm (best effort) are counted apart, with their share and
elevation range.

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

exit status: 0 on success, 2 on a usage or input error (the message names the option or file),
130 when interrupted (Ctrl-C; no CSV is left behind).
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


def _chunk_rows(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a whole number, got {text!r}") from None
    if not 1 <= v <= 1_000_000:
        raise argparse.ArgumentTypeError(f"must be between 1 and 1000000, got {text!r}")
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
    from ..model.config import LOAD_SHARING_MODES, PRESETS  # noqa: PLC0415 - light, no ROS
    from ..motions import MOTIONS  # noqa: PLC0415

    p = subparsers.add_parser(
        "simulate", help="run a built-in or your own motion through the model (CSV table, figures)",
        description=DESCRIPTION, epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    src = p.add_argument_group("motion")
    which = src.add_mutually_exclusive_group()
    which.add_argument("--motion", choices=MOTIONS, default=None,
                       help="built-in motion (default: abduction): %(choices)s")
    which.add_argument("--input", metavar="FILE", type=Path, default=None,
                       help="your own motion, by extension: .csv of time [s] and the three humerothoracic angles "
                            "(format below), OpenSim .mot/.sto (MoBL-ARMS or thoracoscapular-model coordinates), "
                            ".c3d or .trc markers (docs/inputs.md)")
    src.add_argument("--radians", action="store_true",
                     help="the angles in --input are in radians (default: degrees)")
    src.add_argument("--elbow", choices=("auto", "input", "extended"), default=None,
                     help="--input: the file's elbow flexion (auto, the default: used when the file has it; input: "
                          "required; extended: ignored, the elbow straight); built-in motions: extended")
    src.add_argument("--marker", action="append", default=None, metavar="NAME=LABEL",
                     help="--input .c3d/.trc: the file's label of a marker the reader uses (IJ, PX, C7, T8, GH, EL, "
                          "EM; AA, AI, TS, PC, AC to estimate GH), e.g. --marker IJ=CLAV; repeatable")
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
                           "schema); default: the preset's model file (--preset)")
    subj.add_argument("--preset", choices=tuple(PRESETS), default=None,
                      help="model preset when no --config is given: default (config/model.yaml, the extended muscle "
                           "set) or paper (config/model_paper.yaml, the paper's six lines and method); default: "
                           "default")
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
    out.add_argument("--overwrite", action="store_true",
                     help="replace an existing --csv file (without it an existing file is an error); the file is "
                          "written under a temporary name and renamed when complete, so an interrupted run leaves "
                          "the old file, or none")
    out.add_argument("--figures", type=Path, default=None, metavar="DIR",
                     help="write PNG figures analogous to the paper's Figs. 3-9 into DIR (created if needed)")
    out.add_argument("--chunk-rows", type=_chunk_rows, default=None, metavar="N",
                     help="--input: samples read, solved and written at a time (default 20000); memory grows with N, "
                          "the results do not depend on it")
    out.add_argument("--quiet", action="store_true",
                     help="print nothing but errors (no summary, no progress bar; the bar is drawn only on a terminal)")
    p.set_defaults(func=run, _parser=p)
    return p


class _UsageError(Exception):
    pass


def _motion_options(args) -> dict:
    return {k: getattr(args, k) for k in MOTION_OPTIONS if getattr(args, k) is not None}


#: the causal estimator is restarted this many time constants before a chunk (see _ChunkSolver)
WARM_UP_DECAYS = 50.0


class _ChunkSolver:
    """``model.solve_batch`` over consecutive chunks of one motion, equal to one call on the whole.

    The causal rate estimator is a filter whose poles sit at exp(-2 pi f_c dt): its memory of a
    start decays as exp(-2 pi f_c t). Each chunk is solved together with the samples of the
    previous ``WARM_UP_DECAYS / (2 pi f_c)`` seconds (0.8 s at 10 Hz), which are then dropped, so
    the rates equal those of one pass over the whole motion to rounding (the start's trace is
    below e^-50). The stability state, which has hysteresis, is run by one monitor across all
    chunks. Memory: one chunk and the warm-up tail.
    """

    def __init__(self, model, hand_load_kg, zero_phase=False):
        import numpy as np  # noqa: PLC0415

        from ..model.stability import StabilityMonitor  # noqa: PLC0415

        self.model = model
        self.hand = hand_load_kg
        self.zero_phase = zero_phase
        self.warm_s = WARM_UP_DECAYS / (2.0 * math.pi * model.settings.cutoff_hz)
        self._tail_t = np.zeros(0)
        self._tail_q = np.zeros((0, 3))
        self._tail_e = np.zeros(0)
        self._monitor = StabilityMonitor.from_settings(model.settings)
        self._solver_state = model.new_state()  # one warm start across the chunks, as one call has
        self.chunks = 0

    def solve(self, t, q, scapula=None, elbow=None):
        import numpy as np  # noqa: PLC0415

        from ..model.stability import monitored  # noqa: PLC0415

        if self.zero_phase and self.chunks:
            raise ValueError("the zero-phase estimator needs the whole motion in one chunk")
        if scapula is not None:  # a tracked scapula: the whole motion is one chunk
            if self.chunks:
                raise ValueError("a tracked-scapula motion is solved in one chunk")
            self.chunks += 1
            return self.model.solve_batch(t, q, zero_phase=self.zero_phase, scapula=scapula, hand_load_kg=self.hand,
                                          elbow_flexion=elbow, solver_state=self._solver_state)
        w = len(self._tail_t)
        tt = np.concatenate([self._tail_t, t]) if w else t
        qq = np.concatenate([self._tail_q, q]) if w else q
        ee = None if elbow is None else (np.concatenate([self._tail_e, elbow]) if w else elbow)
        res = self.model.solve_batch(tt, qq, zero_phase=self.zero_phase, hand_load_kg=self.hand, elbow_flexion=ee,
                                     solver_state=self._solver_state)
        if w:
            res = res.sample(slice(w, None))
        mon = self._monitor
        judged, margins = monitored(self.model.settings, res)
        res.state = np.array([mon.update(bool(v), float(m)) for v, m in zip(judged, margins)], dtype=np.int64)
        keep = tt >= tt[-1] - self.warm_s
        self._tail_t, self._tail_q = tt[keep].copy(), qq[keep].copy()
        if ee is not None:
            self._tail_e = ee[keep].copy()
        self.chunks += 1
        return res


def _span_text(spans, limit=4) -> str:
    """'10.0-13.7 deg, 20.5 deg, ...' from (lowest, highest) elevation pairs; repeats are counted."""
    counts = {}
    for lo, hi in spans:
        text = f"{lo:.1f} deg" if abs(hi - lo) < 0.05 else f"{lo:.1f}-{hi:.1f} deg"
        counts[text] = counts.get(text, 0) + 1
    parts = [t if c == 1 else f"{t} ({c} stretches)" for t, c in list(counts.items())[:limit]]
    return ", ".join(parts) + (f", ... ({len(spans)} stretches in all)" if len(counts) > limit else "")


class _Tally:
    """The summary of one run, gathered chunk by chunk (bounded memory)."""

    TARGETS = (30.0, 60.0, 90.0)

    def __init__(self, model):
        from ..model import SolveStatus  # noqa: PLC0415

        self.model = model
        self.bw = model.body_weight
        self.n = 0
        self.status = dict.fromkeys(SolveStatus, 0)
        self.balanced_codes = (int(SolveStatus.CLOSED_FORM), int(SolveStatus.BOUNDED))
        self.peak = None  # (N, %BW, elevation) over balanced samples
        self.unbalanced = 0
        self.unb_range = None  # (lowest, highest) elevation of unbalanced samples
        self.unb_peak_pct = 0.0
        self.monotonic = True
        self._last = None  # (elevation, contact N) of the previous sample
        self.at = {}
        self.margin = None  # (smallest margin deg, elevation) over valid samples
        self.n_valid = 0
        self.n_unstable = 0
        self.spans = []  # (lowest, highest) elevation of each stretch of samples with the region out of reach
        self._open = False
        self.n_out = 0
        self.n_feas = 0
        self.demand_sum = 0.0
        self.cuff_sum = 0.0
        self.demand_max = None  # (kPa^2, elevation)
        self.capacity_max = None  # (fraction, elevation)
        self.n_capacity_out = 0
        self.hand = 0.0

    def add(self, res):
        import numpy as np  # noqa: PLC0415

        from ..model import StabilityState  # noqa: PLC0415
        from ..table import KPA2  # noqa: PLC0415

        el = np.degrees(np.asarray(res.humerothoracic)[:, 1])
        mag = np.asarray(res.contact_force_magnitude, dtype=float)
        pct = 100.0 * np.asarray(res.contact_force_bw, dtype=float)
        status = np.asarray(res.status)
        n = len(el)
        self.hand = max(self.hand, float(np.max(res.hand_load_kg)))
        for s in self.status:
            self.status[s] += int(np.sum(status == int(s)))
        bal = np.isin(status, self.balanced_codes)
        if bal.any():
            k = int(np.flatnonzero(bal)[np.argmax(mag[bal])])
            if self.peak is None or mag[k] > self.peak[0]:
                self.peak = (float(mag[k]), float(pct[k]), float(el[k]))
        if (~bal).any():
            lo, hi = float(el[~bal].min()), float(el[~bal].max())
            self.unbalanced += int((~bal).sum())
            self.unb_range = (lo, hi) if self.unb_range is None else (min(lo, self.unb_range[0]),
                                                                      max(hi, self.unb_range[1]))
            self.unb_peak_pct = max(self.unb_peak_pct, float(pct[~bal].max()))
        # contact force at fixed elevations, while the elevation rises monotonically
        e_all = el if self._last is None else np.concatenate([[self._last[0]], el])
        m_all = mag if self._last is None else np.concatenate([[self._last[1]], mag])
        b_all = bal if self._last is None else np.concatenate([[self._last[2]], bal])
        if len(e_all) > 1 and not np.all(np.diff(e_all) > 0):
            self.monotonic = False
        if self.monotonic:
            for e in self.TARGETS:
                if e not in self.at and e_all[0] <= e <= e_all[-1]:
                    k = int(np.searchsorted(e_all, e))  # e_all[k - 1] < e <= e_all[k]
                    both = bool(b_all[k]) and (k == 0 or bool(b_all[k - 1]))
                    self.at[e] = float(np.interp(e, e_all, m_all)) if both else None  # None: best effort there
        self._last = (float(el[-1]), float(mag[-1]), bool(bal[-1]))
        valid = np.asarray(res.valid, dtype=bool)
        self.n_valid += int(valid.sum())
        self.n_unstable += int(np.sum(np.asarray(res.state) == int(StabilityState.UNSTABLE)))
        if valid.any():
            margin = np.degrees(np.asarray(res.anterior_margin, dtype=float))
            km = int(np.flatnonzero(valid)[np.argmin(margin[valid])])
            if self.margin is None or margin[km] < self.margin[0]:
                self.margin = (float(margin[km]), float(el[km]))
        feas = np.asarray(res.stability_feasible, dtype=bool)
        out = ~feas
        self.n_out += int(out.sum())
        idx = np.flatnonzero(out)
        if len(idx):
            runs = np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1)
            for r in runs:
                lo, hi = float(el[r].min()), float(el[r].max())
                if self._open and r[0] == 0:
                    a, b = self.spans[-1]
                    self.spans[-1] = (min(a, lo), max(b, hi))
                else:
                    self.spans.append((lo, hi))
        self._open = bool(out[-1])
        if feas.any():
            total = np.asarray(res.stability_demand, dtype=float) / KPA2
            cuff = np.asarray(res.stability_demand_cuff, dtype=float) / KPA2
            self.n_feas += int(feas.sum())
            self.demand_sum += float(total[feas].sum())
            self.cuff_sum += float(cuff[feas].sum())
            k = int(np.flatnonzero(feas)[np.argmax(total[feas])])
            if self.demand_max is None or total[k] > self.demand_max[0]:
                self.demand_max = (float(total[k]), float(el[k]))
        cap = getattr(res, "anterior_capacity", None)
        if cap is not None:
            cap = np.asarray(cap, dtype=float)
            k = int(np.argmax(cap))
            if self.capacity_max is None or cap[k] > self.capacity_max[0]:
                self.capacity_max = (float(cap[k]), float(el[k]))
            self.n_capacity_out += int(np.sum(~np.asarray(res.anterior_capacity_feasible, dtype=bool)))
        self.n += n

    def mode_lines(self) -> list:
        """Contact force, best effort, margin, capacity and solver lines."""
        n = self.n
        if self.peak is not None:
            N, p, e = self.peak
            lines = [f"contact force: peak {N:.0f} N ({p:.0f} %BW) at {e:.0f} deg of elevation "
                     f"(over the {n - self.unbalanced} balanced samples)"]
        else:
            lines = [f"contact force: no balanced sample: all {n} are best effort or failed"]
        parts = [f"{e:g} deg best effort" if v is None else f"{e:g} deg {v:.0f} N ({100 * v / self.bw:.0f} %BW)"
                 for e, v in sorted(self.at.items())]
        if parts and self.monotonic:
            lines.append("  at " + ", ".join(parts))
        if self.unbalanced:
            lo, hi = self.unb_range
            where = f"{lo:.1f} deg" if abs(hi - lo) < 0.05 else f"{lo:.1f}-{hi:.1f} deg"
            lines.append(f"  best effort (no muscle forces within their bounds balance the arm): {self.unbalanced} of "
                         f"{n} samples ({100.0 * self.unbalanced / n:.1f} %), elevation {where}; their contact force "
                         f"(up to {self.unb_peak_pct:.0f} %BW) is not an estimate and is left out of the peak")
        if self.margin is not None:
            m, e = self.margin
            lines.append(f"anterior margin: smallest {m:+.1f} deg at {e:.0f} deg of elevation; {self.n_unstable} of "
                         f"{n} samples unstable, {n - self.n_valid} without a valid estimate")
        else:
            lines.append(f"anterior margin: no sample has a valid estimate ({n} samples)")
        if self.capacity_max is not None:
            c, e = self.capacity_max
            lines.append(f"anterior capacity used: largest {100 * c:.1f} % at {e:.0f} deg of elevation"
                         + (f"; more than the muscles have on {self.n_capacity_out} of {n} samples"
                            if self.n_capacity_out else ""))
        lines.append("load sharing: " + ", ".join(f"{k.name.lower()} {v}" for k, v in self.status.items() if v))
        return lines

    def region_lines(self) -> list:
        """Where the stability region is out of reach, and the stability demand [kPa^2]."""
        from ..table import DEMAND_UNIT  # noqa: PLC0415

        if not self.model.settings.stability_demand:
            return ["stability demand: not computed (stability_demand is false in the model file)"]
        where = f" (elevation {_span_text(self.spans)})" if self.spans else ""
        lines = [f"stability region: out of reach on {self.n_out} of {self.n} samples{where}"]
        if self.n_feas:
            mean = self.demand_sum / self.n_feas
            share = 100.0 * (self.cuff_sum / self.n_feas) / mean if mean > 0 else 0.0
            big, e = self.demand_max
            lines.append(f"stability demand (extra sum of squared stresses to keep the force inside, {DEMAND_UNIT}): "
                         f"mean {mean:,.0f} {DEMAND_UNIT} where reachable, rotator cuff {share:.0f} %; largest "
                         f"{big:,.0f} {DEMAND_UNIT} at {e:.0f} deg of elevation")
        return lines


def _summary_head(label, tally, model, describe) -> list:
    names = model.muscle_names
    shown = ", ".join(names)
    return [f"motion: {label}: {describe}",
            f"subject: {model.anatomy.arm.body_mass:g} kg ({model.body_weight:.1f} N), {model.anatomy.side} shoulder, "
            f"hand load {tally.hand:g} kg",
            f"model: {len(names)} muscle lines, set {model.settings.muscle_set} ({shown}); anatomy file's name: "
            f"{model.anatomy.name!r}"]


def run(args) -> int:
    parser = args._parser
    try:
        return _run(args)
    except _UsageError as err:
        parser.error(str(err))  # exits with status 2
    except KeyboardInterrupt:
        print("shoulder-stability simulate: interrupted; no CSV was written (an existing one is unchanged)",
              file=sys.stderr)
        return 130
    except Exception as err:  # noqa: BLE001 - every known error type below gets a clean message
        from ..model.validation import ConfigError  # noqa: PLC0415
        from ..motions import MotionError  # noqa: PLC0415

        if isinstance(err, (ConfigError, MotionError, ValueError, OSError)):
            print(f"shoulder-stability simulate: error: {_os_text(err) if isinstance(err, OSError) else err}",
                  file=sys.stderr)
            return 2
        raise
    return 0


class _WriteError(OSError):
    """Writing the CSV failed (full disk, size limit, I/O error): nothing was left behind."""

    def __init__(self, err: OSError, path):
        super().__init__(err.errno, err.strerror or str(err), str(path))

    def __str__(self):
        import errno  # noqa: PLC0415

        why = "no space left on the device" if self.errno == errno.ENOSPC else (self.strerror or "write error")
        return f"--csv: cannot write {self.filename}: {why}; no CSV was written (an existing one is unchanged)"


def _os_text(err: OSError) -> str:
    if isinstance(err, _WriteError):
        return str(err)
    import errno  # noqa: PLC0415

    if err.errno == errno.ENOSPC:
        return f"no space left on the device writing {err.filename or ''}".rstrip()
    if err.errno in (errno.EACCES, errno.EPERM):
        return f"permission denied: {err.filename}"
    if err.errno is not None and err.strerror:
        return f"{err.strerror}: {err.filename}" if err.filename else err.strerror
    return str(err)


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
            if args.config is not None:
                model = ShoulderModel.from_config(args.config, **o)
            else:
                model = ShoulderModel.from_config(preset=args.preset or "default", **o)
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


def _source(args, motion, mopts):
    """(label, describe(n, t0, t1), chunks iterator factory, rows estimate, closer) of the motion."""
    from ..motions import CHUNK_ROWS, MotionCsv, builtin_motion  # noqa: PLC0415

    if args.input is None:
        t, q = builtin_motion(motion, **mopts)
        o = {"plane_deg": 0.0, "duration": 10.0, "rate_hz": 100.0, "max_elevation_deg": 150.0,
             "external_rotation_deg": 35.0, **mopts}
        text = (f"plane {o['plane_deg']:g} deg, elevation 0 to {o['max_elevation_deg']:g} deg"
                + (f" with 0 to {o['external_rotation_deg']:g} deg external rotation"
                   if motion == "abduction_external_rotation" else "")
                + f" over {o['duration']:g} s, {len(t)} samples at {o['rate_hz']:g} Hz")
        return motion, (lambda n, t0, t1: text), iter([(t, q, None, None)]), len(t), None
    elbow = args.elbow or "auto"
    if args.input.suffix.lower() != ".csv" or args.marker:
        from ..motion_files import parse_marker_map  # noqa: PLC0415
        from ..motions import read_motion  # noqa: PLC0415

        mf = read_motion(args.input, degrees=False if args.radians else None, markers=parse_marker_map(args.marker),
                         side=args._side, elbow=elbow)
        chunk = (mf.t, mf.q, mf.scapula, mf.elbow)
        return (args.input.name, lambda n, t0, t1: f"{n} samples over {t1 - t0:.6g} s from {args.input} "
                f"({mf.description})", iter([chunk]), len(mf.t), None)
    reader = MotionCsv(args.input, degrees=False if args.radians else None, elbow=elbow)
    whole = args.zero_phase or args.figures is not None
    units = reader.describe_units()

    def describe(n, t0, t1):
        return f"{n} samples over {t1 - t0:.6g} s from {args.input} ({units})"

    def chunks():
        import numpy as np  # noqa: PLC0415

        size = args.chunk_rows or CHUNK_ROWS
        if not whole:
            for t, q, e in reader.chunks(size, with_elbow=True):
                yield t, q, None, e
            return
        parts = list(reader.chunks(size, with_elbow=True))
        if parts:
            yield (np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts]), None,
                   np.concatenate([p[2] for p in parts]) if reader.has_elbow else None)

    args._reader = reader
    return args.input.name, describe, chunks(), reader.rows_estimate, reader.close


def _run(args) -> int:
    import contextlib  # noqa: PLC0415

    import numpy as np  # noqa: PLC0415

    from ..figures import mode_summary  # noqa: PLC0415
    from ..motions import MotionError  # noqa: PLC0415
    from ..progress import progress  # noqa: PLC0415
    from ..table import AtomicFile, TableWriter  # noqa: PLC0415

    say = (lambda *a: None) if args.quiet else print  # noqa: E731
    mopts = _motion_options(args)
    if args.input is not None and mopts:
        raise _UsageError("--" + ", --".join(k.replace("_", "-") for k in mopts)
                          + " shape(s) the built-in motions and cannot be used with --input")
    if args.radians and args.input is None:
        raise _UsageError("--radians applies to --input only")
    if args.elbow is not None and args.input is None:
        raise _UsageError("--elbow applies to --input (a built-in motion keeps the elbow extended)")
    if args.marker and (args.input is None or args.input.suffix.lower() not in (".c3d", ".trc")):
        raise _UsageError("--marker applies to --input with a .c3d or .trc file")
    if args.preset is not None and args.config is not None:
        raise _UsageError("give either --config or --preset, not both")
    if args.overwrite and args.csv is None:
        raise _UsageError("--overwrite applies to --csv")
    if args.chunk_rows is not None and args.input is None:
        raise _UsageError("--chunk-rows applies to --input")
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
    outputs = {m: AtomicFile(path, overwrite=args.overwrite) for m, path in csv_paths.items()}
    for out in outputs.values():
        try:
            out.check()
        except (FileExistsError, IsADirectoryError, FileNotFoundError) as err:
            raise _UsageError(f"--csv: {err}") from None
    if args.figures is not None and args.figures.exists() and not args.figures.is_dir():
        raise _UsageError(f"--figures {args.figures} exists and is not a directory")

    def solve(m, t, q):
        try:
            return m.solve_batch(t, q, zero_phase=args.zero_phase, hand_load_kg=hand)
        except ValueError as err:
            if args.zero_phase:
                raise ValueError(f"--zero-phase: {err}") from err
            raise

    solvers = {m: _ChunkSolver(mod, hand, args.zero_phase) for m, mod in models.items()}
    tallies = {m: _Tally(mod) for m, mod in models.items()}
    keep = args.figures is not None
    kept = {m: [] for m in modes}
    kept_t = []
    n, t_first, t_last = 0, None, None
    e_span = (math.inf, -math.inf)
    solve_s = 0.0
    with contextlib.ExitStack() as stack:
        args._side = model.anatomy.side
        label, describe, chunks, rows_estimate, closer = _source(args, motion, mopts)
        if closer is not None:
            stack.callback(closer)
        files = {m: stack.enter_context(out) for m, out in outputs.items()}
        writers = {m: TableWriter(f, models[m].muscle_names, models[m].group_names) for m, f in files.items()}
        bar = stack.enter_context(progress(rows_estimate * len(modes), desc="simulate", quiet=args.quiet))
        for t, q, scapula, elbow in chunks:
            if elbow is not None:
                e_span = (min(e_span[0], float(elbow.min())), max(e_span[1], float(elbow.max())))
            if t_first is None:
                t_first = float(t[0])
            t_last = float(t[-1])
            for mode in modes:
                try:
                    c0 = time.perf_counter()
                    res = solvers[mode].solve(t, q, scapula, elbow)
                    solve_s += time.perf_counter() - c0
                except ValueError as err:
                    if args.zero_phase:
                        raise ValueError(f"--zero-phase: {err}") from err
                    raise
                for name in ("contact_force", "muscle_forces", "anterior_margin", "contact_locus",
                             "stability_demand"):
                    if not np.all(np.isfinite(getattr(res, name))):
                        raise ValueError(f"the model produced non-finite {name} in the {mode} mode; please report "
                                         "this with the input motion")
                tallies[mode].add(res)
                if mode in writers:
                    try:
                        writers[mode].write(t, res, None if elbow is None else
                                            {"elbow_flexion_deg": np.degrees(elbow)})
                    except OSError as err:
                        raise _WriteError(err, outputs[mode].path) from err
                if keep:
                    kept[mode].append(res)
                res = None  # noqa: F841 - free this chunk's result before the next one is solved
                bar.update(len(t))
            if keep:
                kept_t.append(t)
            n += len(t)
        if n < 2:
            raise MotionError(f"motion file {args.input} needs a header row and at least two samples, got {n}")
        for mode, out in outputs.items():
            try:
                out.commit()
            except OSError as err:
                raise _WriteError(err, out.path) from err
    elapsed = solve_s
    first = tallies[modes[0]]
    lines = _summary_head(label, first, model, describe(n, t_first, t_last))
    if e_span[0] <= e_span[1]:
        lines.append(f"elbow flexion from the input: {math.degrees(e_span[0]):.1f} to {math.degrees(e_span[1]):.1f} deg "
                     "(forearm, hand, held load and biarticular lines follow it)")
    if len(modes) == 1:
        lines.append(f"load-sharing mode: {modes[0]} ({mode_summary(modes[0], model.settings)})")
        lines += first.mode_lines()
        lines += first.region_lines()
    else:
        for mode, tally in tallies.items():
            lines.append(f"{mode} mode ({mode_summary(mode, models[mode].settings)}):")
            lines += ["  " + x for x in tally.mode_lines()]
        lines += [x.replace("stability region:", "stability region (the same in every mode):", 1)
                  for x in first.region_lines()]
    say("\n".join(lines))
    warning = getattr(args, "_reader", None) and args._reader.unit_warning()
    if warning and not args.quiet:
        print(f"shoulder-stability simulate: warning: {warning}", file=sys.stderr)
    n_solved = n * len(modes)
    say(f"rates: {'zero-phase offline estimator' if args.zero_phase else 'causal estimator (as the live node)'}, "
        f"cutoff {model.settings.cutoff_hz:g} Hz; computed in {elapsed:.2f} s "
        f"({1e3 * elapsed / n_solved:.2f} ms per sample"
        + (f" and mode, {len(modes)} modes)" if len(modes) > 1 else ")"))
    for mode, out in outputs.items():
        say(f"wrote {out.path} ({n} rows" + (f", {mode} mode)" if len(modes) > 1 else ")"))
    if args.figures is not None:
        from ..model.core import Result  # noqa: PLC0415

        t = np.concatenate(kept_t)
        results = {m: (v[0] if len(v) == 1 else _concat(Result, v)) for m, v in kept.items()}
        paths = _figures(args, models, motion, label, t, results, hand, solve, mopts)
        say(f"wrote {len(paths)} figures to {args.figures}: " + ", ".join(p.name for p in paths.values()))
    return 0


def _concat(cls, parts):
    import dataclasses  # noqa: PLC0415

    import numpy as np  # noqa: PLC0415

    return cls(**{f.name: np.concatenate([np.asarray(getattr(p, f.name)) for p in parts])
                  for f in dataclasses.fields(cls)})


def _figures(args, models, motion, label, t, results, hand, solve, mopts) -> dict:
    from .. import figures  # noqa: PLC0415
    from ..motions import builtin_motion  # noqa: PLC0415

    modes = tuple(models)
    model = models[modes[0]]
    several = len(modes) > 1
    hand_text = f", {hand:g} kg in the hand" if hand else ""
    extra = (f"Subject {model.anatomy.arm.body_mass:g} kg, {model.anatomy.side} shoulder; {len(model.muscle_names)} "
             f"muscle lines (set {model.settings.muscle_set}) of the anatomy named '{model.anatomy.name}'; rates from "
             f"the {'zero-phase' if args.zero_phase else 'causal'} estimator.")
    sides = model.settings.region_sides if (several or modes[0] != "paper") else None
    demand = model.settings.stability_demand

    def sets_of(name, res_by_mode, tt):
        return [figures.ResultSet.of_model((figures.mode_label(m, models[m].settings) if several else name)
                                           + hand_text, res_by_mode[m], tt, models[m], m) for m in modes]

    def demand_set(name, res, tt):
        return figures.ResultSet.of_model(name + hand_text, res, tt, model, modes[0])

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
