"""The fixed anatomy of the model: attachments, PCSA, head sphere, glenoid, arm segments.

An anatomy file (YAML, schema ``shoulder_ros.anatomy/1``, SI units) describes one shoulder in
the project's frames (see ``docs/anatomy.md``):

* thorax: ISB thorax frame, X anterior, Y superior, Z lateral (right side);
* scapula: ISB scapula axes, origin at the glenohumeral joint centre;
* humerus: ISB humerus axes (Y along the shaft towards the head), origin at the joint centre;
* glenoid: origin at the joint centre, Z along the glenoid's outward normal (the scapula's
  lateral axis turned by the retroversion and inclination), Y the scapula's superior axis made
  orthogonal to Z, X = Y x Z (anterior).

Rules applied when an anatomy is loaded (documented in ``docs/anatomy.md`` and tested):

* an insertion inside the humeral-head sphere is moved radially onto the sphere surface
  (the tendon then leaves the head tangentially there); an insertion closer to the sphere
  centre than 10 % of the radius is refused, since its direction from the centre, which the
  projection needs, is then not meaningful;
* an origin must lie outside the sphere in every pose, i.e. farther from the joint centre than
  |head centre| + radius (the sphere turns with the humerus about the joint centre);
* anatomy files give coordinates in right-handed frames with X anterior, Y superior and Z to the
  subject's right, so a left shoulder's lateral points have negative Z. The model always
  computes in the ISB mirrored convention, Z lateral on both sides: a file with ``side: left``
  is mirrored (z -> -z) once, at load time. The same angles then mean the same anatomical motion
  on both sides, and every output vector of a left shoulder is in the mirrored frames (Z
  lateral). The model's own ``side`` setting says which shoulder is computed: the default right
  anatomy used for a left shoulder is its mirror image, with identical numbers.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from .validation import AnatomyError, as_choice, as_float, as_rotation, as_vector, read_yaml, require

__all__ = [
    "MUSCLE_NAMES",
    "ROTATOR_CUFF",
    "DELTOID",
    "SIDES",
    "Muscle",
    "Glenoid",
    "ArmSegments",
    "Anatomy",
    "load_anatomy",
    "anatomy_from_dict",
    "glenoid_rotation",
]

#: Muscle order used everywhere (arrays, messages, CSV columns).
MUSCLE_NAMES = ("AD", "MD", "PD", "SS", "IS", "SC")
#: Indices of the rotator-cuff lines (supraspinatus, infraspinatus with teres minor, subscapularis).
ROTATOR_CUFF = (3, 4, 5)
#: Indices of the deltoid lines (anterior, middle, posterior).
DELTOID = (0, 1, 2)
SIDES = ("right", "left")
SEGMENTS = ("upper_arm", "forearm", "hand")
SEXES = ("male", "female")
SCHEMA = "shoulder_ros.anatomy/1"
#: An insertion closer than this fraction of the head radius to the sphere centre is refused.
CENTRE_EXCLUSION = 0.1
_MIRROR = np.diag([1.0, 1.0, -1.0])


@dataclass(frozen=True)
class Muscle:
    """One muscle line: origin on the scapula, insertion on the humerus [m], PCSA [m^2]."""

    name: str
    long_name: str
    origin: np.ndarray  # (3,) scapula frame
    insertion: np.ndarray  # (3,) humerus frame, on or outside the head sphere
    pcsa: float
    insertion_projected: bool = False  # True when the load rule moved it onto the sphere


@dataclass(frozen=True)
class Glenoid:
    radius: float  # m, radius of the fossa sphere centred at the joint centre
    R_scapula_glenoid: np.ndarray  # (3, 3) columns = glenoid axes in the scapula frame
    balance_stability_angles: dict  # rad, keys anterior, posterior, superior, inferior


@dataclass(frozen=True)
class ArmSegments:
    """Mass properties of the straight arm (upper arm, forearm, hand) about the joint centre.

    Built from de Leva (1996) fractions scaled by body mass and arm length; the arm lies along
    -Y of the humerus frame. Inertia about the joint centre in the humerus frame.
    """

    sex: str
    body_mass: float  # kg
    arm_length: float  # m
    mass: float  # kg, whole arm
    com: np.ndarray  # (3,) m, humerus frame
    inertia: np.ndarray  # (3, 3) kg m^2 about the joint centre, humerus frame
    hand_point: np.ndarray  # (3,) m, hand centre of mass (where a held load acts)
    segment_masses: dict
    segment_lengths: dict


@dataclass(frozen=True)
class Anatomy:
    name: str
    side: str  # the side the model computes (coordinates are in that side's ISB frames)
    muscles: tuple  # of Muscle, in MUSCLE_NAMES order
    R_thorax_scapula_rest: np.ndarray
    head_radius: float
    head_centre: np.ndarray  # humerus frame
    glenoid: Glenoid
    max_stress: float  # Pa
    arm: ArmSegments
    geometry_scale: float
    source: str | None = None

    @property
    def pcsa(self) -> np.ndarray:
        return np.array([m.pcsa for m in self.muscles])

    @property
    def max_forces(self) -> np.ndarray:
        """Upper bounds k * PCSA [N]."""
        return self.max_stress * self.pcsa

    @property
    def origins(self) -> np.ndarray:
        return np.stack([m.origin for m in self.muscles])

    @property
    def insertions(self) -> np.ndarray:
        return np.stack([m.insertion for m in self.muscles])


def glenoid_rotation(retroversion, inclination, normal=None):
    """R_scapula_glenoid from retroversion and superior inclination [rad] of the normal.

    The glenoid's outward normal is the scapula's lateral axis (Z) turned posteriorly by the
    retroversion and superiorly by the inclination; Y is the scapula's superior axis made
    orthogonal to it; X = Y x Z points anteriorly. ``normal`` (scapula frame) overrides the
    angles when given.
    """
    if normal is None:
        cr, sr = math.cos(retroversion), math.sin(retroversion)
        ci, si = math.cos(inclination), math.sin(inclination)
        n = np.array([-sr * ci, si, cr * ci])
    else:
        n = np.asarray(normal, float) / np.linalg.norm(normal)
    y = np.array([0.0, 1.0, 0.0]) - n[1] * n
    ny = np.linalg.norm(y)
    if ny < 1e-6:
        raise AnatomyError(f"glenoid normal {n.tolist()!r} is parallel to the scapula's superior axis")
    y /= ny
    x = np.cross(y, n)
    return np.column_stack([x, y, n])


def _arm_segments(arm: dict, src, sex=None, body_mass=None, arm_length=None) -> ArmSegments:
    f = "arm"
    sex = as_choice(sex if sex is not None else require(arm, "sex", f + ".sex", src, AnatomyError),
                    "arm.sex", SEXES, source=src, error=AnatomyError)
    body_mass = as_float(body_mass if body_mass is not None else require(arm, "body_mass_kg", f + ".body_mass_kg", src, AnatomyError),
                         "arm.body_mass_kg", source=src, minimum=1.0, maximum=500.0, error=AnatomyError)
    segs = require(arm, "segments", f + ".segments", src, AnatomyError)
    fractions = {}
    for s in SEGMENTS:
        seg = require(segs, s, f"arm.segments.{s}", src, AnatomyError)
        tab = require(seg, sex, f"arm.segments.{s}.{sex}", src, AnatomyError)
        gy = require(seg, "gyration_fractions", f"arm.segments.{s}.gyration_fractions", src, AnatomyError)
        fractions[s] = dict(
            mass=as_float(require(tab, "mass_fraction", f"arm.segments.{s}.{sex}.mass_fraction", src, AnatomyError),
                          f"arm.segments.{s}.{sex}.mass_fraction", source=src, minimum=0.0, maximum=0.2, strict_min=True, error=AnatomyError),
            com=as_float(require(tab, "com_fraction", f"arm.segments.{s}.{sex}.com_fraction", src, AnatomyError),
                         f"arm.segments.{s}.{sex}.com_fraction", source=src, minimum=0.0, maximum=1.0, error=AnatomyError),
            length=as_float(require(tab, "length_m", f"arm.segments.{s}.{sex}.length_m", src, AnatomyError),
                            f"arm.segments.{s}.{sex}.length_m", source=src, minimum=0.0, maximum=1.0, strict_min=True, error=AnatomyError),
            gyration=np.array([as_float(require(gy, k, f"arm.segments.{s}.gyration_fractions.{k}", src, AnatomyError),
                                        f"arm.segments.{s}.gyration_fractions.{k}", source=src, minimum=0.0, maximum=1.0,
                                        strict_min=True, error=AnatomyError)
                               for k in ("sagittal", "longitudinal", "frontal")]),
        )
    mean_length = sum(fr["length"] for fr in fractions.values())
    if arm_length is None:
        arm_length = arm.get("arm_length_m", None) if sex == arm.get("sex") else None
        if arm_length is None:
            arm_length = mean_length
    arm_length = as_float(arm_length, "arm.arm_length_m", source=src, minimum=0.2, maximum=1.5, error=AnatomyError)
    scale = arm_length / mean_length
    y = np.array([0.0, -1.0, 0.0])  # the straight arm hangs along -Y of the humerus frame
    start = 0.0
    total_m, first, inertia = 0.0, np.zeros(3), np.zeros((3, 3))
    masses, lengths, hand_point = {}, {}, None
    for s in SEGMENTS:
        fr = fractions[s]
        L = fr["length"] * scale
        m = fr["mass"] * body_mass
        c = (start + fr["com"] * L) * y
        # Radii of gyration: sagittal -> about the anteroposterior axis (X), longitudinal -> Y,
        # frontal -> about the mediolateral axis (Z).
        I_c = np.diag(m * (fr["gyration"] * L) ** 2)
        inertia += I_c + m * (np.dot(c, c) * np.eye(3) - np.outer(c, c))
        total_m += m
        first += m * c
        masses[s], lengths[s] = m, L
        if s == "hand":
            hand_point = c
        start += L
    return ArmSegments(sex=sex, body_mass=body_mass, arm_length=arm_length, mass=total_m,
                       com=first / total_m, inertia=inertia, hand_point=hand_point,
                       segment_masses=masses, segment_lengths=lengths)


def anatomy_from_dict(data: dict, *, source: str | None = None, side: str | None = None,
                      max_stress: float | None = None, geometry_scale: float | None = None,
                      head_radius: float | None = None, sex: str | None = None,
                      body_mass: float | None = None, arm_length: float | None = None) -> Anatomy:
    """Validate an anatomy mapping (the parsed YAML) and build an :class:`Anatomy`.

    Keyword arguments override the file's values (``side`` is the side to compute; the
    file's own ``side`` says which side its coordinates describe).
    """
    src = source
    E = AnatomyError
    if not isinstance(data, dict):
        raise E(f"anatomy (in {src}) must be a mapping, got {type(data).__name__}")
    schema = data.get("schema", SCHEMA)
    if schema != SCHEMA:
        raise E(f"schema (in {src}) must be {SCHEMA!r}, got {schema!r}")
    name = str(data.get("name", "unnamed anatomy"))
    file_side = as_choice(require(data, "side", "side", src, E), "side", SIDES, source=src, error=E)
    side = file_side if side is None else as_choice(side, "side", SIDES, source="settings", error=E)
    scale = as_float(geometry_scale if geometry_scale is not None else data.get("geometry_scale", 1.0),
                     "geometry_scale", source=src, minimum=0.3, maximum=3.0, error=E)
    M = _MIRROR if file_side == "left" else np.eye(3)

    scap = require(data, "scapula", "scapula", src, E)
    R_rest = as_rotation(require(scap, "R_thorax_scapula_rest", "scapula.R_thorax_scapula_rest", src, E),
                         "scapula.R_thorax_scapula_rest", source=src, error=E)
    R_rest = M @ R_rest @ M

    head = require(data, "humeral_head", "humeral_head", src, E)
    r = as_float(head_radius if head_radius is not None else require(head, "radius_m", "humeral_head.radius_m", src, E),
                 "humeral_head.radius_m", source=src, minimum=0.005, maximum=0.06, error=E)
    if head_radius is None:
        r *= scale
    c = M @ as_vector(require(head, "centre_m", "humeral_head.centre_m", src, E), "humeral_head.centre_m",
                      source=src, error=E) * scale
    if np.linalg.norm(c) >= r:
        raise E(f"humeral_head.centre_m (in {src}) must lie within the head sphere around the joint centre "
                f"(|centre| < radius), got |centre| = {np.linalg.norm(c):.4g} m, radius {r:.4g} m")

    gl = require(data, "glenoid", "glenoid", src, E)
    g_r = as_float(require(gl, "radius_m", "glenoid.radius_m", src, E), "glenoid.radius_m", source=src,
                   minimum=0.005, maximum=0.08, error=E) * scale
    if "normal" in gl:
        normal = as_vector(gl["normal"], "glenoid.normal", source=src, nonzero=True, error=E)
        R_sg = glenoid_rotation(0.0, 0.0, M @ normal)
    else:
        rv = as_float(require(gl, "retroversion_deg", "glenoid.retroversion_deg", src, E), "glenoid.retroversion_deg",
                      source=src, minimum=-45.0, maximum=45.0, error=E)
        inc = as_float(require(gl, "inclination_deg", "glenoid.inclination_deg", src, E), "glenoid.inclination_deg",
                       source=src, minimum=-45.0, maximum=45.0, error=E)
        R_sg = glenoid_rotation(math.radians(rv), math.radians(inc))
    # Retroversion and inclination are anatomical angles: the same numbers on both sides.
    bsa_raw = require(gl, "balance_stability_angles_deg", "glenoid.balance_stability_angles_deg", src, E)
    bsa = {}
    for k in ("anterior", "posterior", "superior", "inferior"):
        bsa[k] = math.radians(as_float(require(bsa_raw, k, f"glenoid.balance_stability_angles_deg.{k}", src, E),
                                       f"glenoid.balance_stability_angles_deg.{k}", source=src, minimum=0.0,
                                       maximum=90.0, strict_min=True, strict_max=True, error=E))
    glenoid = Glenoid(radius=g_r, R_scapula_glenoid=R_sg, balance_stability_angles=bsa)

    k = as_float(max_stress if max_stress is not None else require(data, "max_stress_pa", "max_stress_pa", src, E),
                 "max_stress_pa", source=src if max_stress is None else "settings", minimum=1e4, maximum=1e7, error=E)

    mus = require(data, "muscles", "muscles", src, E)
    if not isinstance(mus, dict):
        raise E(f"muscles (in {src}) must be a mapping of {', '.join(MUSCLE_NAMES)}, got {type(mus).__name__}")
    unknown = sorted(set(mus) - set(MUSCLE_NAMES))
    if unknown:
        raise E(f"muscles (in {src}) has unknown muscle(s) {unknown!r}; expected {', '.join(MUSCLE_NAMES)}")
    muscles = []
    reach = np.linalg.norm(c) + r
    for mn in MUSCLE_NAMES:
        f = f"muscles.{mn}"
        m = require(mus, mn, f, src, E)
        o = M @ as_vector(require(m, "origin_m", f + ".origin_m", src, E), f + ".origin_m", source=src, error=E) * scale
        i = M @ as_vector(require(m, "insertion_m", f + ".insertion_m", src, E), f + ".insertion_m", source=src, error=E) * scale
        pcsa = as_float(require(m, "pcsa_m2", f + ".pcsa_m2", src, E), f + ".pcsa_m2", source=src, minimum=0.0,
                        maximum=0.05, strict_min=True, error=E)
        if not np.linalg.norm(o) > reach:
            raise E(f"{f}.origin_m (in {src}) lies within reach of the humeral-head sphere: "
                    f"{np.linalg.norm(o) * 1e3:.2f} mm from the joint centre, the sphere reaches "
                    f"{reach * 1e3:.2f} mm; got {(o / scale).tolist()!r}")
        d = np.linalg.norm(i - c)
        if d < CENTRE_EXCLUSION * r:
            raise E(f"{f}.insertion_m (in {src}) lies at the humeral-head sphere centre "
                    f"({d * 1e3:.2f} mm from it, less than {CENTRE_EXCLUSION:g} of the radius); got {(i / scale).tolist()!r}")
        projected = d < r
        if projected:
            i = c + (i - c) * (r / d)
        muscles.append(Muscle(name=mn, long_name=str(m.get("name", mn)), origin=o, insertion=i, pcsa=pcsa,
                              insertion_projected=bool(projected)))

    arm = _arm_segments(require(data, "arm", "arm", src, E), src, sex=sex, body_mass=body_mass, arm_length=arm_length)
    return Anatomy(name=name, side=side, muscles=tuple(muscles), R_thorax_scapula_rest=R_rest, head_radius=r,
                   head_centre=c, glenoid=glenoid, max_stress=k, arm=arm, geometry_scale=scale, source=src)


def load_anatomy(path, **overrides) -> Anatomy:
    """Load and validate an anatomy YAML file (see :func:`anatomy_from_dict` for overrides)."""
    data = read_yaml(path, "anatomy file", AnatomyError)
    return anatomy_from_dict(data, source=str(path), **overrides)


def replace(anatomy: Anatomy, **changes) -> Anatomy:
    """A copy of ``anatomy`` with fields changed (no re-validation: for tests and studies)."""
    return dataclasses.replace(anatomy, **changes)
