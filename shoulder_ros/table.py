"""The per-sample output table (CSV) shared by ``simulate``, ``demo`` and ``bag process``.

One row per sample with every output of the core, in readable units: angles in degrees,
forces in N and %BW, loci in mm, lengths in mm, stresses in kPa; each column name carries its
unit. The first column is the time [s] (or the stamp, for streams). No ROS import.
"""

from __future__ import annotations

import csv
import math

import numpy as np

from .model.anatomy import MUSCLE_NAMES
from .model.loadsharing import SolveStatus
from .model.stability import StabilityState

__all__ = ["columns", "write_csv"]

_ANGLES = ("plane_of_elevation", "elevation", "axial_rotation")


def columns(t, res) -> dict:
    """Ordered column name -> 1-D array for a batch :class:`~shoulder_ros.model.core.Result`."""
    deg = np.degrees
    c = {"time_s": np.asarray(t, dtype=float)}
    for i, a in enumerate(_ANGLES):
        c[f"ht_{a}_deg"] = deg(res.humerothoracic[:, i])
    for i, a in enumerate(_ANGLES):
        c[f"gh_{a}_deg"] = deg(res.glenohumeral[:, i])
    c["hand_load_kg"] = res.hand_load_kg
    for j, m in enumerate(MUSCLE_NAMES):
        c[f"force_{m}_N"] = res.muscle_forces[:, j]
    for j, m in enumerate(MUSCLE_NAMES):
        c[f"stress_{m}_kPa"] = res.muscle_stresses[:, j] / 1e3
    for j, m in enumerate(MUSCLE_NAMES):
        c[f"length_{m}_mm"] = res.muscle_lengths[:, j] * 1e3
    for j, m in enumerate(MUSCLE_NAMES):
        c[f"wrapped_{m}"] = res.muscle_wrapped[:, j].astype(int)
    for j, m in enumerate(MUSCLE_NAMES):
        c[f"activation_{m}"] = res.activations[:, j]
    for j, m in enumerate(MUSCLE_NAMES):
        c[f"ap_angle_{m}_deg"] = deg(res.muscle_anterior_angles[:, j])
    for j, m in enumerate(MUSCLE_NAMES):
        c[f"si_angle_{m}_deg"] = deg(res.muscle_superior_angles[:, j])
    for i, ax in enumerate("xyz"):
        c[f"contact_{ax}_N"] = res.contact_force[:, i]
    c["contact_N"] = res.contact_force_magnitude
    c["contact_pct_bw"] = 100.0 * res.contact_force_bw
    for name, valid, xy in (("contact", res.contact_locus_valid, res.contact_locus),
                            ("cuff", res.rotator_cuff_locus_valid, res.rotator_cuff_locus),
                            ("deltoid", res.deltoid_locus_valid, res.deltoid_locus)):
        c[f"{name}_locus_valid"] = valid.astype(int)
        c[f"{name}_locus_anterior_mm"] = xy[:, 0] * 1e3
        c[f"{name}_locus_superior_mm"] = xy[:, 1] * 1e3
    for i, ax in enumerate("xyz"):
        c[f"cuff_force_{ax}_N"] = res.rotator_cuff_force[:, i]
    for i, ax in enumerate("xyz"):
        c[f"deltoid_force_{ax}_N"] = res.deltoid_force[:, i]
    for name, v in (("cuff_moment", res.rotator_cuff_moment), ("deltoid_moment", res.deltoid_moment)):
        for i, ax in enumerate("xyz"):
            c[f"{name}_{ax}_Nm"] = v[:, i]
    for name, v, unit in (("omega", res.omega, "rad_s"), ("alpha", res.alpha, "rad_s2"),
                          ("required_moment", res.required_moment, "Nm")):
        for i, ax in enumerate("xyz"):
            c[f"{name}_{ax}_{unit}"] = v[:, i]
    c["anterior_angle_deg"] = deg(res.anterior_angle)
    c["superior_angle_deg"] = deg(res.superior_angle)
    c["anterior_margin_deg"] = deg(res.anterior_margin)
    c["inside_region"] = res.inside_region.astype(int)
    c["stability_demand_MPa2"] = res.stability_demand / 1e12
    c["stability_demand_cuff_MPa2"] = res.stability_demand_cuff / 1e12
    c["stability_demand_deltoid_MPa2"] = res.stability_demand_deltoid / 1e12
    c["stability_feasible"] = res.stability_feasible.astype(int)
    c["valid"] = res.valid.astype(int)
    c["state"] = np.array([StabilityState(int(s)).name.lower() for s in res.state])
    c["anterior_instability"] = (res.state == StabilityState.UNSTABLE).astype(int) * res.valid.astype(int)
    c["solver_status"] = np.array([SolveStatus(int(s)).name.lower() for s in res.status])
    c["moment_residual_Nm"] = res.moment_residual
    c["saturated"] = res.saturated.astype(int)
    c["qp_solves"] = res.qp_solves
    c["compute_time_us"] = res.compute_time * 1e6
    return c


def _fmt(v):
    if isinstance(v, (str, np.str_)):
        return str(v)
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    f = float(v)
    if not math.isfinite(f):
        raise ValueError(f"non-finite value {f!r} in an output table")
    return f"{f:.9g}"


def write_csv(path, t, res, extra: dict | None = None) -> int:
    """Write the table of a batch result (plus ``extra`` columns) to ``path``; returns the rows."""
    cols = columns(t, res)
    if extra:
        cols.update(extra)
    names = list(cols)
    n = len(cols["time_s"])
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(names)
        arrays = [cols[k] for k in names]
        for i in range(n):
            w.writerow([_fmt(a[i]) for a in arrays])
    return n
