"""COR migration with arm elevation, as a self-calibration parameter of the sensor-space fit.

The glenohumeral centre rides on the shoulder girdle: it moves (nearly linearly) with humeral
elevation, about 0.28 mm superior per degree (Ludewig et al. 2004, J Orthop Sports Phys Ther
34(3):140-149, as used by the simulator). The fit then models the centre per sample as

    c_i = c0 + m (e_i − ē),

with ``e_i`` the arm elevation of sample ``i`` (the angle, rad, between the arm and the downward
vertical ``−Y`` of the KCF) limited to ``[0, 120°]`` (:data:`ELEVATION_SPAN_DEG`: the range of
humeral elevation over which Ludewig et al. measured the clavicle's elevation; beyond it the
girdle is taken not to move further, as in the simulator's ``Migration``), ``ē`` its mean over
the trial and ``m`` (3,) the migration rate,
m/rad (reported in mm per degree). Because ``Σ (e_i − ē) = 0``, ``c0`` is the **time-averaged
COR** over the trial, which is what an alignment recommendation targets. Moving the centre by
``m (e_i − ē)`` is the same as moving the point by the opposite amount, so each component
``m_k`` enters the sphere problem like any other calibration parameter, with the exactly
linear point derivative ``∂p_i/∂m_k = −(e_i − ē) ê_k``.

The arm direction is the contact point's direction from a reference centre (the current COR
estimate: the human arm's direction; the KCF origin gives the exo link's). The regressor is
held fixed while the solver runs and re-derived from the new centre between rounds
(:func:`exodesign.cor.sensor_ml.fit_ml`). Each component is kept only where the motion makes it
observable and the estimate significant (:func:`exodesign.cor.selfcal.decide`); a motion at
constant elevation (planar in ``theta``) or over a tiny range switches it off.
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
ELEVATION_SPAN_DEG = 120.0
"""Humeral elevation (deg) up to which the COR migrates; above it the elevation is held."""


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
    """``e_i − ē`` (n,) rad: the centred, range-limited elevation the migration rate multiplies.

    Args:
        points: contact points (n, 3), m.
        centre: where the arm turns, (3,) or (n, 3), m (see :func:`elevation`).
    """
    e = np.minimum(elevation(points, centre), math.radians(ELEVATION_SPAN_DEG))
    return e - e.mean() if e.size else e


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
