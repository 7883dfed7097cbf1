"""Segment-wise COR fits over angular windows of a trial, as the seed paper did.

The trial is cut into consecutive windows in which the link direction sweeps ``window_deg`` of
arc (path length on the unit sphere). Each window is fitted on its own; by default with the
radius and self-calibration of the whole-trial fit held fixed (the contact radius is one
physical length, and a short arc determines the centre far better when it is known; a COR
migration the whole-trial fit found is not held: each window's COR is the local one). The
aggregate is the mean of the segment CORs (the paper's average) and the spread their SD; a
window in which a direction of the COR is unobservable is skipped, with the reason.

A window's covariance includes what the shared radius and calibration bring: they are
estimates too, so their SDs (from the whole-trial fit) are propagated to first order,
``C_seg + S diag(σ²) Sᵀ`` with ``S = (NᵀN)⁻¹ Nᵀ ∂r/∂(R, κ)`` the sensitivity of the window's
centre (``N`` its points' normals, ``r`` their radial residuals).
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from exodesign.cor.fit import fit_trial
from exodesign.cor.result import CorFit
from exodesign.cor.selfcal import CATALOGUE, candidates
from exodesign.device import Device
from exodesign.exceptions import FitError
from exodesign.trial import Trial
from exodesign.typing import FloatArray


@dataclass(frozen=True)
class SegmentFits:
    """Per-window COR fits of one trial.

    Attributes:
        centres: CORs (k, 3) m of the windows that determine all three components.
        covariances: their covariances (k, 3, 3), m².
        windows: (start, stop) sample indices (stop exclusive) of those windows.
        fits: their :class:`CorFit` results.
        skipped: windows left out, as (start, stop, reason).
        overall: the whole-trial fit (its radius and calibration were shared, if asked).
    """

    centres: FloatArray
    covariances: FloatArray
    windows: tuple[tuple[int, int], ...]
    fits: tuple[CorFit, ...]
    skipped: tuple[tuple[int, int, str], ...]
    overall: CorFit

    @property
    def n_segments(self) -> int:
        """Number of usable segments."""
        return int(self.centres.shape[0])

    @property
    def aggregate(self) -> FloatArray:
        """Mean of the segment CORs (3,), m.

        Raises:
            FitError: no usable segment.
        """
        if self.n_segments == 0:
            raise FitError("no segment determined the COR: use a larger window_deg")
        return self.centres.mean(axis=0)

    @property
    def spread(self) -> FloatArray:
        """SD of the segment CORs per axis (3,), m (zeros for a single segment)."""
        if self.n_segments < 2:
            return np.zeros(3)
        return self.centres.std(axis=0, ddof=1)

    @property
    def rms_spread(self) -> float:
        """RMS distance of the segment CORs from their mean, m."""
        if self.n_segments < 2:
            return 0.0
        d = self.centres - self.aggregate
        return float(np.sqrt(np.mean(np.sum(d * d, axis=1))))

    def to_json(self) -> dict[str, Any]:
        """Segment CORs and their summary, mm."""
        return {
            "segment_cors_mm": (self.centres * 1e3).round(9).tolist(),
            "segment_windows": [list(w) for w in self.windows],
            "aggregate_cor_mm": (self.aggregate * 1e3).round(9).tolist()
            if self.n_segments else None,
            "segment_spread_mm": (self.spread * 1e3).round(9).tolist(),
            "segments_skipped": [{"start": a, "stop": b, "reason": r}
                                 for a, b, r in self.skipped],
        }


def angular_windows(trial: Trial, device: Device, window_deg: float,
                    min_samples: int = 20) -> list[tuple[int, int]]:
    """Consecutive sample windows in each of which the link sweeps ``window_deg`` of arc."""
    r = trial.readings
    p = device.contact_points(trial.side, r[:, 0], r[:, 1], r[:, 2], trial.l_init)
    u = p / np.linalg.norm(p, axis=1)[:, None]
    step = np.arccos(np.clip(np.einsum("ij,ij->i", u[1:], u[:-1]), -1.0, 1.0))
    path = np.concatenate([[0.0], np.cumsum(step)])
    width = math.radians(window_deg)
    edges = [0]
    while True:
        nxt = int(np.searchsorted(path, path[edges[-1]] + width))
        if nxt >= len(path):
            break
        edges.append(nxt)
    edges.append(len(path))
    windows = list(itertools.pairwise(edges))
    if len(windows) > 1 and windows[-1][1] - windows[-1][0] < min_samples:
        windows.pop()
        windows[-1] = (windows[-1][0], len(path))
    return windows


def fit_segments(trial: Trial, device: Device | None = None, *, window_deg: float = 45.0,
                 method: str | None = None, shared_radius: bool = True,
                 min_samples: int = 20, **options: Any) -> SegmentFits:
    """Fit the COR over angular windows of a trial.

    Args:
        trial: the trial.
        device: the device (default: the packaged one).
        window_deg: arc the link sweeps per window, degrees.
        method: estimator (default: :func:`~exodesign.cor.fit_trial`'s default).
        shared_radius: hold the whole-trial radius and calibration fixed in every window.
        min_samples: windows with fewer samples are skipped.
        **options: passed to :func:`~exodesign.cor.fit_trial`.

    Raises:
        FitError: a non-positive window, or a whole-trial fit that fails.
    """
    if not (math.isfinite(window_deg) and window_deg > 0):
        raise FitError(f"window_deg must be a positive number of degrees, got {window_deg!r}")
    dev = device if device is not None else Device.default()
    overall = fit_trial(trial, dev, method=method, **options)
    seg_opts = dict(options)
    if shared_radius and overall.fully_observable and (method or "ml") in ("ml", "robust"):
        seg_opts["start_centre"] = overall.centre
    if shared_radius:
        seg_opts["fixed_radius"] = overall.radius
        if overall.calibration and (method or "ml") in ("ml", "robust"):
            # Sensor and mechanism calibration is shared; a COR migration is not: the windows'
            # CORs are the local ones, which is what shows (and adjusts for) the migration.
            seg_opts["fixed_calibration"] = {n: v for n, v in overall.calibration.items()
                                             if CATALOGUE[n].kind != "migration"}
        seg_opts.pop("calibrate", None)
        if not seg_opts.get("fixed_calibration"):
            seg_opts.pop("fixed_calibration", None)
            seg_opts["calibrate"] = tuple(p.name for p in candidates(options.get("calibrate"))
                                          if p.kind != "migration")
    centres, covs, windows, fits, skipped = [], [], [], [], []
    for a, b in angular_windows(trial, dev, window_deg, min_samples):
        if b - a < min_samples:
            skipped.append((a, b, f"only {b - a} samples"))
            continue
        part = Trial(side=trial.side, time=trial.time[a:b], phi=trial.phi[a:b],
                     theta=trial.theta[a:b], d_l=trial.d_l[a:b], l_init=trial.l_init,
                     setting=trial.setting, zero_sd=trial.zero_sd, shoulder=trial.shoulder)
        try:
            fit = fit_trial(part, dev, method=method, **seg_opts)
        except FitError as exc:
            skipped.append((a, b, str(exc)))
            continue
        if not fit.fully_observable:
            skipped.append((a, b, "COR not fully observable in this window"))
            continue
        cov = fit.covariance
        if shared_radius:
            cov = cov + shared_covariance(fit, part, dev, overall, seg_opts)
        centres.append(fit.centre)
        covs.append(cov)
        windows.append((a, b))
        fits.append(fit)
    return SegmentFits(np.array(centres).reshape(-1, 3), np.array(covs).reshape(-1, 3, 3),
                       tuple(windows), tuple(fits), tuple(skipped), overall)


def _kept(part: Trial, fit: CorFit) -> Trial:
    """The samples of ``part`` its fit kept (without the time blocks it left out as outlying)."""
    spans = fit.quality.rejected_spans if fit.quality is not None else ()
    if not spans:
        return part
    keep = np.ones(part.n_samples, dtype=bool)
    for a, b in spans:
        keep &= ~((part.time >= a) & (part.time <= b))
    kept = dataclasses.replace(part, time=part.time[keep], phi=part.phi[keep],
                               theta=part.theta[keep], d_l=part.d_l[keep], truth={})
    if kept.n_samples != fit.points.shape[0]:
        raise FitError(f"a window's fit kept {fit.points.shape[0]} samples but its left-out "
                       f"spans leave {kept.n_samples}: sample times are not unique and "
                       f"increasing")
    return kept


def shared_covariance(fit: CorFit, part: Trial, device: Device, overall: CorFit,
                      seg_opts: dict[str, Any]) -> FloatArray:
    """Covariance (3, 3), m², a window's centre gets from the shared radius and calibration.

    First order: ``S diag(σ²) Sᵀ`` with ``S = (NᵀN)⁻¹ Nᵀ D`` (``∂c/∂(R, κ)``), ``N`` the unit
    normals (n, 3) at the window's points and ``D`` (n, m) the derivatives of the radial residuals
    ``|p_i − c| − R`` with respect to the radius (−1) and each shared calibration parameter
    (``n_iᵀ ∂p_i/∂κ_j``); ``σ`` the whole-trial fit's SDs.
    """
    diff = fit.points - fit.centre
    N = diff / np.linalg.norm(diff, axis=1)[:, None]
    cols: list[FloatArray] = []
    sds: list[float] = []
    if math.isfinite(overall.radius_sd):
        cols.append(-np.ones(N.shape[0]))
        sds.append(overall.radius_sd)
    fixed = seg_opts.get("fixed_calibration") or {}
    if fixed:
        from exodesign.cor.sensor_ml import ReadingModel, sensor_sigma

        params = candidates(tuple(fixed))
        kept = _kept(part, fit)
        model = ReadingModel(device, kept.side, kept.readings, kept.l_init, sensor_sigma(),
                             params)
        for j, p in enumerate(params):
            sd = overall.calibration_sd.get(p.name, math.nan)
            if math.isfinite(sd):
                cols.append(np.einsum("ni,ni->n", N, model.dP0[:, :, j]))
                sds.append(sd)
    if not cols:
        return np.zeros((3, 3))
    D = np.column_stack(cols)
    S = np.linalg.lstsq(N.T @ N, N.T @ D, rcond=1e-12)[0]
    return (S * np.asarray(sds) ** 2) @ S.T
