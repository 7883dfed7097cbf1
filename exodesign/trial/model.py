"""The Trial: one arm's joint readings over time, with its metadata (SI inside)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from exodesign.device import SIDES, Side
from exodesign.exceptions import TrialError
from exodesign.typing import FloatArray

MAX_ZERO_SD = math.radians(10.0)
"""Largest sensor zero tolerance a trial may state, rad: its effect on the COR is taken to
first order, which a larger angle would not justify."""


SHOULDERS = ("human", "rigid")
"""What a trial's ``shoulder`` may state."""

@dataclass(frozen=True)
class Trial:
    """One trial of one arm: samples of ``(time, phi, theta, d_l)``.

    Attributes:
        side: ``right`` or ``left``.
        time: sample times, s, strictly increasing, shape (n,).
        phi: DOF I readings, rad, shape (n,).
        theta: DOF II readings, rad, shape (n,).
        d_l: DOF A (interface slide) readings, m, shape (n,).
        l_init: initial interface length used for this trial, m; ``None`` = the device's.
        setting: the adjustment setting during the trial (axis → SI value); ``None`` = centred.
        truth: ground truth kept beside simulated trials (e.g. ``cor_kcf`` (3,) m, ``radius``
            m); empty for measured trials. Never used by estimators.
        zero_sd: how well the angle sensors' zeros were known when the trial was recorded
            (the zero calibration's tolerance, an SD), rad; ``None`` = not stated. No trial
            can measure a zero offset; a fit takes this into the COR covariance
            (:attr:`~exodesign.cor.options.TrialFitOptions.zero_sd_deg`).
        shoulder: what turned the arm interface: ``"human"`` (a shoulder whose centre
            migrates with the arm), ``"rigid"`` (a mock-up with a fixed centre of rotation) or
            ``None`` (not stated: taken as human). A fit takes the migration's unknown rate
            or form into the COR covariance only for a human shoulder
            (:func:`~exodesign.cor.migration.migration_considered`).
    """

    side: Side
    time: FloatArray
    phi: FloatArray
    theta: FloatArray
    d_l: FloatArray
    l_init: float | None = None
    setting: Mapping[str, float] | None = None
    truth: Mapping[str, Any] = field(default_factory=dict)
    zero_sd: float | None = None
    shoulder: str | None = None

    def __post_init__(self) -> None:
        if self.side not in SIDES:
            raise TrialError(f"side must be 'right' or 'left', got {self.side!r}")
        arrays = {}
        for name in ("time", "phi", "theta", "d_l"):
            a = np.asarray(getattr(self, name), dtype=float).reshape(-1)
            if not np.all(np.isfinite(a)):
                raise TrialError(f"{name} has non-finite values", column=name)
            arrays[name] = a
            object.__setattr__(self, name, a)
        n = {k: v.size for k, v in arrays.items()}
        if len(set(n.values())) != 1:
            raise TrialError(f"time, phi, theta, d_l must have the same length, got {n}")
        if arrays["time"].size > 1 and np.any(np.diff(arrays["time"]) <= 0):
            i = int(np.argmax(np.diff(arrays["time"]) <= 0)) + 1
            raise TrialError(f"time must be strictly increasing (sample {i})", column="time_s")
        if self.l_init is not None and not (math.isfinite(self.l_init) and self.l_init > 0):
            raise TrialError(f"l_init must be a positive length, got {self.l_init!r}")
        if self.zero_sd is not None and not (
                isinstance(self.zero_sd, int | float) and not isinstance(self.zero_sd, bool)
                and 0 <= self.zero_sd <= MAX_ZERO_SD):
            top = math.degrees(MAX_ZERO_SD)
            raise TrialError(f"zero_sd must be an angle (rad) from 0 to that of {top:g}°, got "
                             f"{self.zero_sd!r}")
        if self.shoulder is not None and self.shoulder not in SHOULDERS:
            raise TrialError(f"shoulder must be one of {', '.join(SHOULDERS)}, got "
                             f"{self.shoulder!r}"[:200])

    @property
    def n_samples(self) -> int:
        """Number of samples."""
        return int(self.time.size)

    @property
    def readings(self) -> FloatArray:
        """Readings as an (n, 3) array of ``(phi, theta, d_l)``, rad, rad, m."""
        return np.stack([self.phi, self.theta, self.d_l], axis=1)
