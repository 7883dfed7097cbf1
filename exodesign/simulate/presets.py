"""Named error-model presets: a plain table, meant to be edited.

Each preset is an :class:`~exodesign.simulate.sources.ErrorModel`: a name, a one-line
description and its sources with their magnitudes (degrees, mm). ``none`` and ``noise`` are
fixed by the issue that introduced them.

``paper-2d`` and ``paper-3d`` model the seed paper's rigid mock-ups (Ott et al. 2025, Sect.
4-5: 2D 0.84 ± 0.24 mm over 231 trials, 0.40 ± 0.04 mm at the [0, 0] preset; 3D 7.97 ± 1.30 mm
over the 98 presets). They are calibrated (``benchmarks/calibrate_paper_presets.py``, results in
``benchmarks/results/paper_presets.md``) together with the mock-up motions
:data:`~exodesign.simulate.protocols.PAPER_MOCKUPS`: with these errors and motions the paper's
pipeline (a Kasa circle or sphere fit of the raw contact points) reproduces the paper's mean
errors. The magnitudes are physical, not fitted one by one; only the angular range of the
motion (which the paper does not give) is calibrated to the paper's mean:

- both mock-ups share the interface and its slide sensor (rack and pinion, rotary
  potentiometer): slide noise 0.1 mm, rack-and-pinion backlash 0.1 mm (a small-module rack;
  the paper names this backlash first), 12-bit ADC steps;
- angle potentiometers: 0.1° white noise ("slight baseline noise in the sensors' angular data");
  the 2D mock-up has DOF I only (no theta sensor, theta does not move);
- rotational play: 0.25° in the 2D mock-up's one revolute joint; 0.5° in both joints of the 3D
  mock-up, which showed "a slight rotational backlash" causing "deviations in the millimetre
  range for the measured points" (0.5° at 180 mm is a 1.6 mm band);
- no soft tissue, no COR migration, no zero offsets: the mock-ups are rigid and set up at their
  zero plane.

Reproduced: both means (Kasa 0.85 mm 2D, 7.98 mm 3D), the 2D zero preset's mean (0.41 mm) and
the growth of the error with the preset's size. Not reproduced: the 2D spread (SD 0.74 mm, not
0.24: presets along the link move the slide less than its backlash over the small arc) and the
zero preset's repeatability (SD 0.29 mm, not 0.04).

The ADC step 0.088° is a 12-bit converter on a 360° potentiometer (360/4096); 0.01 mm is the
slide potentiometer seen through the rack and pinion (an assumption, not a published figure).
"""

from __future__ import annotations

from exodesign.exceptions import SimulationError
from exodesign.simulate.errors import (
    AngleNoise,
    Backlash,
    CorrelatedNoise,
    JointPlay,
    LInitError,
    Quantisation,
    SlideDelay,
    SlideLag,
    SlideNoise,
    ZeroOffset,
)
from exodesign.simulate.rhythm import ShoulderRhythm
from exodesign.simulate.shoulder import CuffSlip, Migration, SoftTissue
from exodesign.simulate.sources import ErrorModel, ErrorSource

ADC_ANGLE_STEP_DEG = 360.0 / 4096
ADC_SLIDE_STEP_MM = 0.01

WORN_DEVICE: tuple[ErrorSource, ...] = (
    AngleNoise(phi_deg=0.2, theta_deg=0.2),
    SlideNoise(sd_mm=0.2),
    Quantisation(angle_step_deg=ADC_ANGLE_STEP_DEG, slide_step_mm=ADC_SLIDE_STEP_MM),
    Backlash(width_mm=0.5),
    JointPlay(phi_deg=0.3, theta_deg=0.3),
    ZeroOffset(phi_deg=1.0, theta_deg=1.0, dl_mm=0.0, random=True),
    LInitError(sd_mm=3.0),
    SoftTissue(gamma_deg=2.0, lever_mm=20.0, tau_s=1.0, slip_mm=1.0),
)
"""A worn device without its shoulder: what ``field`` and ``field-linear`` share (they differ
in how the COR migrates)."""

ERROR_PRESETS: dict[str, ErrorModel] = {
    m.name: m for m in (
        ErrorModel("none", (), "no error at all: ideal sensors, rigid contact, fixed COR"),
        ErrorModel("noise", (
            AngleNoise(phi_deg=0.2, theta_deg=0.2),
            SlideNoise(sd_mm=0.2),
        ), "white sensor noise only: 0.2° on phi and theta, 0.2 mm on d_l"),
        ErrorModel("paper-2d", (  # calibrated (issue 4), see the module docstring
            AngleNoise(phi_deg=0.1, theta_deg=0.0),
            SlideNoise(sd_mm=0.1),
            Quantisation(angle_step_deg=ADC_ANGLE_STEP_DEG, slide_step_mm=ADC_SLIDE_STEP_MM),
            Backlash(width_mm=0.1),
            JointPlay(phi_deg=0.25, theta_deg=0.0),
        ), "the paper's rigid 2D mock-up: angle and slide noise, ADC, rack backlash, DOF I "
           "play (calibrated with the protocol PAPER_MOCKUPS['paper-2d'])"),
        ErrorModel("paper-3d", (  # calibrated (issue 4), see the module docstring
            AngleNoise(phi_deg=0.1, theta_deg=0.1),
            SlideNoise(sd_mm=0.1),
            Quantisation(angle_step_deg=ADC_ANGLE_STEP_DEG, slide_step_mm=ADC_SLIDE_STEP_MM),
            Backlash(width_mm=0.1),
            JointPlay(phi_deg=0.5, theta_deg=0.5),
        ), "the paper's rigid 3D mock-up: angle and slide noise, ADC, rack backlash, "
           "rotational play of DOF I and II (calibrated with PAPER_MOCKUPS['paper-3d'])"),
        ErrorModel("field", (
            *WORN_DEVICE,
            ShoulderRhythm(random=True),
        ), "a worn device: sensor and mechanism errors, zero offsets, l_init error, soft "
           "tissue, and a shoulder that moves as published kinematics say (scapulohumeral "
           "rhythm: non-linear in elevation and plane, drawn per person)"),
        ErrorModel("field-real", (
            *WORN_DEVICE,
            ShoulderRhythm(random=True),
        ), "the same as field (its name before field took the moving shoulder)"),
        ErrorModel("field-linear", (
            *WORN_DEVICE,
            Migration(elevation_max_deg=180.0),
        ), "field with the earlier mock-up's linear COR migration (0.28 mm/deg superior, "
           "unclamped)"),
        ErrorModel("migration-real", (
            AngleNoise(phi_deg=0.2, theta_deg=0.2),
            SlideNoise(sd_mm=0.2),
            ShoulderRhythm(random=True),
        ), "white sensor noise and a shoulder that moves as published kinematics say: "
           "non-linear in elevation and plane, 0.3-0.8 mm/deg superior, drawn per person"),
        ErrorModel("migration-linear", (
            AngleNoise(phi_deg=0.2, theta_deg=0.2),
            SlideNoise(sd_mm=0.2),
            Migration(),
        ), "white sensor noise and the earlier mock-up's linear migration (0.28 mm/deg "
           "superior, clamped at 120 deg)"),
        ErrorModel("correlated", (
            AngleNoise(phi_deg=0.1, theta_deg=0.1),
            SlideNoise(sd_mm=0.1),
            CorrelatedNoise(phi_deg=0.3, theta_deg=0.3, dl_mm=0.3, tau_s=0.5),
        ), "time-correlated sensor noise: Gauss-Markov 0.3°/0.3 mm with 0.5 s correlation "
           "time on every reading, over 0.1°/0.1 mm white noise"),
        ErrorModel("sensor-drift", (
            AngleNoise(phi_deg=0.1, theta_deg=0.1),
            SlideNoise(sd_mm=0.1),
            CorrelatedNoise(phi_deg=0.0, theta_deg=0.3, dl_mm=0.0, tau_s=0.5),
        ), "one drifting angle sensor: Gauss-Markov 0.3° with 0.5 s correlation time on theta "
           "alone, over 0.1°/0.1 mm white noise (a potentiometer whose wiper drifts)"),
        ErrorModel("cuff-lag", (
            AngleNoise(phi_deg=0.2, theta_deg=0.2),
            SlideNoise(sd_mm=0.2),
            SlideLag(tau_ms=50.0),
        ), "white sensor noise and a compliant cuff: the slide follows the arm with a 50 ms "
           "first-order lag"),
        ErrorModel("daq-skew", (
            AngleNoise(phi_deg=0.2, theta_deg=0.2),
            SlideNoise(sd_mm=0.2),
            SlideDelay(delay_ms=50.0),
        ), "white sensor noise and a skewed slide channel: the slide is read 50 ms late (a "
           "pure delay; the fit's lag term is exact for a first-order lag only: --lag-form)"),
        ErrorModel("cuff-slip", (
            AngleNoise(phi_deg=0.2, theta_deg=0.2),
            SlideNoise(sd_mm=0.2),
            CuffSlip(step_mm=3.0, duration_s=2.0),
        ), "white sensor noise and one slip of the cuff: 3 mm further out for 2 s, at a random "
           "time"),
    )
}
"""Preset name → error model; each has a one-line ``description``."""

DEFAULT_ERRORS = "noise"


def error_model(errors: str | ErrorModel | ErrorSource) -> ErrorModel:
    """An error model from a preset name, a model (as is) or a single source.

    Raises:
        SimulationError: an unknown preset name or an object that is no error model.
    """
    if isinstance(errors, ErrorModel):
        return errors
    if isinstance(errors, ErrorSource):
        return ErrorModel(errors.kind, (errors,), f"{errors.kind} only")
    if isinstance(errors, str) and errors in ERROR_PRESETS:
        return ERROR_PRESETS[errors]
    raise SimulationError(f"unknown error model {errors!r}; presets are "
                          f"{', '.join(ERROR_PRESETS)}")
