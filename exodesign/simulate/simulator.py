"""``simulate_trial``: a synthetic trial of one arm, with its ground truth.

The pipeline (SI inside):

1. the COR ``c`` in the arm's KCF at the given setting (or from the torso frame);
2. calibration-stage errors give the true ``l_init`` (the trial states the design value);
3. the start pose of the protocol fixes the contact point ``P0``, the radius ``r = |P0 - c|``
   and the start arm direction (:mod:`exodesign.simulate.shoulder`);
4. the protocol generates arm directions ``w(t)``; human-stage errors move ``c`` and ``r``;
   contact points ``P(t) = c(t) + r(t) w(t)``;
5. the closed chain: true readings from ``device.readings(side, P, l_init=true)`` — right for
   any device geometry (offset axes, an interface off the link axis);
6. mechanism- then sensor-stage errors turn true readings into measured ones.

Readings, true or measured, outside the device's reading limits raise
:class:`~exodesign.exceptions.SimulationError`; nothing is clipped.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from exodesign.device import SIDES, Side
from exodesign.exceptions import DeviceError, SimulationError
from exodesign.limits import BYTES_PER_SAMPLE, MAX_LENGTH_MM, check_memory
from exodesign.simulate.motion import ArmFrame
from exodesign.simulate.presets import DEFAULT_ERRORS, error_model
from exodesign.simulate.protocols import DEFAULT_PROTOCOL, Protocol, make_protocol
from exodesign.simulate.shoulder import StartPose
from exodesign.simulate.sources import ErrorModel, ErrorSource, HumanMotion, Readings
from exodesign.trial import Trial
from exodesign.typing import FloatArray

if TYPE_CHECKING:
    from exodesign.device import Device, Setting


DEFAULT_N_SAMPLES = 1000
DEFAULT_RATE_HZ = 100.0
_LIMIT_TOL = 1e-9


MIN_RATE_HZ = 1e-3
"""Slowest sampling rate simulated, Hz (one sample per 1000 s)."""
MAX_RATE_HZ = 1e6
"""Fastest sampling rate simulated, Hz: trial CSVs carry time to 1e-9 s."""

def _vector(value: npt.ArrayLike, what: str) -> FloatArray:
    v = np.asarray(value, dtype=float).reshape(-1)
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise SimulationError(f"{what} must be three finite numbers (m), got {value!r}")
    if np.any(np.abs(v) > MAX_LENGTH_MM * 1e-3):
        raise SimulationError(f"{what} {np.round(v * 1e3, 3).tolist()} mm is beyond "
                              f"±{MAX_LENGTH_MM:g} mm (1 km); a unit mistake?")
    return v


def _check_limits(device: Device, side: Side, r: Readings, time: FloatArray, who: str) -> None:
    limits = device.reading_limits(side)
    for name, values, key, scale, unit in (("phi", r.phi, "phi", 180 / math.pi, "deg"),
                                           ("theta", r.theta, "theta", 180 / math.pi, "deg"),
                                           ("d_l", r.d_l, "slide", 1e3, "mm")):
        lo, hi = limits[key]
        bad = (values < lo - _LIMIT_TOL) | (values > hi + _LIMIT_TOL)
        if bad.any():
            i = int(np.argmax(bad))
            raise SimulationError(
                f"{side} arm: {who} {name} = {values[i] * scale:.2f} {unit} at sample {i} "
                f"(t = {time[i]:.2f} s), outside the device's range [{lo * scale:.1f}, "
                f"{hi * scale:.1f}] {unit}; use a smaller half-angle, another start pose or a "
                f"smaller misalignment")


def simulate_trial(
    device: Device,
    side: Side,
    cor_kcf: npt.ArrayLike | None = None,
    *,
    cor_torso: npt.ArrayLike | None = None,
    protocol: str | Protocol = DEFAULT_PROTOCOL,
    errors: str | ErrorModel | ErrorSource = DEFAULT_ERRORS,
    seed: int = 0,
    n_samples: int = DEFAULT_N_SAMPLES,
    rate_hz: float = DEFAULT_RATE_HZ,
    setting: Setting | None = None,
    **options: Any,
) -> Trial:
    """Simulate one trial of one arm of ``device`` worn by a shoulder with a known COR.

    Args:
        device: the exoskeleton.
        side: ``right`` or ``left``.
        cor_kcf: the human COR in that side's KCF at ``setting`` (the misalignment), m (3,).
        cor_torso: alternatively, the COR in the torso frame, m (3,).
        protocol: a protocol name (see ``PROTOCOLS``) or a protocol object.
        errors: a preset name (see ``ERROR_PRESETS``), an error model or a single source.
        seed: the random seed (an integer >= 0); same seed, same trial.
        n_samples: number of samples (>= 5).
        rate_hz: sampling rate, Hz; sample ``k`` is at ``k / rate_hz`` s.
        setting: the adjustment setting during the trial (axis → SI); ``None`` = centred.
        **options: protocol parameters when ``protocol`` is a name (``half_angle_deg=30``).

    Returns:
        The trial: measured readings, ``l_init`` as stated (the design value), the setting, and
        ground truth (``truth``): ``cor_kcf_mm`` (at the start, zero elevation),
        ``cor_kcf_mean_mm`` (its mean over the trial: what a fit estimates under migration),
        ``cor_torso_mm``, ``radius_mm``,
        ``l_init_true_mm``, ``protocol``, ``protocol_params``, ``errors``, ``errors_params``,
        ``seed``, realised random values, protocol axes (``cone_axis_kcf``,
        ``plane_normal_kcf``) and, as arrays kept in memory only (see :func:`csv_truth`),
        ``contact_true_m`` (n, 3), ``phi_true_rad``, ``theta_true_rad``, ``dl_true_m``,
        ``cor_path_m`` (n, 3), ``radius_path_m``, ``segment`` and ``gamma_geom_deg`` (angle
        between the arm and the exo link).

    Raises:
        SimulationError: bad arguments, an unknown protocol or preset, or readings that
            would leave the device's reading limits.
        DeviceError: a setting outside the device's ranges.
    """
    if side not in SIDES:
        raise SimulationError(f"side must be 'right' or 'left', got {side!r}")
    if not device.has_side(side):
        raise SimulationError(f"{device.path}: the device has no {side} arm (it has "
                              f"{' and '.join(device.sides)} only)")
    if not isinstance(seed, int | np.integer) or isinstance(seed, bool) or seed < 0:
        raise SimulationError(f"seed must be an integer >= 0, got {seed!r}")
    if not isinstance(n_samples, int | np.integer) or isinstance(n_samples, bool) \
            or n_samples < 5:
        raise SimulationError(f"n_samples must be an integer >= 5, got {n_samples!r}")
    if not isinstance(rate_hz, int | float) or not math.isfinite(rate_hz) \
            or not MIN_RATE_HZ <= rate_hz <= MAX_RATE_HZ:
        raise SimulationError(f"rate_hz must be between {MIN_RATE_HZ:g} and {MAX_RATE_HZ:g} Hz, "
                              f"got {rate_hz!r}")
    check_memory(float(n_samples) * BYTES_PER_SAMPLE, f"a trial of {n_samples} samples")
    proto = make_protocol(protocol, **options)
    model = error_model(errors)
    full_setting = device.check_setting(setting)
    pose = device.kcf_pose(full_setting)[side]
    R, t = np.asarray(pose.rotation), np.asarray(pose.translation)
    if cor_kcf is not None and cor_torso is None:
        c = _vector(cor_kcf, "cor_kcf")
    elif cor_torso is not None and cor_kcf is None:
        c = R.T @ (_vector(cor_torso, "cor_torso") - t)
    else:
        raise SimulationError("give the COR either in the KCF (cor_kcf) or in the torso frame "
                              "(cor_torso), exactly one of them")

    streams = model.streams(int(seed))
    notes: dict[str, Any] = {}
    l_true = device.l_init
    for src, rng in streams:
        l_true = src.true_l_init(l_true, rng, notes)
    if not l_true > 0:
        raise SimulationError(f"the true l_init is {l_true * 1e3:.3f} mm: must be > 0")

    start = StartPose.at(device, side, math.radians(proto.start_phi_deg),
                         math.radians(proto.start_theta_deg), l_true)
    r = start.radius(c)
    frame = ArmFrame.from_tangents(start.point - c, start.d_phi, start.d_theta, start.phi_axis)
    n = int(n_samples)
    time = np.arange(n) / float(rate_hz)
    motion = proto.motion(np.arange(n) / (n - 1), frame)
    human = HumanMotion(time=time, directions=motion.directions, cor=np.tile(c, (n, 1)),
                        radius=np.full(n, r), torso_to_kcf=R.T, side=side, start=frame.start)
    for src, rng in streams:
        human = src.perturb_human(human, rng, notes)
    P = human.contact
    try:
        true = Readings(*device.readings(side, P, l_init=l_true, within_limits=False))
    except DeviceError as exc:
        raise SimulationError(f"protocol {proto.name!r}: {exc}") from exc
    _check_limits(device, side, true, time, f"protocol {proto.name!r} needs")
    measured = true
    for src, rng in streams:
        measured = src.perturb_readings(measured, time, rng, notes)
    _check_limits(device, side, measured, time, f"error model {model.name!r} pushes")

    _, J = device.contact_jacobian(side, true.phi, true.theta, true.d_l, l_init=l_true)
    link = J[:, :, 2] / np.linalg.norm(J[:, :, 2], axis=1, keepdims=True)
    arm = P - human.cor
    arm /= np.linalg.norm(arm, axis=1, keepdims=True)
    gamma_geom = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", arm, link), -1.0, 1.0)))

    truth: dict[str, Any] = {
        "cor_kcf_mm": (c * 1e3).tolist(),
        # With COR migration the COR moves during the trial; a fit estimates its mean.
        "cor_kcf_mean_mm": np.round(human.cor.mean(axis=0) * 1e3, 9).tolist(),
        "cor_torso_mm": np.round((R @ c + t) * 1e3, 9).tolist(),
        "radius_mm": r * 1e3,
        "l_init_true_mm": l_true * 1e3,
        "protocol": proto.name,
        "protocol_params": proto.params(),
        "errors": model.name,
        "errors_params": model.params(),
        "seed": int(seed),
        **proto.axes(frame),
        **notes,
        "contact_true_m": P,
        "phi_true_rad": true.phi,
        "theta_true_rad": true.theta,
        "dl_true_m": true.d_l,
        "cor_path_m": human.cor,
        "radius_path_m": human.radius,
        "segment": motion.segment,
        "gamma_geom_deg": gamma_geom,
    }
    stated = model.stated_zero_sd_deg()
    return Trial(side=side, time=time, phi=measured.phi, theta=measured.theta, d_l=measured.d_l,
                 l_init=device.l_init, setting=full_setting, truth=truth,
                 zero_sd=None if stated is None else math.radians(stated),
                 shoulder="human" if model.moves_centre() else "rigid")


def csv_truth(truth: Mapping[str, Any]) -> dict[str, Any]:
    """The ground truth without its per-sample arrays: what a trial CSV header carries."""
    return {k: v for k, v in truth.items() if not isinstance(v, np.ndarray)}
