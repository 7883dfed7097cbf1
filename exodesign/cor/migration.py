"""COR migration with arm elevation: the literature's nominal, its spread, and a fitted rate.

The glenohumeral centre rides on the shoulder girdle: it rises, moves medially and — depending
on the plane of elevation — backwards or forwards as the arm elevates, on a curve that
steepens (issue 20 summarises the published thoracoscapular kinematics: 0.5–0.8 mm/deg
superior between 40° and 140°, 0.2–0.4 medial, an anterior–posterior part that differs between
the frontal and the sagittal plane). The elevation ``e_i`` of sample ``i`` is the angle, rad,
between the arm and the downward vertical ``−Y`` of the KCF, measured from where the centre is
at that sample (the humerus's elevation is from the moving glenohumeral centre: measured from
the time-averaged centre instead, it is off by the migration over the arm's length, up to 6° on
a 180 mm arm, and the nominal path built on it left a 5–15 mm bias on a shoulder that moves
exactly as the nominal); no clamp.

**A human shoulder (the default, ``migration="nominal"``).** With one contact point a migration
that varies with the arm's direction is partly a centre shift: a rate fitted to the sphere's
curvature takes up whatever the linear model leaves out and moved the COR by 20–50 mm on the
mock-up's realistic shoulder. So the fit does not estimate it. It takes the literature's middle
migration out of the points (:func:`nominal_path`: :data:`NOMINAL_MM_PER_DEG` superior and
medial, steepening by :data:`NOMINAL_STEEPENING`, a posterior part that turns with the plane),
about its trial mean so that the centre is still the **time-averaged COR**, and takes the
person's departure from it into the covariance as "consider" terms
(:func:`migration_considered`): the rate per axis with the person-to-person spread
(:data:`RATE_PRIOR_MM_PER_DEG`) and the form terms the linear picture leaves out
(:data:`FORM_PRIOR_NOMINAL`). No estimator recovers the time-averaged centre beyond what is
known about the migration's form; these priors are that knowledge, from the literature's
ranges, not fitted to any trial. The mock-up's
:class:`~exodesign.simulate.rhythm.ShoulderRhythm` is written apart from this module on purpose
(its own shapes: exponential steepening, ``cos²`` plane weights).

**A migration known to be linear (``migration="fit"``).** The linear model

    c_i = c0 + m (e_i − ē),

with ``ē`` the trial's mean elevation and ``m`` (3,) the rate, m/rad (reported in mm per
degree), is estimated jointly with the sphere where the motion makes it observable and
significant (:func:`exodesign.cor.selfcal.decide`). Because ``Σ (e_i − ē) = 0``, ``c0`` is
the time-averaged COR. Moving the centre by ``m (e_i − ē)`` is the same as moving the point by
the opposite amount, so each component ``m_k`` enters the sphere problem like any other
calibration parameter, with the exactly linear point derivative ``∂p_i/∂m_k = −(e_i − ē) ê_k``;
the regressor is re-derived from the new centre between rounds
(:func:`exodesign.cor.sensor_ml.fit_ml`). A motion at constant elevation or over a tiny range
switches it off; a rate the motion cannot determine is considered with
:data:`RATE_RMS_MM_PER_DEG`. The model is taken at its word: no form term is considered (the
human priors, sized for a real shoulder's curve, made its ellipsoid three to six times too wide
on a linear shoulder). On a human shoulder's curve it is the wrong model, and its COR is
20–50 mm off (``docs/cor.md``, "A shoulder that moves").
"""

from __future__ import annotations

import math

import numpy as np

from exodesign.typing import FloatArray

DOWN = np.array([0.0, -1.0, 0.0])
"""The downward vertical in the KCF (whose axes are the torso's: Y superior)."""
MAX_SD_MM_PER_DEG = 0.1
"""Largest SD (mm/deg) at which a migration component still counts as observable."""
MIGRATION_MAX_SD = MAX_SD_MM_PER_DEG * 1e-3 * 180.0 / math.pi
"""The same, SI (m/rad)."""
MIGRATION_Z_FACTOR = 5.0 / 3.0
"""Factor on the significance threshold for each migration component (5 SD at ``z_min`` = 3).

A real migration is determined to tens or hundreds of SDs (0.28 mm/deg superior with an SD
of a few thousandths); a false one on a small cap can move the COR by millimetres."""
MIGRATION_MIN_SEPARATION = 0.01
"""Least share of a migration component's information that must be its own (not shared with
the COR, radius or other parameters): below it (the lateral and forward components on a small
cap) the component is confounded with the centre and switched off."""
MIN_ELEVATION_RANGE_DEG = 10.0
"""Least range of arm elevation (deg, 5th to 95th percentile) for a migration to be tried."""
AXIS_NAMES = ("x", "y", "z")
_MOVING_CENTRE_ROUNDS = 30  # the nominal path's fixed point (nominal_path): at most, and
_MOVING_CENTRE_TOL = 1e-9   # the centre's move, m, it stops at
NOMINAL_MM_PER_DEG = (0.0, 0.55, 0.2)
"""The literature's middle migration rate (mm/deg) the fit of a human shoulder starts from:
anterior–posterior 0 (±0.3, the sign differs between the planes), superior 0.55 (0.3–0.8),
medial 0.2 (0–0.4): the middle of the ranges issue 20 summarises from published
thoracoscapular kinematics. The fit estimates the trial's departure from it where the motion
determines one (:func:`nominal_shift`)."""
NOMINAL_STEEPENING = 0.6
"""The slopes' relative growth per 100° of elevation in the nominal migration: 0.7× the
90° slope at 40° and 1.3× at 140° (the literature's curve steepens at high elevation;
issue 20), with a spread of 0.3–0.9 across people (:data:`FORM_PRIOR_NOMINAL`)."""
NOMINAL_POSTERIOR_MM_PER_DEG = 0.15
"""The nominal posterior slope (mm/deg) in the frontal plane, and anterior by as much in the
sagittal one: the middle of 0–0.3 posterior in abduction and 0–0.3 anterior in flexion
(the clavicle retracts more in abduction than in flexion: Ludewig et al. 2009)."""
RATE_PRIOR_MM_PER_DEG = (0.3 / math.sqrt(24.0), 0.14, 0.12)
"""Prior SD (mm/deg) of the migration rate about :data:`NOMINAL_MM_PER_DEG` along the KCF's x
(anterior–posterior), y (superior) and z (medial–lateral) axes where a trial cannot determine
it: the person-to-person spread of the literature's ranges. Superior and medial: the SDs of the
uniform ranges 0.3–0.8 and 0–0.4 mm/deg (width / √12). Anterior–posterior: the spread of the
*mean* of the frontal and sagittal slopes (uniform 0–0.3 posterior and 0–0.3 anterior: SD
√2 · 0.3/√12 / 2 = 0.061 mm/deg); the difference between the planes is the nominal's own plane
form with :data:`PLANE_AMPLITUDE_PRIOR_MM_PER_DEG` (the same 0.061). (Taken as one uniform ±0.3,
0.17 mm/deg, the same spread was counted twice, and the independent moving shoulder's ellipsoid
was too wide: ``docs/cor.md``.)"""
FORM_PRIOR_NOMINAL = {"quadratic": (0.1, 0.12, 0.07)}
"""The form terms' prior SDs about the nominal, as shares of :data:`NOMINAL_RATE_MM_PER_DEG`
per 100° of elevation: what the person-to-person spread leaves once the nominal's steepening
is taken out. ``quadratic``: half the spread of each axis's slope growth per 100° (the
steepening 0.3–0.9 times the axis's nominal slope, and the slope's own spread times the
nominal steepening: 0.1, 0.12, 0.07 of 0.55 for x, y, z). The plane dependence is the
nominal's own form on x, whose amplitude is uncertain
(:data:`PLANE_AMPLITUDE_PRIOR_MM_PER_DEG`); the literature gives the superior and medial parts
none, and none is considered (terms of a fifth of the rate per 90° of plane on y and z, a
share no source gives, made the independent moving shoulder's ellipsoid too wide: covered in
99–100 % at scale 0.88 on the tuning draws; ``docs/cor.md``)."""
PLANE_AMPLITUDE_PRIOR_MM_PER_DEG = 0.06
"""Prior SD (mm/deg) of the amplitude of the nominal's plane-dependent posterior slope
(:data:`NOMINAL_POSTERIOR_MM_PER_DEG` ``· cos 2p``): half the person-to-person spread of the
difference between the frontal and the sagittal posterior slopes (uniform 0–0.3 and −0.3–0
mm/deg: the difference's SD is √2 · 0.3/√12 = 0.12 mm/deg). It multiplies the nominal's own
form, ``cos 2p · S(e)`` (:func:`form_regressor`, ``amplitude``): a polynomial in the elevation
and the plane in its place (an azimuth term, its product with the elevation and its square)
left out the parts of the same departure that no low-order term holds, and the block
jackknife had to cover them (``docs/cor.md``, "A shoulder that moves")."""
RATE_RMS_MM_PER_DEG = (0.3 / math.sqrt(3.0),
                       *(math.hypot(m, sd) for m, sd in zip(NOMINAL_MM_PER_DEG[1:],
                                                            RATE_PRIOR_MM_PER_DEG[1:],
                                                            strict=True)))
"""Prior SD (RMS about zero, mm/deg) of a rate a fit with ``migration="fit"`` could not
determine: the nominal and the spread together (0.17, 0.57, 0.23). A linear rate has no plane
form, so along x it is the slope in whatever plane the trial used: anywhere in the literature's
±0.3 mm/deg (SD 0.17)."""
NOMINAL_RATE_MM_PER_DEG = NOMINAL_MM_PER_DEG[1]
"""The middle of the superior range (0.3–0.8 mm/deg) the form priors are shares of."""


def elevation(points: FloatArray, centre: FloatArray | None = None) -> FloatArray:
    """Arm elevation (n,) rad: angle between ``points − centre`` and the downward vertical.

    Args:
        points: contact points (n, 3), m, in the KCF.
        centre: where the arm turns, (3,) or per sample (n, 3), m (default: the KCF origin,
            i.e. the exo link's direction).
    """
    d = np.asarray(points, dtype=float)
    if centre is not None:
        d = d - np.asarray(centre, dtype=float)
    norm = np.linalg.norm(d, axis=1)
    cos = (d @ DOWN) / np.where(norm > 0, norm, 1.0)
    return np.arccos(np.clip(cos, -1.0, 1.0))


def migration_regressor(points: FloatArray, centre: FloatArray | None = None) -> FloatArray:
    """``e_i − ē`` (n,) rad: the centred elevation the migration rate multiplies.

    Args:
        points: contact points (n, 3), m.
        centre: where the arm turns, (3,) or (n, 3), m (see :func:`elevation`).
    """
    e = elevation(points, centre)
    return e - e.mean() if e.size else e


def form_regressor(points: FloatArray, centre: FloatArray | None, form: str,
                   side: str = "right") -> FloatArray:
    """The centred regressor (n,) of a migration form term (:data:`FORM_PRIOR_NOMINAL`'s).

    ``quadratic``: ``g² − mean(g²)`` with ``g = e − ē`` (rad²); ``amplitude``:
    ``cos 2p · S(e) − mean`` (rad), the nominal's plane-dependent form (:func:`nominal_path`;
    ``p`` the :func:`plane_of_elevation` of that ``side``, ``S`` :func:`nominal_shape`).
    """
    g = migration_regressor(points, centre)
    if form == "quadratic":
        h = g * g
    elif form == "amplitude":
        c = np.zeros(3) if centre is None else np.asarray(centre, dtype=float)
        h = np.cos(2.0 * plane_of_elevation(points, c, side)) * nominal_shape(
            elevation(points, c))
    else:
        raise ValueError(f"unknown migration form {form!r}")
    return h - h.mean() if h.size else h


def trial_mean_elevation(fit: object) -> float | None:
    """A trial fit's mean arm elevation ``ē``, rad, from its points and centre.

    The elevation its time-averaged COR belongs to (what ``adjust --working-range-deg`` moves
    the target from); ``None`` for a fit that is not a trial's or whose centre is not wholly
    determined.
    """
    points = getattr(fit, "points", None)
    centre = np.asarray(getattr(fit, "centre", np.full(3, np.nan)), dtype=float)
    if not getattr(fit, "is_trial", False) or points is None or not np.all(np.isfinite(centre)):
        return None
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[0] == 0:
        return None
    return float(np.mean(elevation(pts, centre)))


def nominal_rate(side: str) -> FloatArray:
    """:data:`NOMINAL_MM_PER_DEG` as a rate (3,) m/rad in the KCF of that arm.

    The KCF's axes are the torso's (X anterior, Y superior, Z to the right), so medial is −Z
    for the right arm and +Z for the left one (docs/frames.md).
    """
    x, y, medial = NOMINAL_MM_PER_DEG
    z = -medial if side == "right" else medial
    return np.array([x, y, z]) * 1e-3 * 180.0 / math.pi


def plane_of_elevation(points: FloatArray, centre: FloatArray, side: str) -> FloatArray:
    """The plane of elevation (n,) rad: 0 frontal (abduction), π/2 sagittal (flexion).

    The angle of the arm's horizontal part from lateral towards anterior, in the KCF's axes
    (the torso's: X anterior, Z to the right; docs/frames.md).
    """
    d = np.asarray(points, dtype=float) - np.asarray(centre, dtype=float)
    lateral = d[:, 2] if side == "right" else -d[:, 2]
    return np.arctan2(d[:, 0], lateral)


def nominal_path(points: FloatArray, centre: FloatArray, side: str) -> FloatArray:
    """The nominal migration's centre displacement (n, 3) m from the arm at rest.

    ``m₀ S(e)`` with ``S(e) = e + β ((e − 90°)² − 90²) / (2 · 100°)`` (the slopes grow
    linearly with the elevation ``e``, β :data:`NOMINAL_STEEPENING`) for the superior and the
    medial rates of :func:`nominal_rate`, and a posterior one that turns from
    :data:`NOMINAL_POSTERIOR_MM_PER_DEG` in the frontal plane to its opposite in the sagittal
    one (``cos 2p``, ``p`` :func:`plane_of_elevation`). Elevation and plane are measured from
    the centre where it is at each sample: ``centre`` (3,) m, the time-averaged one, plus the
    path about its mean (a fixed point, iterated until the centre moves by under 1 nm: the
    path moves the elevation by at most the migration over the arm's length, a contraction of
    0.2–0.3).
    """
    pts = np.asarray(points, dtype=float)
    c = np.asarray(centre, dtype=float)
    where = c
    for _ in range(_MOVING_CENTRE_ROUNDS):
        s = nominal_shape(elevation(pts, where))
        posterior = NOMINAL_POSTERIOR_MM_PER_DEG * 1e-3 * 180.0 / math.pi * np.cos(
            2.0 * plane_of_elevation(pts, where, side))
        path = np.outer(s, nominal_rate(side)) + np.outer(-posterior * s, [1.0, 0.0, 0.0])
        moved = c + path - path.mean(axis=0)
        if float(np.max(np.abs(moved - where))) < _MOVING_CENTRE_TOL:
            break
        where = moved
    return path


def nominal_shift(points: FloatArray, centre: FloatArray, side: str) -> FloatArray:
    """The point shift (n, 3) m that takes the nominal migration out of a trial's points.

    :func:`nominal_path` about its mean over the trial, so that the time-averaged centre is
    unchanged; each point moves by the opposite of its centre's displacement.
    """
    path = nominal_path(points, centre, side)
    return -(path - path.mean(axis=0))


def migration_point_derivative(g: FloatArray, axis: int) -> FloatArray:
    """``∂p/∂m_axis`` as (3, n) rows: ``−g_i`` on that axis, zero on the others."""
    out = np.zeros((3, g.size))
    out[axis] = -g
    return out


def migration_unsupported(g: FloatArray, centre_observable: bool) -> str:
    """Why a migration cannot be estimated from a trial (``""`` when it can be tried).

    Args:
        g: the migration regressor (n,) rad (:func:`migration_regressor`).
        centre_observable: whether the plain fit determines the whole COR (the elevation
            is measured from it; along an undetermined direction it would be a guess).
    """
    if not centre_observable:
        return "COR not fully observable: the arm elevation is not determined"
    if g.size < 2:
        return "too few samples"
    lo, hi = np.percentile(g, [5.0, 95.0])
    span = math.degrees(float(hi - lo))
    if span < MIN_ELEVATION_RANGE_DEG:
        return (f"arm elevation varies by only {span:.1f} deg (needs "
                f"{MIN_ELEVATION_RANGE_DEG:g} deg)")
    return ""


HELD_AT_NOMINAL = "a human shoulder's rate is held at the literature's nominal"
"""Why a human shoulder's migration rates are not fitted (:func:`migration_considered`)."""


def nominal_shape(e: FloatArray | float) -> FloatArray:
    """The nominal migration's rise from rest ``S(e)`` (rad) at elevation ``e`` (rad).

    ``S(e) = e + β ((e − 90°)² − 90²) / (2 · 100°)``: slopes that grow linearly with the
    elevation (β :data:`NOMINAL_STEEPENING`); ``S(90°)`` is 0.73 of 90°.
    """
    e = np.asarray(e, dtype=float)
    right = math.radians(90.0)
    return e + NOMINAL_STEEPENING * ((e - right) ** 2 - right**2) / (2.0 * math.radians(100.0))


def migration_considered(kept_rate: FloatArray, dropped: dict[str, str],
                         centre_observable: bool, about_nominal: bool = True
                         ) -> list[tuple[str, float]]:
    """The migration terms a fit of a human shoulder takes into its covariance, with SDs (SI).

    - For each axis whose rate the fit did not keep because the motion could not determine it
      (dropped as confounded with the centre, too uncertain, or for too little elevation; not
      as insignificant, which is a measurement that it is small): the rate
      ``migration_<axis>`` with :data:`RATE_PRIOR_MM_PER_DEG` about the nominal (with
      :data:`RATE_RMS_MM_PER_DEG` about zero for a fitted rate). A medial migration linear in
      the elevation, for one, is to first order a vertical shift of the centre on a motion
      about the horizontal (one contact point cannot tell them apart).
    - About the nominal (``about_nominal``, a human shoulder's default), the form terms the
      linear picture leaves out: ``migration2_<axis>`` with :data:`FORM_PRIOR_NOMINAL`; on x
      the amplitude of the nominal's plane-dependent form, ``migration_amplitude_x`` with
      :data:`PLANE_AMPLITUDE_PRIOR_MM_PER_DEG`. A fitted linear migration (``about_nominal``
      false: ``migration="fit"``) considers no form: the model states the migration is linear.

    ``kept_rate`` (3,) m/rad is the fitted rate (zero on the axes not kept). Returns
    ``(name, sd)`` pairs (names of :data:`~exodesign.cor.selfcal.CATALOGUE`).
    """
    if not centre_observable:
        return []
    out: list[tuple[str, float]] = []
    prior = RATE_PRIOR_MM_PER_DEG if about_nominal else RATE_RMS_MM_PER_DEG
    for axis, (name, sd) in enumerate(zip(AXIS_NAMES, prior, strict=True)):
        why = dropped.get(f"migration_{name}", "")
        if kept_rate[axis] == 0 and why and not why.startswith("not significant"):
            out.append((f"migration_{name}", sd * 1e-3 * 180.0 / math.pi))
    if not about_nominal:
        return out
    out.append(("migration_amplitude_x",
                PLANE_AMPLITUDE_PRIOR_MM_PER_DEG * 1e-3 * 180.0 / math.pi))
    rate = NOMINAL_RATE_MM_PER_DEG * 1e-3 * 180.0 / math.pi
    for name, share in zip(AXIS_NAMES, FORM_PRIOR_NOMINAL["quadratic"], strict=True):
        if share > 0:
            out.append((f"migration2_{name}", share * rate / math.radians(100.0)))
    return out
