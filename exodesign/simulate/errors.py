"""Sensor and mechanism error sources of the RRP measurement chain.

Magnitudes are named and in display units (degrees, mm), as a person would quote them from a
data sheet. Sources compose into an :class:`~exodesign.simulate.sources.ErrorModel`; the
named presets are in :mod:`exodesign.simulate.presets`.

Mechanism stage (applied first, to the true readings):
    :class:`JointPlay` (rotational play of DOF I/II), :class:`Backlash` (rack and pinion of
    DOF A): a play operator, a direction-dependent dead band of full width ``b``. While the
    input moves steadily one way the output lags it by ``b / 2``; on a reversal the output
    stands still until the input has crossed the band. Moving up and moving down through the
    same true value therefore read ``b`` apart (a hysteresis of width ``b``). The output starts
    centred in the band.
    :class:`SlideLag` (applied before them): the slide follows the arm through a compliant,
    damped cuff, a first-order lag; :class:`SlideDelay`: the slide channel is sampled late
    (a DAQ skew), a pure delay.
Calibration stage:
    :class:`LInitError`: the trial states the design ``l_init``; the truth differs.
Sensor stage (applied in this order):
    :class:`ZeroOffset` (fixed or drawn per trial), :class:`AngleNoise` and
    :class:`SlideNoise` (white, Gaussian: potentiometer and slide noise), then
    :class:`Quantisation` (the ADC: readings rounded to multiples of a step).

:func:`play_operator` is the simulator's own dead band. The fit models play with
:func:`exodesign.cor.selfcal.play` (the same operator, vectorised per monotone run); the two are
written apart on purpose, so that trials the simulator makes are not shaped by the estimator's
code and a mistake in one shows as a disagreement with the other (``tests/test_cor_selfcal.py``
checks the fit's against a reference recursion, ``tests/test_simulate_errors.py`` the
simulator's against its definition).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
import numpy.typing as npt

from exodesign.exceptions import SimulationError
from exodesign.simulate.sources import ErrorSource, Readings, Stage, check_magnitude, check_positive
from exodesign.trial.model import MAX_ZERO_SD
from exodesign.typing import FloatArray


def play_operator(x: npt.ArrayLike, width: float) -> FloatArray:
    """Backlash (play) of full width ``width``: the output follows ``x`` within a dead band.

    ``y[0] = x[0]``; then ``y[k] = clip(y[k-1], x[k] - width/2, x[k] + width/2)``.
    """
    xa = np.asarray(x, dtype=float).reshape(-1)
    y = np.empty_like(xa)
    if xa.size == 0:
        return y
    h = 0.5 * float(width)
    cur = float(xa[0])
    for k, v in enumerate(xa.tolist()):
        cur = min(max(cur, v - h), v + h)
        y[k] = cur
    return y


@dataclass(frozen=True)
class AngleNoise(ErrorSource):
    """Potentiometer noise on ``phi`` and ``theta``: white Gaussian, SD in degrees."""

    kind: ClassVar[str] = "angle-noise"
    order: ClassVar[int] = 50
    stage: ClassVar[Stage] = "sensor"
    phi_deg: float = 0.2
    theta_deg: float = 0.2

    def __post_init__(self) -> None:
        check_magnitude(self.kind, "phi_deg", self.phi_deg)
        check_magnitude(self.kind, "theta_deg", self.theta_deg)

    def perturb_readings(self, readings: Readings, time: FloatArray, rng: np.random.Generator,
                         notes: dict[str, Any]) -> Readings:
        """Add the noise."""
        n = readings.phi.size
        e = rng.standard_normal((2, n))
        return readings._replace(phi=readings.phi + math.radians(self.phi_deg) * e[0],
                                 theta=readings.theta + math.radians(self.theta_deg) * e[1])


@dataclass(frozen=True)
class SlideNoise(ErrorSource):
    """Noise of the slide reading ``d_l``: white Gaussian, SD in mm."""

    kind: ClassVar[str] = "slide-noise"
    order: ClassVar[int] = 51
    stage: ClassVar[Stage] = "sensor"
    sd_mm: float = 0.2

    def __post_init__(self) -> None:
        check_magnitude(self.kind, "sd_mm", self.sd_mm)

    def perturb_readings(self, readings: Readings, time: FloatArray, rng: np.random.Generator,
                         notes: dict[str, Any]) -> Readings:
        """Add the noise."""
        e = rng.standard_normal(readings.d_l.size)
        return readings._replace(d_l=readings.d_l + self.sd_mm * 1e-3 * e)


@dataclass(frozen=True)
class Quantisation(ErrorSource):
    """ADC quantisation: readings rounded to multiples of a step (0 = not quantised).

    E.g. a 12-bit ADC on a 360° potentiometer has a step of 360/4096 = 0.088°.
    """

    kind: ClassVar[str] = "quantisation"
    order: ClassVar[int] = 60
    stage: ClassVar[Stage] = "sensor"
    angle_step_deg: float = 0.0
    slide_step_mm: float = 0.0

    def __post_init__(self) -> None:
        check_magnitude(self.kind, "angle_step_deg", self.angle_step_deg)
        check_magnitude(self.kind, "slide_step_mm", self.slide_step_mm)

    def perturb_readings(self, readings: Readings, time: FloatArray, rng: np.random.Generator,
                         notes: dict[str, Any]) -> Readings:
        """Round the readings to the steps."""
        def q(x: FloatArray, step: float) -> FloatArray:
            return np.round(x / step) * step if step > 0 else x
        a = math.radians(self.angle_step_deg)
        return Readings(q(readings.phi, a), q(readings.theta, a),
                        q(readings.d_l, self.slide_step_mm * 1e-3))


@dataclass(frozen=True)
class Backlash(ErrorSource):
    """Rack-and-pinion backlash on ``d_l``: a dead band of full width ``width_mm``.

    The slide potentiometer turns with the pinion; the interface moves the rack. See the
    module doc for the play operator.
    """

    kind: ClassVar[str] = "backlash"
    order: ClassVar[int] = 31
    stage: ClassVar[Stage] = "mechanism"
    width_mm: float = 0.5

    def __post_init__(self) -> None:
        check_magnitude(self.kind, "width_mm", self.width_mm)

    def perturb_readings(self, readings: Readings, time: FloatArray, rng: np.random.Generator,
                         notes: dict[str, Any]) -> Readings:
        """Pass ``d_l`` through the dead band."""
        return readings._replace(d_l=play_operator(readings.d_l, self.width_mm * 1e-3))


def first_order_lag(time: FloatArray, x: FloatArray, tau_s: float) -> FloatArray:
    """``x`` (n,) through a first-order lag of time constant ``tau_s`` s, starting at ``x[0]``.

    The exact solution of ``tau ẏ + y = x`` for ``x`` linear between samples:
    ``y_k = a y_{k−1} + x_k − a x_{k−1} − (tau / Δt_k)(1 − a)(x_k − x_{k−1})`` with
    ``a = exp(−Δt_k / tau)``; a ramp comes out delayed by exactly ``tau`` once settled.
    """
    y = np.empty_like(x)
    if x.size == 0:
        return y
    dt = np.diff(time)
    a = np.exp(-dt / tau_s)
    ramp = tau_s / dt * (1.0 - a)
    cur, prev = float(x[0]), float(x[0])
    y[0] = cur
    for k, (ak, rk, xk) in enumerate(zip(a.tolist(), ramp.tolist(), x[1:].tolist(),
                                         strict=True), start=1):
        cur = ak * cur + xk - ak * prev - rk * (xk - prev)
        prev = xk
        y[k] = cur
    return y


@dataclass(frozen=True)
class SlideLag(ErrorSource):
    """The slide lags the arm: a compliant, damped cuff on soft tissue (a first-order lag).

    The cuff couples the interface to the arm through the tissue's stiffness and damping, so
    the slide follows the contact's true path late, with time constant ``tau_ms``; a channel
    behind a first-order (RC) filter does the same. (A skewed channel is a pure delay,
    :class:`SlideDelay`: the same to first order, not to second.) With 50 ms the default
    spiral's COR moves by about 1 mm while its residuals show nothing (a one-way circling
    motion turns a lag into a rotation of the COR about the motion's axis): ``spiral-return``
    or ``figure-eight`` measure it (``lag_dl``, :mod:`exodesign.cor.selfcal`).
    """

    kind: ClassVar[str] = "slide-lag"
    order: ClassVar[int] = 29
    stage: ClassVar[Stage] = "mechanism"
    tau_ms: float = 50.0

    def __post_init__(self) -> None:
        check_magnitude(self.kind, "tau_ms", self.tau_ms)
        check_positive(self.kind, "tau_ms", self.tau_ms)

    def perturb_readings(self, readings: Readings, time: FloatArray, rng: np.random.Generator,
                         notes: dict[str, Any]) -> Readings:
        """Pass ``d_l`` through the lag."""
        t = np.asarray(time, dtype=float)
        return readings._replace(d_l=first_order_lag(t, np.asarray(readings.d_l, dtype=float),
                                                     self.tau_ms * 1e-3))


@dataclass(frozen=True)
class SlideDelay(ErrorSource):
    """The slide channel is sampled late: a DAQ skew, a pure delay of ``delay_ms``.

    The slide reads at ``t`` the contact's true slide at ``t − delay_ms`` (linear between
    samples; before the first sample, the first). To first order in the delay this is
    :class:`SlideLag`'s first-order lag of the same time constant; the second-order part,
    ``(delay² / 2)`` times the slide's acceleration, is what the fit's lag term (``lag_dl``,
    exact for a first-order lag) leaves out, and what the fit's ``lag_form`` (``delay``, or
    half of it under the default ``either``) corrects for
    (:func:`exodesign.cor.sensor_ml.fit_ml`; ``benchmarks/results/cor_coverage.md``, the
    ``daq-skew`` rows).
    """

    kind: ClassVar[str] = "slide-delay"
    order: ClassVar[int] = 28
    stage: ClassVar[Stage] = "mechanism"
    delay_ms: float = 50.0

    def __post_init__(self) -> None:
        check_magnitude(self.kind, "delay_ms", self.delay_ms)
        check_positive(self.kind, "delay_ms", self.delay_ms)

    def perturb_readings(self, readings: Readings, time: FloatArray, rng: np.random.Generator,
                         notes: dict[str, Any]) -> Readings:
        """Read ``d_l`` ``delay_ms`` late."""
        t = np.asarray(time, dtype=float)
        d_l = np.asarray(readings.d_l, dtype=float)
        return readings._replace(d_l=np.interp(t - self.delay_ms * 1e-3, t, d_l))


@dataclass(frozen=True)
class JointPlay(ErrorSource):
    """Rotational play of DOF I (``phi``) and DOF II (``theta``): dead bands, full width in deg.

    The potentiometer shaft lags the link by up to half the play (see the module doc); the
    paper's 3D mock-up showed it as "a slight rotational backlash".
    """

    kind: ClassVar[str] = "joint-play"
    order: ClassVar[int] = 30
    stage: ClassVar[Stage] = "mechanism"
    phi_deg: float = 0.3
    theta_deg: float = 0.3

    def __post_init__(self) -> None:
        check_magnitude(self.kind, "phi_deg", self.phi_deg)
        check_magnitude(self.kind, "theta_deg", self.theta_deg)

    def perturb_readings(self, readings: Readings, time: FloatArray, rng: np.random.Generator,
                         notes: dict[str, Any]) -> Readings:
        """Pass ``phi`` and ``theta`` through their dead bands."""
        return readings._replace(
            phi=play_operator(readings.phi, math.radians(self.phi_deg)),
            theta=play_operator(readings.theta, math.radians(self.theta_deg)))


@dataclass(frozen=True)
class ZeroOffset(ErrorSource):
    """Sensor zero offsets: constants added to the readings.

    With ``random=False`` the offsets are the given values, which the trial does not know of
    (a device mis-zeroed without anyone knowing). With ``random=True`` each trial draws them
    from normal distributions with these SDs: a zero calibration good to that tolerance, which
    the trial states (``zero_sd_deg``, the larger of the two angle SDs). The realised offsets are
    recorded in the ground truth (``zero_offset_phi_deg`` etc.).
    """

    kind: ClassVar[str] = "zero-offset"
    order: ClassVar[int] = 40
    stage: ClassVar[Stage] = "sensor"
    phi_deg: float = 0.0
    theta_deg: float = 0.0
    dl_mm: float = 0.0
    random: bool = False

    def __post_init__(self) -> None:
        for name in ("phi_deg", "theta_deg", "dl_mm"):
            check_magnitude(self.kind, name, getattr(self, name), signed=not self.random)
        top = math.degrees(MAX_ZERO_SD)
        if self.random and max(self.phi_deg, self.theta_deg) > top:
            raise SimulationError(f"error source {self.kind!r}: drawn angle offsets need SDs up "
                                  f"to {top:g}° (the tolerance a trial can state), got "
                                  f"{max(self.phi_deg, self.theta_deg)!r}")

    def stated_zero_sd_deg(self) -> float | None:
        """The angle zeros' tolerance when the offsets are drawn, else ``None``."""
        return max(self.phi_deg, self.theta_deg) if self.random else None

    def perturb_readings(self, readings: Readings, time: FloatArray, rng: np.random.Generator,
                         notes: dict[str, Any]) -> Readings:
        """Add the (drawn) offsets."""
        values = np.array([self.phi_deg, self.theta_deg, self.dl_mm], dtype=float)
        if self.random:
            values = values * rng.standard_normal(3)
        notes["zero_offset_phi_deg"] = float(values[0])
        notes["zero_offset_theta_deg"] = float(values[1])
        notes["zero_offset_dl_mm"] = float(values[2])
        return Readings(readings.phi + math.radians(values[0]),
                        readings.theta + math.radians(values[1]),
                        readings.d_l + values[2] * 1e-3)


@dataclass(frozen=True)
class LInitError(ErrorSource):
    """An ``l_init`` error: the trial states the design ``l_init``, the truth differs.

    True ``l_init`` = stated + ``error_mm`` + ``sd_mm`` × N(0, 1) (drawn per trial). In the
    paper's field study ``l_init`` was measured by hand at donning; recorded as
    ``l_init_true_mm`` in the ground truth.
    """

    kind: ClassVar[str] = "l-init-error"
    order: ClassVar[int] = 0
    stage: ClassVar[Stage] = "calibration"
    error_mm: float = 0.0
    sd_mm: float = 0.0

    def __post_init__(self) -> None:
        check_magnitude(self.kind, "error_mm", self.error_mm, signed=True)
        check_magnitude(self.kind, "sd_mm", self.sd_mm)

    def true_l_init(self, l_init: float, rng: np.random.Generator, notes: dict[str, Any]
                    ) -> float:
        """The stated length plus the error."""
        return l_init + (self.error_mm + self.sd_mm * float(rng.standard_normal())) * 1e-3


def gauss_markov(time: FloatArray, sd: float, tau_s: float, eps: FloatArray,
                 start: float | None = None) -> FloatArray:
    """A Gauss–Markov (AR(1) on the sample grid) series with SD ``sd``.

    ``x_k = a_k x_{k−1} + sqrt(1 − a_k²) sd ε_k``, ``a_k = exp(−Δt_k / tau_s)``, started in its
    stationary distribution (``x_0 = sd ε_0``) or, with ``start``, at that value.
    """
    n = time.size
    x = np.empty(n)
    if n == 0:
        return x
    dt = np.diff(time, prepend=time[0])
    a = np.exp(-dt / tau_s)
    b = np.sqrt(1.0 - a**2) * sd
    x[0] = sd * eps[0] if start is None else start
    for k in range(1, n):
        x[k] = a[k] * x[k - 1] + b[k] * eps[k]
    return x


@dataclass(frozen=True)
class CorrelatedNoise(ErrorSource):
    """Time-correlated sensor noise: a Gauss–Markov process on each reading.

    Drifting potentiometer wipers, a filtered DAQ channel or cable motion give sensor errors
    that persist over ``tau_s`` seconds: each channel carries an independent stationary AR(1)
    process with the given SD (degrees, mm) and correlation time.
    """

    kind: ClassVar[str] = "correlated-noise"
    order: ClassVar[int] = 52
    stage: ClassVar[Stage] = "sensor"
    phi_deg: float = 0.3
    theta_deg: float = 0.3
    dl_mm: float = 0.3
    tau_s: float = 0.5

    def __post_init__(self) -> None:
        for name in ("phi_deg", "theta_deg", "dl_mm", "tau_s"):
            check_magnitude(self.kind, name, getattr(self, name))
        check_positive(self.kind, "tau_s", self.tau_s)

    def perturb_readings(self, readings: Readings, time: FloatArray, rng: np.random.Generator,
                         notes: dict[str, Any]) -> Readings:
        """Add the three correlated series."""
        e = rng.standard_normal((3, readings.phi.size))
        t = np.asarray(time, dtype=float)
        return readings._replace(
            phi=readings.phi + gauss_markov(t, math.radians(self.phi_deg), self.tau_s, e[0]),
            theta=readings.theta + gauss_markov(t, math.radians(self.theta_deg), self.tau_s,
                                                e[1]),
            d_l=readings.d_l + gauss_markov(t, self.dl_mm * 1e-3, self.tau_s, e[2]))
