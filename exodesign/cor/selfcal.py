"""Self-calibration: sensor zero offsets, backlash, slide lag, ``l_init`` error, COR migration.

Each parameter changes the readings before they become contact points,
``r_i' = r_i + D_i κ`` (``r = (phi, theta, d_l)``, ``D_i`` (3, m)):

- ``<ch>_offset`` ``o`` (rad): the sensor reads ``true + o``; ``D = −e_ch``.
- ``l_init_error`` ``e`` (m): the true initial length is ``l_init + e``; ``D = +e_dl``. A zero
  offset of the slide sensor is the same parameter with the opposite sign (the contact point
  depends on ``l_init + d_l`` only), so it is not a separate one.
- ``backlash_<ch>`` ``b`` (full dead-band width, rad or m): the reading lags the motion by
  ``b / 2``, ``true = reading + (b / 2) s_i`` with ``s_i`` the direction of motion of that
  channel (+1, −1, or 0 while it is not clearly moving); ``D = (s_i / 2) e_ch``.
- ``lag_dl`` ``λ`` (s, shown in ms): the slide follows the arm late, through the compliance
  and damping of the cuff on the soft tissue (or a first-order filter of the DAQ channel):
  ``λ ṙ + r = true``, so ``true = reading + λ v_i`` with ``v_i`` the slide's velocity (from
  its smoothed readings and the sample times; the path a plain sphere predicts follows the
  angles and carries no lag to fit); ``D = v_i e_dl``. This is exact for a first-order lag
  and the first-order part of a pure delay (a skewed channel, ``reading(t) = true(t − λ)``),
  whose second-order part ``(λ² / 2)`` times the slide's acceleration it leaves out
  (``benchmarks/results/cor_coverage.md``, the ``daq-skew`` rows) unless the lag's form is
  stated: ``lag_dl_curvature`` (``μ``, s², shown in ms²; ``D = (a_i / 2) e_dl``, ``a_i`` the
  slide's acceleration) is that part's term, which a fit given the form corrects the readings
  by and considers (:func:`~exodesign.cor.sensor_ml.fit_ml`); on its own it is not
  significant in a trial, and no fit estimates it by default.
  Either sign is accepted (a DAQ skew can lead). A 50 ms first-order lag on a 50° spiral
  moves a plain fit's COR by about 1 mm; the lag is told apart from the COR by its velocity
  profile. (A cuff that sags with the gravity load, a slide offset proportional to the arm's
  vertical component, is not: to first order it is the COR moved along the vertical, and no
  trial can separate the two.)
- ``migration_<axis>`` ``m_k`` (m/rad, shown in mm/deg): the COR moves with arm elevation,
  ``c_i = c0 + m (e_i − ē)`` (:mod:`exodesign.cor.migration`); it changes no reading
  (``D = 0``) but moves the points relative to the centre, ``∂p_i/∂m_k = −(e_i − ē) ê_k``.
  ``c0`` is then the time-averaged COR.

A parameter is kept only when the data can tell it apart from the COR, the radius and the other
parameters (:func:`decide`): its profiled information must be a real part of its raw information
(not confounded) and its SD at most the parameter's ``max_sd``; and it must be significant
(``|κ_j| / SD_j ≥ z_min`` times the parameter's ``z_factor``), so that pure sensor noise is
fitted by the plain model. A theta offset, for example, is a rotation of every point about
the vertical axis: the COR absorbs it exactly, and it is always switched off for the default
device. A migration is not tried at all when the arm elevation barely varies or the plain fit
leaves part of the COR undetermined (:func:`exodesign.cor.migration.migration_unsupported`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt

from exodesign.cor.migration import (
    MIGRATION_MAX_SD,
    MIGRATION_MIN_SEPARATION,
    MIGRATION_Z_FACTOR,
)
from exodesign.cor.observability import schur_information
from exodesign.exceptions import FitError
from exodesign.typing import FloatArray

CHANNELS = ("phi", "theta", "dl")
LAG_MIN_SEPARATION = 0.05
"""Least share of the slide lag's information that must be its own: on a one-way spiral a lag
is to first order a rotation of the COR and keeps about 1 % of its information (a fit that
kept it there estimated 44 ± 4 ms for a 60 ms lag, its COR 54 χ² units off), out and back
30–99 % (``tests/test_cor_significance.py``)."""
CONFOUNDED = 1e-6
"""Profiled / raw information below this: the parameter is confounded with others."""


@dataclass(frozen=True)
class CalParam:
    """One calibration parameter.

    Attributes:
        name: its name (``backlash_dl``).
        channel: reading it acts on: 0 ``phi``, 1 ``theta``, 2 ``d_l``; −1 for none
            (migration moves the centre, not a reading).
        kind: ``offset``, ``backlash``, ``lag``, ``l_init`` or ``migration``.
        max_sd: largest SD (SI) at which it still counts as observable.
        unit: display unit (``deg``, ``mm``, ``ms``, ``ms2`` or ``mm_per_deg``).
        axis: the KCF axis (0 x, 1 y, 2 z) a migration component moves the centre along.
        z_factor: factor on the significance threshold ``z_min`` for this parameter (the
            three migration components are tested together, and a false one costs the
            COR much accuracy: a stricter threshold keeps that rare under pure noise).
        min_separation: least share of its information that must be its own (profiled /
            raw information) for the parameter to count as distinguishable from the COR,
            the radius and the others.
        form: for a migration, the regressor it multiplies (``linear``: ``e − ē``; the
            ``quadratic`` and ``amplitude`` form terms are only ever
            considered, never fitted: :func:`~exodesign.cor.migration.migration_considered`;
            the slide lag's ``lag_dl_curvature`` is, by default, only corrected for and
            considered: :func:`~exodesign.cor.sensor_ml.fit_ml`).
    """

    name: str
    channel: int
    kind: Literal["offset", "backlash", "lag", "l_init", "migration"]
    max_sd: float
    unit: Literal["deg", "mm", "ms", "ms2", "mm_per_deg"]
    axis: int = -1
    z_factor: float = 1.0
    min_separation: float = CONFOUNDED
    form: Literal["linear", "quadratic", "amplitude"] = "linear"

    @property
    def display_scale(self) -> float:
        """Factor from SI to the display unit."""
        if self.unit == "deg":
            return 180.0 / math.pi
        if self.unit == "mm_per_deg":
            return 1e3 * math.pi / 180.0
        if self.unit == "ms2":
            return 1e6
        return 1e3  # mm from m, ms from s


CATALOGUE: dict[str, CalParam] = {p.name: p for p in (
    CalParam("backlash_dl", 2, "backlash", 1.0e-3, "mm"),
    CalParam("backlash_phi", 0, "backlash", math.radians(0.5), "deg"),
    CalParam("backlash_theta", 1, "backlash", math.radians(0.5), "deg"),
    CalParam("phi_offset", 0, "offset", math.radians(1.0), "deg"),
    CalParam("theta_offset", 1, "offset", math.radians(1.0), "deg"),
    CalParam("l_init_error", 2, "l_init", 2.0e-3, "mm"),
    CalParam("lag_dl", 2, "lag", 0.02, "ms", min_separation=LAG_MIN_SEPARATION),
    CalParam("lag_dl_curvature", 2, "lag", math.inf, "ms2",
             min_separation=LAG_MIN_SEPARATION),
    CalParam("migration_x", -1, "migration", MIGRATION_MAX_SD, "mm_per_deg", 0,
             MIGRATION_Z_FACTOR, MIGRATION_MIN_SEPARATION),
    CalParam("migration_y", -1, "migration", MIGRATION_MAX_SD, "mm_per_deg", 1,
             MIGRATION_Z_FACTOR, MIGRATION_MIN_SEPARATION),
    CalParam("migration_z", -1, "migration", MIGRATION_MAX_SD, "mm_per_deg", 2,
             MIGRATION_Z_FACTOR, MIGRATION_MIN_SEPARATION),
    *(CalParam(f"migration2_{a}", -1, "migration", math.inf, "mm_per_deg", i,
               form="quadratic") for i, a in enumerate("xyz")),
    CalParam("migration_amplitude_x", -1, "migration", math.inf, "mm_per_deg", 0,
             form="amplitude"),
)}
MIGRATION = ("migration_x", "migration_y", "migration_z")
"""The migration rate's components (KCF axes), in the catalogue's order."""
DEFAULT_CANDIDATES = ("backlash_dl", "l_init_error", "theta_offset", "backlash_phi",
                      "backlash_theta", "lag_dl", *MIGRATION)
"""What ``"auto"`` tries: the slide backlash, the ``l_init`` error, the theta offset (which
the default device always rejects as confounded, kept to show the logic), the play of the two
angle joints, the slide lag (where the trial has sample times) and the three components of
the COR migration with elevation. The phi offset is
available by name. The angle play joined in issue 11, once significance was judged against
the block-jackknife SD: on the paper's 3D mock-up it cuts the median COR error from 0.080 to
0.050 mm over 200 spirals (``benchmarks/results/cor_coverage.md``)."""
Z_MIN = 3.0
"""Significance (estimate / SD) a calibration parameter needs to be kept."""
_PLAY_ITERATIONS = 5
_PLAY_RTOL = 0.01


def candidates(spec: str | tuple[str, ...] | list[str] | None) -> tuple[CalParam, ...]:
    """The calibration parameters asked for: ``"auto"``/``None`` = all, ``"none"``/``()`` = none.

    Raises:
        FitError: an unknown parameter name (the message lists the valid ones).
    """
    if spec is None or spec == "auto":
        names: tuple[str, ...] = DEFAULT_CANDIDATES
    elif spec == "none" or spec == ():
        names = ()
    elif isinstance(spec, str):
        names = tuple(s.strip() for s in spec.split(",") if s.strip())
    else:
        names = tuple(spec)
    unknown = [n for n in names if n not in CATALOGUE]
    if unknown:
        raise FitError(f"unknown calibration parameter(s) {', '.join(map(repr, unknown))}; "
                       f"valid: {', '.join(CATALOGUE)}, or 'auto' / 'none'")
    return tuple(CATALOGUE[n] for n in dict.fromkeys(names))


def motion_direction(x: FloatArray, sigma: float, window: int | None = None
                     ) -> npt.NDArray[np.int8]:
    """Direction of motion of one reading channel per sample: +1, −1, or 0 (not clearly moving).

    The channel is smoothed by a centred moving average of ``2 k + 1`` samples and
    differenced over ``2 k`` samples; a difference smaller than 3 SDs of its noise (from the
    sensor SD ``sigma``) counts as no motion, as do the first and last ``k`` samples.

    Args:
        x: the channel's readings (n,), SI.
        sigma: its noise SD, SI.
        window: ``k``; default ``max(2, n // 100)``.
    """
    n = x.size
    k = _half_window(n) if window is None else int(window)
    s = np.zeros(n, dtype=np.int8)
    if n < 4 * k + 1:
        return s
    c = np.concatenate([[0.0], np.cumsum(x)])
    m = 2 * k + 1
    smooth = (c[m:] - c[:-m]) / m                      # centred at samples k .. n-k-1
    diff = np.zeros(n)
    diff[2 * k:n - 2 * k] = smooth[2 * k:] - smooth[:-2 * k]
    thresh = 3.0 * sigma * math.sqrt(2.0 / m)
    s[diff > thresh] = 1
    s[diff < -thresh] = -1
    return s


def backlash_regressor(s: npt.NDArray[np.int8]) -> FloatArray:
    """The play operator's state ``q_i`` in [−1, 1] from motion directions ``s_i``.

    While a channel moves, ``q = s``. Across a pause between opposite directions (a reversal,
    where the reading is stuck while the mechanism crosses its dead band) ``q`` goes from the
    old sign to the new along a quadratic ramp (the motion leaves its turning point with
    growing speed); across a pause between equal directions it keeps the sign; before the
    first and after the last motion it takes the nearest sign. With no motion at all, zeros.
    """
    q = s.astype(float)
    moving = np.flatnonzero(s != 0)
    if moving.size == 0:
        return q
    q[: moving[0]] = s[moving[0]]
    q[moving[-1] + 1:] = s[moving[-1]]
    gaps = np.flatnonzero(np.diff(moving) > 1)
    for g in gaps:
        i0, i1 = int(moving[g]), int(moving[g + 1])
        a, b = float(s[i0]), float(s[i1])
        u = (np.arange(i0 + 1, i1) - i0) / (i1 - i0)
        q[i0 + 1:i1] = a + (b - a) * u * u
    return q


def play(x: FloatArray, width: float) -> FloatArray:
    """The play (backlash) operator: what a sensor behind a dead band of ``width`` reads.

    The fit's own: the simulator's (:func:`exodesign.simulate.errors.play_operator`) and the
    tests' (``tests/time_series.py``) are written apart from it on purpose, so that the data a
    check of the fit uses are not shaped by the code it checks.

    ``y[0] = x[0]``, then ``y[k] = clip(y[k-1], x[k] - width/2, x[k] + width/2)``: the output
    follows ``x`` at ``width / 2`` behind while it moves and stays put while the input crosses
    the dead band after a reversal. Vectorised per monotone run of ``x``: on a rising run the
    upper bound never binds, so ``y = max(y_start, x - width/2)`` (falling: ``min``, ``+``).
    """
    xa = np.asarray(x, dtype=float).reshape(-1)
    out = np.empty_like(xa)
    n = xa.size
    if n == 0:
        return out
    h = 0.5 * float(width)
    step = np.sign(np.diff(xa))
    moving = np.flatnonzero(step)
    if moving.size == 0:
        out[:] = xa[0]
        return out
    # Runs of equal step sign (flat steps belong to the run they are in).
    turns = moving[1:][step[moving[1:]] != step[moving[:-1]]]
    if turns.size > n // 8:  # a noisy input: the scalar recursion is faster
        y = float(xa[0])
        for i, xi in enumerate(xa.tolist()):
            y = min(max(y, xi - h), xi + h)
            out[i] = y
        return out
    starts = np.concatenate([[0], turns])
    ends = np.concatenate([turns, [n - 1]])
    rising = (step[np.concatenate([moving[:1], turns])] > 0).tolist()
    out[0] = xa[0]
    y = float(xa[0])
    for a, b, up in zip(starts.tolist(), ends.tolist(), rising, strict=True):
        seg = xa[a + 1:b + 1]
        if up:
            out[a + 1:b + 1] = np.maximum(y, seg - h)
        else:
            out[a + 1:b + 1] = np.minimum(y, seg + h)
        y = float(out[b])
    return out


def _half_window(n: int) -> int:
    """Default half-width ``k`` (samples) of the smoothing windows over ``n`` samples."""
    return max(2, n // 100)


def smooth(x: FloatArray, window: int | None = None) -> FloatArray:
    """Centred moving average over ``2 k + 1`` samples, shrinking the window at the ends.

    ``k`` defaults to ``max(2, n // 100)``.
    """
    n = x.size
    k = max(2, n // 100) if window is None else int(window)
    if n < 3:
        return x.copy()
    c = np.concatenate([[0.0], np.cumsum(x)])
    i = np.arange(n)
    lo = np.maximum(i - k, 0)
    hi = np.minimum(i + k + 1, n)
    return (c[hi] - c[lo]) / (hi - lo)


def slide_backlash_regressor(true_dl: FloatArray, dl: FloatArray,
                             width: float | None = None) -> FloatArray:
    """The backlash regressor ``q`` (n,) of the slide from a model of its true path.

    ``true_dl`` is the slide value the current sphere predicts from the angles (nearly free of
    slide noise). ``q = 2 (x − play(x, b)) / b`` is the play operator's state along the
    predicted path: ±1 while moving, crossing over after each reversal exactly as the
    mechanism does. The width ``b`` is ``width`` when given (m, > 0: the current estimate,
    while a fit iterates), else it comes from a few fixed-point steps of regressing
    ``true_dl − dl`` on ``q`` (starting from the direction of motion). The path is smoothed
    first (:func:`smooth`) so that angle noise, which is also in the residuals, does not
    leak into the regressor.
    """
    true_dl = smooth(true_dl)
    if width is not None and width > 0:
        half = 0.5 * float(width)
        return np.clip((true_dl - play(true_dl, width)) / half, -1.0, 1.0)
    s = np.sign(np.gradient(true_dl)) if true_dl.size > 1 else np.zeros_like(true_dl)
    gap = true_dl - dl
    gap = gap - gap.mean()
    q = s.astype(float)
    last = 0.0
    for _ in range(_PLAY_ITERATIONS):
        qq = float(q @ q)
        half = float(q @ gap) / qq if qq > 0 else 0.0
        if half <= 0:
            return q
        if abs(half - last) <= _PLAY_RTOL * half:
            break
        q = np.clip((true_dl - play(true_dl, 2.0 * half)) / half, -1.0, 1.0)
        last = half
    return q


def slide_velocity(path: FloatArray, time: FloatArray) -> FloatArray:
    """The slide's velocity (n,) m/s along a path (n,) m at the sample times (n,) s.

    The path is smoothed by a local cubic over ``2 k + 1`` samples (Savitzky–Golay, ``k`` as
    :func:`smooth`'s), then differentiated (second-order differences at the sample times). A
    moving average there flattens the slide's turns: the lag it regressed on was then wrong
    by an amount that flips sign with the direction of motion, which the block jackknife of a
    motion that turns back saw as scatter (on noise-free ``spiral-return`` trials with a lag,
    an SD several times the error; measured in passing). Trials too short for the cubic fall
    back to :func:`smooth`.
    """
    if path.size < 3:
        return np.zeros_like(path)
    k = _half_window(path.size)
    if path.size < 2 * k + 1:
        return np.gradient(smooth(path), time)
    from exodesign.cor.savgol import savgol_smooth  # scipy.signal's, without its import cost

    return np.gradient(savgol_smooth(path, 2 * k + 1, 3), time)


def slide_acceleration(path: FloatArray, time: FloatArray) -> FloatArray:
    """The slide's acceleration (n,) m/s² along a path (n,) m at the sample times (n,) s.

    :func:`slide_velocity`'s derivative; half of it is the second-order lag term's regressor.
    """
    return np.gradient(slide_velocity(path, time), time)


def design(params: tuple[CalParam, ...], readings: FloatArray, sigma: FloatArray,
           true_dl: FloatArray | None = None, slide_width: float | None = None,
           time: FloatArray | None = None) -> FloatArray:
    """``D`` (n, 3, m): reading change per unit of each parameter (see the module docstring).

    With ``true_dl`` (the slide path a first sphere fit predicts), the slide backlash uses
    :func:`slide_backlash_regressor` (with ``slide_width``, m, as its width when given);
    otherwise every backlash uses the detected directions of motion of its own readings. The
    slide lag needs the sample times ``time`` (n,) s (without them its column is zero) and
    uses the velocity of the slide readings (its curvature term, half their acceleration).
    """
    n = readings.shape[0]
    D = np.zeros((n, 3, len(params)))
    signs: dict[int, npt.NDArray[np.int8]] = {}
    if readings.shape[0] == 0:
        return D
    for j, p in enumerate(params):
        if p.kind == "migration":
            continue  # moves the centre, not a reading (ReadingModel applies it to the points)
        if p.kind == "offset":
            D[:, p.channel, j] = -1.0
        elif p.kind == "l_init":
            D[:, p.channel, j] = 1.0
        elif p.kind == "lag":
            if time is not None:
                D[:, 2, j] = 0.5 * slide_acceleration(readings[:, 2], time) \
                    if p.name == "lag_dl_curvature" else slide_velocity(readings[:, 2], time)
        elif p.channel == 2 and true_dl is not None:
            D[:, 2, j] = 0.5 * slide_backlash_regressor(true_dl, readings[:, 2], slide_width)
        else:
            if p.channel not in signs:
                signs[p.channel] = motion_direction(readings[:, p.channel],
                                                    float(sigma[p.channel]))
            D[:, p.channel, j] = 0.5 * backlash_regressor(signs[p.channel])
    return D


@dataclass(frozen=True)
class Decision:
    """Whether to keep one calibration parameter, and why.

    Attributes:
        keep: kept in the model.
        reason: ``observable`` / ``confounded`` / ``too uncertain`` / ``not significant`` / …
        sd: its SD (SI) in the model it was judged in (inf when confounded).
    """

    keep: bool
    reason: str
    sd: float


def decide(F: FloatArray, kappa: FloatArray | None, params: tuple[CalParam, ...],
           noise2: float | FloatArray, z_min: float = Z_MIN) -> tuple[int, Decision] | None:
    """The one calibration parameter to drop next, or ``None`` when all are fine.

    Confounded parameters go first (largest variance inflation first), then those whose SD
    exceeds their ``max_sd``, then (when estimates ``kappa`` are given) implausibly large
    estimates (beyond 20 ``max_sd``, a sign the linear model broke down), negative backlash
    widths (a dead band has a width >= 0: a negative one is another direction-dependent error,
    such as joint play, that the slide model would only mimic) and the least significant
    below ``z_min``.

    Args:
        F: information of ``[c (3), R, κ (m)]``.
        kappa: current estimates (m,).
        params: the parameters (m,).
        noise2: variance factor ``s²``, one for all or one per parameter (m,) (the SD is
            ``sqrt(s² / profiled information)``).
        z_min: significance threshold.
    """
    m = len(params)
    if m == 0:
        return None
    info = np.array([float(schur_information(F, [4 + j])[0, 0]) for j in range(m)])
    raw = np.array([F[4 + j, 4 + j] for j in range(m)])
    ratio = np.where(raw > 0, info / np.where(raw > 0, raw, 1.0), 0.0)
    floor = np.array([p.min_separation for p in params])
    if np.any(ratio <= floor):
        j = int(np.argmin(ratio / floor))
        return j, Decision(False, "confounded with the COR or other parameters", math.inf)
    sd = np.sqrt(noise2 / info)
    excess = sd / np.array([p.max_sd for p in params])
    if np.any(excess > 1.0):
        j = int(np.argmax(excess))
        return j, Decision(False, "too uncertain (not observable from this motion)", float(sd[j]))
    if kappa is None:
        return None
    limit = 20.0 * np.array([p.max_sd for p in params])
    if np.any(np.abs(kappa) > limit):
        j = int(np.argmax(np.abs(kappa) / limit))
        return j, Decision(False, "implausibly large estimate", float(sd[j]))
    negative = np.array([p.kind == "backlash" for p in params]) & (kappa < 0)
    if np.any(negative):
        j = int(np.argmin(np.where(negative, kappa / sd, np.inf)))
        return j, Decision(False, "negative dead band (not a backlash)", float(sd[j]))
    z = np.abs(kappa) / sd / np.array([p.z_factor for p in params])
    j = int(np.argmin(z))
    if z[j] < z_min:
        return j, Decision(False, f"not significant (|estimate| < "
                                  f"{z_min * params[j].z_factor:g} SD)", float(sd[j]))
    return None
