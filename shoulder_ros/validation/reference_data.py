"""Published values the model's results are compared with (for plausibility, never for tuning).

Each entry carries its source. Contact forces are in percent of body weight (%BW).
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["ReferenceValue", "CONTACT_FORCE_REFERENCES", "GLENOID_DIMENSIONS_MM", "CITATIONS"]

CITATIONS = {
    "bergmann2011": "Bergmann et al. 2011, J Biomech 44:1543 (in vivo glenohumeral loads, "
                    "instrumented prostheses, forward flexion and abduction)",
    "nikooyan2010": "Nikooyan et al. 2010, J Biomech 43:3007 (Delft shoulder and elbow model "
                    "against in vivo contact forces)",
    "iannotti1992": "Iannotti et al. 1992, J Bone Joint Surg Am 74-A:491",
    "lippitt1993": "Lippitt and Matsen 1993, Clin Orthop 291:20; Lippitt et al. 1993, "
                   "J Shoulder Elbow Surg 2:27",
    "seth2019": "Seth, Dong, Matias, Delp 2019, Front Neurorobot 13:90 (thoracoscapular "
                "shoulder model)",
}


@dataclass(frozen=True)
class ReferenceValue:
    """A published contact-force value or bound."""

    key: str
    what: str  # what was measured or predicted
    kind: str  # "in vivo" or "model"
    pct_bw: float  # %BW (an upper bound where ``upper_bound``)
    elevation_deg: float | None  # the elevation it refers to, None for a whole task
    upper_bound: bool
    source: str  # key of CITATIONS
    note: str = ""


CONTACT_FORCE_REFERENCES = (
    ReferenceValue(
        key="model_90deg", kind="model", pct_bw=90.0, elevation_deg=90.0, upper_bound=True,
        what="model studies: up to about 90 %BW at 90 deg of abduction of the unloaded arm",
        source="bergmann2011",
        note="below 90 deg of elevation the measured forces agree with many model predictions"),
    ReferenceValue(
        key="in_vivo_max", kind="in vivo", pct_bw=238.0, elevation_deg=None, upper_bound=True,
        what="in vivo, instrumented prostheses (6 patients): resultant up to 238 %BW in the "
             "heaviest straight-arm flexion and abduction tasks",
        source="bergmann2011",
        note="above 90 deg the measured forces keep rising while models predict a fall; slower "
             "motion gives higher peaks"),
    ReferenceValue(
        key="delft_underestimate", kind="model", pct_bw=31.0, elevation_deg=None, upper_bound=True,
        what="the Delft model followed the measured forces up to about 90 deg of elevation but "
             "underestimated the peaks by up to 31 %",
        source="nikooyan2010"),
)

#: Glenoid dimensions [mm] (mean, SD), Iannotti et al. 1992.
GLENOID_DIMENSIONS_MM = {"height": (39.0, 3.5), "lower_half_width": (29.0, 3.2)}
