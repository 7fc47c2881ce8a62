"""Figures of a simulated or recorded motion, analogous to the paper's Figs. 3 to 9.

Every function takes one or more labelled result sets (:class:`ResultSet`), so that runs can be
compared side by side (hand loads, subjects, load-sharing modes) without new plotting code:
curves against elevation are overlaid, loci and balance angles get one panel per set. Each
figure has a title, axis labels with units, a legend and a caption under the axes that says
what is drawn and where reference values come from.

matplotlib is imported on first use, with the Agg renderer through the object-oriented API
(``matplotlib.figure.Figure`` and ``FigureCanvasAgg``): nothing here touches pyplot's global
state or needs a display. No ROS import.

Frames and signs: loci are in the glenoid frame (X anterior, Y superior) in mm; balance angles
are the angle of a line of action from the glenoid centre line in the anterior-posterior plane
(positive anterior), as defined in :mod:`shoulder_ros.model.stability`.
"""

from __future__ import annotations

import math
import textwrap
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .model.anatomy import MUSCLE_NAMES

__all__ = [
    "ResultSet",
    "contact_force_figure",
    "muscle_forces_figure",
    "locus_figure",
    "balance_angles_figure",
    "stability_rim",
    "motion_figures",
    "paper_figures",
    "PAPER_FIGURES",
    "MOTION_FIGURES",
]

MUSCLE_LONG_NAMES = {"AD": "anterior deltoid", "MD": "middle deltoid", "PD": "posterior deltoid",
                     "SS": "supraspinatus", "IS": "infraspinatus + teres minor", "SC": "subscapularis"}
MUSCLE_COLOURS = {"AD": "#1f77b4", "MD": "#ff7f0e", "PD": "#2ca02c", "SS": "#d62728", "IS": "#9467bd",
                  "SC": "#8c564b"}
SET_STYLES = ("-", "--", "-.", ":")
SET_COLOURS = ("#1f4e79", "#c55a11", "#548235", "#7030a0", "#bf9000", "#2e75b6")
#: a muscle carrying less than this [N] is drawn as not recruited in the balance-angle figure
RECRUITED_N = 1.0
LOCUS_KINDS = {
    "contact": ("contact_locus_valid", "contact_locus", "glenohumeral contact force"),
    "rotator_cuff": ("rotator_cuff_locus_valid", "rotator_cuff_locus", "rotator-cuff resultant (SS + IS + SC)"),
    "deltoid": ("deltoid_locus_valid", "deltoid_locus", "deltoid resultant (AD + MD + PD)"),
}
#: file name -> what it shows, for the paper's figure set (:func:`paper_figures`)
PAPER_FIGURES = {
    "fig3_contact_force.png": "Fig. 3: contact-force magnitude against elevation (pure abduction)",
    "fig4_muscle_forces.png": "Fig. 4: the six muscle forces against elevation (pure abduction)",
    "fig5_contact_locus_abduction.png": "Fig. 5: contact-force locus on the glenoid (pure abduction)",
    "fig6_contact_locus_combined.png": "Fig. 6: contact-force locus (abduction with external rotation)",
    "fig7_rotator_cuff_locus.png": "Fig. 7: rotator-cuff resultant locus (abduction with external rotation)",
    "fig8_deltoid_locus.png": "Fig. 8: deltoid resultant locus (abduction with external rotation)",
    "fig9_balance_angles.png": "Fig. 9: anterior-posterior balance angles (abduction with external rotation)",
}
#: file name -> what it shows, for any motion (:func:`motion_figures`)
MOTION_FIGURES = {
    "contact_force.png": "contact-force magnitude",
    "muscle_forces.png": "the six muscle forces",
    "contact_locus.png": "contact-force locus on the glenoid",
    "rotator_cuff_locus.png": "rotator-cuff resultant locus",
    "deltoid_locus.png": "deltoid resultant locus",
    "balance_angles.png": "anterior-posterior balance angles",
}


@dataclass
class ResultSet:
    """A labelled batch result to draw.

    ``result``: a batch :class:`~shoulder_ros.model.core.Result`; ``t``: its sample times [s]
    (needed only when a motion's elevation is not monotonic and curves are drawn against time);
    ``body_weight_n``: the subject's weight [N] (for the newton axis of the contact-force
    figure; %BW is always drawn from the result itself).
    """

    label: str
    result: object
    t: np.ndarray | None = None
    body_weight_n: float | None = None

    @property
    def elevation_deg(self) -> np.ndarray:
        return np.degrees(np.asarray(self.result.humerothoracic)[:, 1])


# -- matplotlib set-up -------------------------------------------------------------------------
def _new_figure(width, height):
    """(figure, plot subfigure, caption subfigure) with the Agg canvas attached."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: PLC0415
    from matplotlib.figure import Figure  # noqa: PLC0415

    fig = Figure(figsize=(width, height), dpi=100, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _with_caption(fig, caption: str, width_chars: int):
    """Split ``fig`` into a plotting subfigure and a caption below it; returns the plotting one."""
    lines = []
    for para in caption.split("\n"):
        lines += textwrap.wrap(para, width_chars) or [""]
    w, h = fig.get_size_inches()
    cap_h = 0.17 * len(lines) + 0.15
    top, bottom = fig.subfigures(2, 1, height_ratios=[max(h - cap_h, 1.0), cap_h])
    bottom.text(0.01, 0.98, "\n".join(lines), ha="left", va="top", fontsize=8, color="#333333",
                family="sans-serif")
    return top


def _check_sets(sets):
    if isinstance(sets, ResultSet):
        sets = [sets]
    sets = list(sets)
    if not sets:
        raise ValueError("at least one result set is needed")
    for s in sets:
        if not isinstance(s, ResultSet):
            raise TypeError(f"result sets must be ResultSet instances, got {type(s).__name__}")
        if np.ndim(s.result.status) != 1:
            raise ValueError(f"result set {s.label!r} must be a batch result (leading sample axis)")
    return sets


def _x_axis(sets):
    """('elevation', label) when every set's elevation rises monotonically, else ('time', label)."""
    if all(np.all(np.diff(s.elevation_deg) >= -1e-9) for s in sets):
        return "elevation", "humerothoracic elevation (deg)"
    if all(s.t is not None for s in sets):
        return "time", "time (s)"
    return "elevation", "humerothoracic elevation (deg)"


def _x(s, kind):
    return s.elevation_deg if kind == "elevation" else np.asarray(s.t, dtype=float)


def _wrap(label, width=52):
    return "\n".join(textwrap.wrap(label, width)) or label


def _style(k):
    return SET_STYLES[k % len(SET_STYLES)], SET_COLOURS[k % len(SET_COLOURS)]


# -- Fig. 3: contact force ---------------------------------------------------------------------
def contact_force_figure(sets, *, references=True, title=None, caption_extra=""):
    """Contact-force magnitude [%BW, and N when all sets share a body weight] against elevation.

    ``references``: draw the published values of
    :data:`shoulder_ros.validation.reference_data.CONTACT_FORCE_REFERENCES`.
    """
    sets = _check_sets(sets)
    kind, xlabel = _x_axis(sets)
    fig = _new_figure(8.0, 6.2)
    caption = ("Magnitude of the glenohumeral contact force (force of the humerus on the glenoid) in "
               "percent of body weight. " + caption_extra)
    if references:
        from .validation.reference_data import CITATIONS, CONTACT_FORCE_REFERENCES  # noqa: PLC0415

        refs = {r.key: r for r in CONTACT_FORCE_REFERENCES}
        caption += ("\nReference values, published as single values (no curves are reproduced here). Triangle: "
                    f"{refs['model_90deg'].what}. Dotted line: {refs['in_vivo_max'].what}. In vivo, "
                    f"{refs['in_vivo_max'].note}. Both: {CITATIONS[refs['in_vivo_max'].source]}. "
                    f"{refs['delft_underestimate'].what[0].upper()}{refs['delft_underestimate'].what[1:]}: "
                    f"{CITATIONS[refs['delft_underestimate'].source]}.")
    sub = _with_caption(fig, caption, 125)
    ax = sub.subplots()
    for k, s in enumerate(sets):
        ls, col = _style(k)
        ax.plot(_x(s, kind), 100.0 * np.asarray(s.result.contact_force_bw), ls, color=col, lw=2, label=s.label)
    top = max(float(np.max(100.0 * np.asarray(s.result.contact_force_bw))) for s in sets)
    if references:
        r90 = refs["model_90deg"]
        if kind == "elevation":
            ax.plot([r90.elevation_deg], [r90.pct_bw], "v", color="#444444", ms=9,
                    label=f"model studies: up to ~{r90.pct_bw:g} %BW at {r90.elevation_deg:g} deg (unloaded arm)")
        rmax = refs["in_vivo_max"]
        ax.axhline(rmax.pct_bw, ls=":", color="#444444", lw=1.5,
                   label=f"in vivo maximum, heaviest tasks: {rmax.pct_bw:g} %BW (Bergmann et al. 2011)")
        top = max(top, rmax.pct_bw)
    ax.set_ylim(0.0, 1.08 * top)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("contact force (%BW)")
    bws = {round(float(s.body_weight_n), 6) for s in sets if s.body_weight_n}
    if len(bws) == 1 and all(s.body_weight_n for s in sets):
        bw = bws.pop()
        sec = ax.secondary_yaxis("right", functions=(lambda p: p * bw / 100.0, lambda n: n * 100.0 / bw))
        sec.set_ylabel(f"contact force (N), body weight {bw:.0f} N")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(0.0, 0.9), fontsize=8, framealpha=0.9)
    ax.set_title(title or "Glenohumeral contact force")
    return fig


# -- Fig. 4: muscle forces ---------------------------------------------------------------------
def muscle_forces_figure(sets, *, title=None, caption_extra=""):
    """The six muscle forces [N] against elevation, one panel per muscle, one line per set."""
    sets = _check_sets(sets)
    kind, xlabel = _x_axis(sets)
    fig = _new_figure(10.0, 7.0)
    caption = ("Muscle forces from the load sharing (minimum sum of squared muscle stresses, forces between 0 and "
               "k PCSA). A force at zero means the criterion does not recruit that muscle there. " + caption_extra)
    sub = _with_caption(fig, caption, 150)
    axes = sub.subplots(2, 3, sharex=True)
    for j, (m, ax) in enumerate(zip(MUSCLE_NAMES, axes.ravel())):
        for k, s in enumerate(sets):
            ls, col = _style(k)
            ax.plot(_x(s, kind), np.asarray(s.result.muscle_forces)[:, j], ls, color=col, lw=1.8, label=s.label)
        ax.set_title(f"{m}: {MUSCLE_LONG_NAMES[m]}", fontsize=10)
        ax.grid(True, alpha=0.3)
        peak = max(float(np.max(np.asarray(s.result.muscle_forces)[:, j])) for s in sets)
        ax.set_ylim(0.0, max(1.0, 1.06 * peak))  # a muscle never recruited shows 0 to 1 N
        if j % 3 == 0:
            ax.set_ylabel("force (N)")
        if j >= 3:
            ax.set_xlabel(xlabel)
    axes[0, 0].legend(fontsize=8, loc="upper left")
    sub.suptitle(title or "Muscle forces")
    return fig


# -- Figs. 5 to 8: loci --------------------------------------------------------------------------
def stability_rim(anatomy, n: int = 180) -> np.ndarray:
    """(n + 1, 2) anterior and superior coordinates [m] of the stability region's rim on the fossa.

    The boundary of the region the model calls inside
    (:func:`~shoulder_ros.model.stability.inside_region`), from the model's own rim directions
    (:func:`~shoulder_ros.model.stability.rim_directions`), mapped to where the line along each
    direction meets the glenoid sphere; closed (the first point repeated at the end).
    """
    from .model.stability import rim_directions  # noqa: PLC0415

    g = anatomy.glenoid
    u = rim_directions(g.balance_stability_angles, n)
    u = np.vstack([u, u[:1]])
    return g.radius * u[:, :2]


def _glenoid_outline(ax, anatomy, legend=True):
    R = anatomy.glenoid.radius * 1e3
    th = np.linspace(0, 2 * math.pi, 241)
    ax.plot(R * np.cos(th), R * np.sin(th), color="#999999", lw=1, ls="--",
            label=f"glenoid sphere edge (radius {R:.1f} mm)" if legend else None)
    rim = stability_rim(anatomy) * 1e3
    b = {k: math.degrees(v) for k, v in anatomy.glenoid.balance_stability_angles.items()}
    ax.fill(rim[:, 0], rim[:, 1], color="#d9ead3", alpha=0.6, zorder=0)
    ax.plot(rim[:, 0], rim[:, 1], color="#38761d", lw=1.6,
            label=(f"effective rim: balance stability angles {b['anterior']:.0f} deg ant./post., "
                   f"{b['superior']:.0f} deg sup./inf.") if legend else None)
    ax.plot([0], [0], "+", color="k", ms=10, mew=1.5)
    ax.set_aspect("equal")
    lim = 1.08 * R
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.set_xlabel("posterior  <-  X (mm)  ->  anterior")
    ax.set_ylabel("inferior  <-  Y (mm)  ->  superior")
    ax.grid(True, alpha=0.25)


def locus_figure(sets, anatomy, kind: str = "contact", *, title=None, caption_extra="", mark_every_deg=30.0):
    """Locus of the contact force or a muscle group's resultant on the glenoid, one panel per set.

    ``kind``: ``"contact"``, ``"rotator_cuff"`` or ``"deltoid"``. Samples whose force has no
    locus (zero or pointing away from the fossa) are left out and counted in the panel title.
    """
    if kind not in LOCUS_KINDS:
        raise ValueError(f"kind must be one of {', '.join(LOCUS_KINDS)}, got {kind!r}")
    sets = _check_sets(sets)
    from matplotlib import colormaps  # noqa: PLC0415
    from matplotlib.collections import LineCollection  # noqa: PLC0415
    from matplotlib.colors import Normalize  # noqa: PLC0415

    valid_name, xy_name, what = LOCUS_KINDS[kind]
    n = len(sets)
    fig = _new_figure(max(6.5, 5.2 * n + 1.3), 7.8)
    caption = (f"Locus of the {what}: where the line through the joint centre along the force meets the glenoid "
               "sphere, seen from lateral (looking onto the glenoid face), in the glenoid frame (X anterior, Y "
               "superior, Z the outward normal of the fossa). Colour: humerothoracic elevation; labelled dots every "
               f"{mark_every_deg:g} deg. Green: the stability region bounded by the balance stability angles "
               "(effective rim with labrum; Lippitt and Matsen 1993), interpolated as an ellipse between directions; "
               "a locus outside it means the force points out of the fossa. " + caption_extra)
    sub = _with_caption(fig, caption, int(95 + 40 * (n - 1)))
    axes = np.atleast_1d(sub.subplots(1, n, squeeze=False)[0])
    cmap = colormaps["viridis"]
    emax = max(float(np.max(s.elevation_deg)) for s in sets)
    norm = Normalize(0.0, max(emax, 1.0))
    for k, (s, ax) in enumerate(zip(sets, axes)):
        _glenoid_outline(ax, anatomy, legend=(k == 0))
        valid = np.asarray(getattr(s.result, valid_name), dtype=bool)
        xy = np.asarray(getattr(s.result, xy_name)) * 1e3
        el = s.elevation_deg
        # draw contiguous valid runs as coloured segments
        pts = xy.reshape(-1, 1, 2)
        segs = np.concatenate([pts[:-1], pts[1:]], axis=1)
        keep = valid[:-1] & valid[1:]
        lc = LineCollection(segs[keep], cmap=cmap, norm=norm, linewidths=2.5)
        lc.set_array(0.5 * (el[:-1] + el[1:])[keep])
        ax.add_collection(lc)
        marks = np.arange(0.0, emax + 1e-9, mark_every_deg)
        for e in marks:
            idx = np.flatnonzero(valid & (np.abs(el - e) <= max(0.5, 0.02 * mark_every_deg)))
            if len(idx):
                i = idx[np.argmin(np.abs(el[idx] - e))]
                ax.plot(xy[i, 0], xy[i, 1], "o", color=cmap(norm(el[i])), mec="k", ms=6, zorder=5)
                ax.annotate(f"{el[i]:.0f}", (xy[i, 0], xy[i, 1]), textcoords="offset points", xytext=(5, 4),
                            fontsize=8)
        invalid = int((~valid).sum())
        ax.set_title(_wrap(s.label + (f" ({invalid} of {len(valid)} samples without a locus)" if invalid else ""), 64),
                     fontsize=10)
    handles, labels = axes[0].get_legend_handles_labels()
    sub.legend(handles, labels, loc="outside lower center", ncol=2, fontsize=8, frameon=False)
    cb = sub.colorbar(lc, ax=list(axes), shrink=0.8, pad=0.02)
    cb.set_label("humerothoracic elevation (deg)")
    sub.suptitle(title or f"Locus of the {what} on the glenoid")
    return fig


# -- Fig. 9: balance angles ----------------------------------------------------------------------
def balance_angles_figure(sets, anatomy, *, title=None, caption_extra=""):
    """Anterior-posterior angle of each muscle's line of action and of the contact force, per set."""
    sets = _check_sets(sets)
    kind, xlabel = _x_axis(sets)
    n = len(sets)
    fig = _new_figure(max(8.0, 6.0 * n + 1.0), 6.6)
    b_ant = math.degrees(anatomy.glenoid.balance_stability_angles["anterior"])
    b_post = math.degrees(anatomy.glenoid.balance_stability_angles["posterior"])
    caption = ("Angle of each muscle's line of action (force on the humerus, towards its origin) and of the contact "
               "force from the glenoid centre line, projected on the glenoid's anterior-posterior plane, positive "
               "anterior. The paper's Fig. 9 plots the angle with the anterior-posterior direction, i.e. 90 deg minus "
               f"this angle. Shaded: within the balance stability angles (anterior {b_ant:.1f} deg, posterior "
               f"{b_post:.1f} deg; Lippitt and Matsen 1993); a force beyond them points out of the fossa. Muscle "
               f"lines are solid where the muscle carries at least {RECRUITED_N:g} N and thin dotted where it is not "
               "recruited. Beyond +/-90 deg (outside the plot) a line of action points away from the fossa. " + caption_extra)
    sub = _with_caption(fig, caption, int(130 + 50 * (n - 1)))
    axes = np.atleast_1d(sub.subplots(1, n, squeeze=False, sharey=True)[0])
    for k, (s, ax) in enumerate(zip(sets, axes)):
        x = _x(s, kind)
        ang = np.degrees(np.asarray(s.result.muscle_anterior_angles, dtype=float))
        # a line of action turning through "straight away from the fossa" jumps from -180 to
        # +180 deg: break the curve there instead of drawing a vertical line
        jump = np.zeros(ang.shape, dtype=bool)
        jump[1:] = np.abs(np.diff(ang, axis=0)) > 180.0
        ang = np.where(jump, np.nan, ang)
        forces = np.asarray(s.result.muscle_forces)
        for j, m in enumerate(MUSCLE_NAMES):
            col = MUSCLE_COLOURS[m]
            ax.plot(x, ang[:, j], ":", color=col, lw=0.9)
            on = np.where(forces[:, j] >= RECRUITED_N, ang[:, j], np.nan)
            ax.plot(x, on, "-", color=col, lw=1.8, label=f"{m} ({MUSCLE_LONG_NAMES[m]})")
        valid = np.asarray(s.result.contact_locus_valid, dtype=bool)
        cf = np.where(valid, np.degrees(np.asarray(s.result.anterior_angle)), np.nan)
        ax.plot(x, cf, "-", color="k", lw=2.6, label="contact force")
        ax.axhspan(-b_post, b_ant, color="#d9ead3", alpha=0.6, zorder=0)
        ax.axhline(b_ant, color="#38761d", lw=1.4, label=f"anterior balance stability angle ({b_ant:.1f} deg)")
        ax.axhline(-b_post, color="#38761d", lw=1.4, ls="--",
                   label=f"posterior balance stability angle (-{b_post:.1f} deg)")
        ax.axhline(0.0, color="#666666", lw=0.8)
        ax.set_xlabel(xlabel)
        ax.set_title(_wrap(s.label), fontsize=10)
        ax.grid(True, alpha=0.3)
        ax.set_ylim(-100.0, 100.0)
        if k == 0:
            ax.set_ylabel("anterior(+) / posterior(-) angle from the glenoid centre line (deg)")
    axes[-1].legend(loc="best", fontsize=7)
    sub.suptitle(title or "Anterior-posterior balance angles of the lines of action")
    return fig


# -- figure sets ---------------------------------------------------------------------------------
def _save(fig, path, dpi):
    path = Path(path)
    fig.savefig(path, dpi=dpi, metadata={"Software": None})
    return path


def _out_dir(out_dir) -> Path:
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise NotADirectoryError(f"figure directory {out} exists and is not a directory")
    out.mkdir(parents=True, exist_ok=True)
    return out


def motion_figures(out_dir, sets, anatomy, *, dpi: int = 110, caption_extra: str = "") -> dict:
    """The six figures of one or more motions (:data:`MOTION_FIGURES`); returns name -> path."""
    sets = _check_sets(sets)
    out = _out_dir(out_dir)
    figs = {
        "contact_force.png": contact_force_figure(sets, caption_extra=caption_extra),
        "muscle_forces.png": muscle_forces_figure(sets, caption_extra=caption_extra),
        "contact_locus.png": locus_figure(sets, anatomy, "contact", caption_extra=caption_extra),
        "rotator_cuff_locus.png": locus_figure(sets, anatomy, "rotator_cuff", caption_extra=caption_extra),
        "deltoid_locus.png": locus_figure(sets, anatomy, "deltoid", caption_extra=caption_extra),
        "balance_angles.png": balance_angles_figure(sets, anatomy, caption_extra=caption_extra),
    }
    return {name: _save(fig, out / name, dpi) for name, fig in figs.items()}


def paper_figures(out_dir, pure, combined, anatomy, *, dpi: int = 110, caption_extra: str = "") -> dict:
    """The paper's Figs. 3 to 9 (:data:`PAPER_FIGURES`); returns file name -> path.

    ``pure``: result set(s) of pure abduction (Figs. 3, 4, 5); ``combined``: of abduction with
    external rotation (Figs. 6 to 9).
    """
    pure, combined = _check_sets(pure), _check_sets(combined)
    out = _out_dir(out_dir)
    x = caption_extra
    figs = {
        "fig3_contact_force.png": contact_force_figure(
            pure, title="Fig. 3: glenohumeral contact force during abduction", caption_extra=x),
        "fig4_muscle_forces.png": muscle_forces_figure(
            pure, title="Fig. 4: muscle forces during abduction", caption_extra=x),
        "fig5_contact_locus_abduction.png": locus_figure(
            pure, anatomy, "contact", title="Fig. 5: contact-force locus during abduction", caption_extra=x),
        "fig6_contact_locus_combined.png": locus_figure(
            combined, anatomy, "contact", title="Fig. 6: contact-force locus, abduction with external rotation",
            caption_extra=x),
        "fig7_rotator_cuff_locus.png": locus_figure(
            combined, anatomy, "rotator_cuff",
            title="Fig. 7: rotator-cuff resultant locus, abduction with external rotation", caption_extra=x),
        "fig8_deltoid_locus.png": locus_figure(
            combined, anatomy, "deltoid", title="Fig. 8: deltoid resultant locus, abduction with external rotation",
            caption_extra=x),
        "fig9_balance_angles.png": balance_angles_figure(
            combined, anatomy, title="Fig. 9: anterior-posterior balance angles, abduction with external rotation",
            caption_extra=x),
    }
    return {name: _save(fig, out / name, dpi) for name, fig in figs.items()}
