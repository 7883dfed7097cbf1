"""Trials made without the library's simulator: a held-out check of the COR fit's uncertainty.

Everything here is written apart from ``exodesign.simulate`` and ``exodesign.cor`` on purpose
(issue 20: data the estimator's code did not shape). The default device's closed form
(``docs/frames.md``: ``P = (l_init + d_l) u(phi, theta)``, right arm) turns a human arm
direction ``w(t)`` about a centre ``c(t)`` into readings, and the noise is added to them.

- Motions: ``lissajous`` (humeral elevation and plane of elevation swinging at incommensurate
  rates), ``sweep`` (one smooth elevation sweep in a slowly turning plane).
- Noise: white (``sd_deg``, ``sd_mm``) plus an optional AR(1) part (``ar_deg``, ``ar_mm``,
  ``ar_tau_s``) on every reading.
- Migration: an independent scapulohumeral-rhythm curve, :func:`rhythm_shift`: the
  glenohumeral centre's displacement as a function of elevation *and* plane, with slopes that
  steepen with elevation (no clamp), drawn per trial across the range issue 20 summarises from
  published thoracoscapular kinematics (superior 0.3–0.8, medial 0–0.4 mm/deg, an
  anterior–posterior part that changes sign between the frontal and sagittal planes).

Arm direction in the right KCF (X anterior, Y superior, Z lateral): elevation ``e`` from the
downward vertical in the plane ``p`` (0 frontal, 90° sagittal),
``w = (sin e sin p, −cos e, sin e cos p)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from exodesign.trial import Trial

L_INIT = 0.18
RADIUS = 0.18


@dataclass(frozen=True)
class Noise:
    """Reading noise: white SDs and an AR(1) part (deg, mm, s)."""

    sd_deg: float = 0.2
    sd_mm: float = 0.2
    ar_deg: float = 0.0
    ar_mm: float = 0.0
    ar_tau_s: float = 0.5


@dataclass(frozen=True)
class Rhythm:
    """Per-person migration: mean slopes over 40–140° (mm/deg) and how much they steepen.

    ``superior``, ``medial``: slopes at 90° of elevation; ``steepen``: the slope's relative
    change per 100° of elevation (0.6: 0.7× at 40°, 1.3× at 140°); ``ap_frontal``,
    ``ap_sagittal``: the posterior slope in the frontal and the sagittal plane.
    """

    superior: float
    medial: float
    ap_frontal: float
    ap_sagittal: float
    steepen: float

    @classmethod
    def draw(cls, rng: np.random.Generator) -> Rhythm:
        """One person from the literature ranges (uniform within them)."""
        return cls(superior=float(rng.uniform(0.3, 0.8)), medial=float(rng.uniform(0.0, 0.4)),
                   ap_frontal=float(rng.uniform(0.0, 0.3)),
                   ap_sagittal=float(rng.uniform(-0.3, 0.0)),
                   steepen=float(rng.uniform(0.3, 0.9)))


def rhythm_shift(rhythm: Rhythm, e_deg: np.ndarray, p_deg: np.ndarray) -> np.ndarray:
    """Centre displacement (n, 3) m in the right KCF from the arm at rest (elevation 0).

    Each slope is ``s (1 + steepen (e − 90)/100)``, integrated from 0 (closed form).
    """
    e = np.asarray(e_deg, dtype=float)
    k = rhythm.steepen / 100.0
    integral = e + k * ((e - 90.0) ** 2 - 90.0**2) / 2.0   # ∫0^e (1 + k (x − 90)) dx
    w = np.clip(np.asarray(p_deg, dtype=float) / 90.0, -1.0, 2.0)
    ap = rhythm.ap_frontal * (1 - w) + rhythm.ap_sagittal * w
    mm = np.stack([-ap * integral, rhythm.superior * integral,
                   -rhythm.medial * integral], axis=1)
    return mm * 1e-3


def motion(kind: str, n: int, rate_hz: float, span_deg: float) -> tuple[np.ndarray, ...]:
    """Time (s), elevation and plane (deg) of a motion centred at 90° elevation, 30° plane."""
    t = np.arange(n) / rate_hz
    T = t[-1] if n > 1 else 1.0
    if kind == "lissajous":
        e = 90.0 + span_deg * np.sin(2 * np.pi * 3.0 * t / T)
        p = 30.0 + span_deg * np.sin(2 * np.pi * 2.0 * t / T + 0.7)
    elif kind == "sweep":
        e = 90.0 + span_deg * np.sin(2 * np.pi * 2.5 * t / T)
        p = 30.0 + span_deg * (2 * t / T - 1.0)
    else:
        raise ValueError(kind)
    return t, e, p


def make_trial(rng: np.random.Generator, cor_m: np.ndarray, *, kind: str = "lissajous",
               n: int = 3000, rate_hz: float = 100.0, span_deg: float = 40.0,
               noise: Noise = Noise(), rhythm: Rhythm | None = None
               ) -> tuple[Trial, np.ndarray]:
    """A right-arm trial and its time-averaged true COR (m, KCF)."""
    t, e, p = motion(kind, n, rate_hz, span_deg)
    er, pr = np.radians(e), np.radians(p)
    w = np.stack([np.sin(er) * np.sin(pr), -np.cos(er), np.sin(er) * np.cos(pr)], axis=1)
    c = np.tile(np.asarray(cor_m, dtype=float), (n, 1))
    if rhythm is not None:
        s = rhythm_shift(rhythm, e, p)
        c = c + s - s.mean(axis=0)   # the given COR is the time average
    P = c + RADIUS * w
    dist = np.linalg.norm(P, axis=1)
    u = P / dist[:, None]
    phi = np.arcsin(np.clip(u[:, 1], -1, 1))
    theta = np.arctan2(u[:, 0], u[:, 2])
    dl = dist - L_INIT
    r = np.stack([phi, theta, dl], axis=1)
    white = np.array([math.radians(noise.sd_deg), math.radians(noise.sd_deg), noise.sd_mm * 1e-3])
    r = r + rng.standard_normal((n, 3)) * white
    if noise.ar_deg or noise.ar_mm:
        rho = math.exp(-1.0 / (rate_hz * noise.ar_tau_s))
        sd = np.array([math.radians(noise.ar_deg), math.radians(noise.ar_deg),
                       noise.ar_mm * 1e-3])
        x = np.empty((n, 3))
        x[0] = sd * rng.standard_normal(3)
        q = math.sqrt(1 - rho * rho) * sd
        for i in range(1, n):
            x[i] = rho * x[i - 1] + q * rng.standard_normal(3)
        r = r + x
    trial = Trial(time=t, phi=r[:, 0], theta=r[:, 1], d_l=r[:, 2], side="right", l_init=L_INIT,
                  shoulder="rigid" if rhythm is None else "human")
    return trial, c.mean(axis=0)
