"""Contact points of a trial's readings through the device chain, with self-calibration.

:class:`ReadingModel` is the point model of the sensor-space fit (:mod:`exodesign.cor.sensor_ml`):
readings ``(phi, theta, d_l)`` become contact points through the device chain, calibration
parameters (:mod:`exodesign.cor.selfcal`) correct the readings or move the centre (a COR
migration), and the sensor noise ``Σ`` propagates to each point's variance along its normal.
"""

from __future__ import annotations

import math

import numpy as np

from exodesign.cor.migration import form_regressor, migration_point_derivative, migration_regressor
from exodesign.cor.selfcal import CalParam, design
from exodesign.device import Device, Side
from exodesign.typing import FloatArray

DEFAULT_SIGMA_DEG = 0.2
"""Assumed SD of the angle sensors, degrees (the ``noise`` error model)."""
DEFAULT_SIGMA_MM = 0.2
"""Assumed SD of the slide sensor, mm (the ``noise`` error model)."""


def sensor_sigma(sigma_deg: float = DEFAULT_SIGMA_DEG, sigma_mm: float = DEFAULT_SIGMA_MM,
                 sigma_theta_deg: float | None = None) -> FloatArray:
    """Reading noise SDs ``(σ_φ, σ_θ, σ_d)`` in rad, rad, m."""
    th = sigma_deg if sigma_theta_deg is None else sigma_theta_deg
    return np.array([math.radians(sigma_deg), math.radians(th), sigma_mm * 1e-3])


class ReadingModel:
    """Contact points of a trial's readings through the device chain, with calibration.

    Args:
        device: the device.
        side: the arm.
        readings: (n, 3) ``phi, theta, d_l`` in rad, rad, m.
        l_init: initial interface length, m (``None`` = the device's).
        sigma: reading noise SDs (3,), rad, rad, m.
        params: calibration parameters ``κ`` (:mod:`exodesign.cor.selfcal`).
        true_dl: the slide path (n,) m a sphere fit predicts, for the slide backlash regressor
            (default: the detected directions of motion).
        slide_width: the backlash width, m, to build that regressor with (default: estimated
            from the path).
        migration_centre: the centre (3,) m the arm elevation of the migration regressor is
            measured from (:mod:`exodesign.cor.migration`; default: the KCF origin).
        time: sample times (n,) s, for the slide lag regressor (``None``: no lag column).
    """

    def __init__(self, device: Device, side: Side, readings: FloatArray, l_init: float | None,
                 sigma: FloatArray, params: tuple[CalParam, ...] = (),
                 true_dl: FloatArray | None = None, slide_width: float | None = None,
                 migration_centre: FloatArray | None = None, time: FloatArray | None = None,
                 _base: tuple[FloatArray, FloatArray, FloatArray, FloatArray] | None = None,
                 _cache: dict[str, FloatArray] | None = None,
                 _migration: FloatArray | None = None) -> None:
        self.device = device
        self.side = side
        self.readings = np.asarray(readings, dtype=float)
        self.l_init = l_init
        self.sigma = np.asarray(sigma, dtype=float)
        self.params = params
        self.time = None if time is None else np.asarray(time, dtype=float)
        r = self.readings
        if _base is None:
            p0, J0 = device.contact_jacobian(side, r[:, 0], r[:, 1], r[:, 2], l_init)
            _base = (p0, J0, np.ascontiguousarray(p0.T),
                     np.ascontiguousarray(J0.transpose(1, 2, 0)))
        self._base = _base
        self.p0, self.J0, self._p0t, self._Jt = _base
        self.true_dl = true_dl
        self._cache: dict[str, FloatArray] = _cache if _cache is not None else {}
        self.migration_centre = migration_centre
        self._migration = _migration
        self._forms: dict[str, FloatArray] = {}
        cols = []
        for p in params:
            if p.kind == "migration":
                cols.append(np.zeros((r.shape[0], 3)))
                continue
            if p.name not in self._cache:
                self._cache[p.name] = design((p,), r, self.sigma, true_dl,
                                             slide_width, self.time)[:, :, 0]
            cols.append(self._cache[p.name])
        self.D = np.stack(cols, axis=2) if cols else np.zeros((r.shape[0], 3, 0))
        # Each parameter moves one reading channel: dp/dκ_j = J[:, :, ch] D[:, ch, j]. Stored
        # as (m, 3, n) rows (fast arithmetic); dP0 is the (n, 3, m) view of it.
        self._dPt = np.empty((len(params), 3, r.shape[0]))
        for j, p in enumerate(params):
            if p.kind == "migration":
                self._dPt[j] = migration_point_derivative(self._regressor(p.form), p.axis)
            else:
                self._dPt[j] = self._Jt[:, p.channel] * self.D[:, p.channel, j]
        self.dP0 = self._dPt.transpose(2, 1, 0)
        # The slide is a prismatic joint: points are affine in d_l, so parameters that act on
        # the slide only move the points exactly linearly (no chain evaluation needed); the
        # migration moves them exactly linearly too.
        self.linear = all(p.channel == 2 or p.kind == "migration" for p in params)
        self._mig = [j for j, p in enumerate(params) if p.kind == "migration"]
        self._sig2 = self.sigma**2

    def with_params(self, params: tuple[CalParam, ...], true_dl: FloatArray | None = None,
                    slide_width: float | None = None,
                    migration_centre: FloatArray | None = None) -> ReadingModel:
        """The same trial with another set of calibration parameters (chain not re-evaluated).

        A new slide path ``true_dl`` (with the backlash width ``slide_width`` to use for its
        regressor, m) rebuilds the design; otherwise the columns are reused. A new
        ``migration_centre`` (m) re-derives the migration regressor; otherwise it is reused.
        """
        same = true_dl is None
        new_mig = migration_centre is not None
        return ReadingModel(self.device, self.side, self.readings, self.l_init, self.sigma,
                            params, self.true_dl if same else true_dl, slide_width,
                            migration_centre if new_mig else self.migration_centre,
                            self.time, _base=self._base, _cache=self._cache if same else None,
                            _migration=None if new_mig else self._migration)

    def shifted(self, shift: FloatArray) -> ReadingModel:
        """The same trial with every contact point moved by ``shift`` (n, 3), m.

        How a known part of the COR's migration is taken out of the points (moving the centre
        by ``m`` is the same as moving the point by ``−m``; :mod:`exodesign.cor.migration`).
        The readings, their Jacobians and the design columns are unchanged.
        """
        p0 = self.p0 + np.asarray(shift, dtype=float)
        base = (p0, self.J0, np.ascontiguousarray(p0.T), self._Jt)
        return ReadingModel(self.device, self.side, self.readings, self.l_init, self.sigma,
                            self.params, self.true_dl, None, self.migration_centre, self.time,
                            _base=base, _cache=self._cache)

    def _regressor(self, form: str) -> FloatArray:
        """The regressor (n,) a migration term of that form multiplies."""
        if form == "linear":
            return self.migration_g
        if form not in self._forms:  # one per form, however many axes use it
            self._forms[form] = form_regressor(self.p0, self.migration_centre, form,
                                               self.side)
        return self._forms[form]

    @property
    def migration_g(self) -> FloatArray:
        """The migration regressor ``e_i − ē`` (n,) rad (computed on first use)."""
        if self._migration is None:
            self._migration = migration_regressor(self.p0, self.migration_centre)
        return self._migration

    def predicted_slide_calibrated(self, centre: FloatArray, radius: float,
                                   kappa: FloatArray) -> FloatArray:
        """:meth:`predicted_slide` from the calibrated readings and points."""
        p, _ = self.points(kappa)
        diff = p - centre
        dist = np.linalg.norm(diff, axis=1)
        normals = diff / np.where(dist > 0, dist, 1.0)[:, None]
        rate = np.einsum("ni,ni->n", normals, self.J0[:, :, 2])
        rate = np.where(np.abs(rate) > 1e-6, rate, 1e-6)
        return self.corrected(kappa)[:, 2] - (dist - radius) / rate

    def predicted_slide(self, centre: FloatArray, radius: float) -> FloatArray:
        """The slide readings (n,) m that would put each point on the sphere.

        One Newton step along the slide from the measured ones: the slide's true path, as the
        angles say.
        """
        diff = self.p0 - centre
        dist = np.linalg.norm(diff, axis=1)
        normals = diff / np.where(dist > 0, dist, 1.0)[:, None]
        rate = np.einsum("ni,ni->n", normals, self.J0[:, :, 2])
        rate = np.where(np.abs(rate) > 1e-6, rate, 1e-6)
        return self.readings[:, 2] - (dist - radius) / rate

    @property
    def n_points(self) -> int:
        """Number of samples."""
        return int(self.readings.shape[0])

    @property
    def n_cal(self) -> int:
        """Number of calibration parameters."""
        return len(self.params)

    def corrected(self, kappa: FloatArray) -> FloatArray:
        """Readings after calibration (n, 3)."""
        return self.readings + self.D @ np.asarray(kappa, dtype=float)

    def points(self, kappa: FloatArray, exact: bool = False) -> tuple[FloatArray, FloatArray]:
        """Points (n, 3) at the corrected readings and ``∂p/∂κ`` (n, 3, m).

        Slide-only parameters are applied exactly as ``p0 + (∂p/∂κ) κ``; angle parameters go
        through the device chain.
        """
        if self.n_cal == 0 or not np.any(kappa):
            return self.p0, self.dP0
        if self.linear:
            pt = self._p0t.copy()
            for j, k in enumerate(np.asarray(kappa, dtype=float).tolist()):
                pt += k * self._dPt[j]
            return pt.T, self.dP0
        k = np.asarray(kappa, dtype=float)
        r = self.corrected(k)
        shift = sum((k[j] * self._dPt[j] for j in self._mig), np.zeros((3, r.shape[0]))).T
        if exact:
            p, J = self.device.contact_jacobian(self.side, r[:, 0], r[:, 1], r[:, 2], self.l_init)
            dP = self.dP0.copy()
            for j, par in enumerate(self.params):
                if par.kind != "migration":
                    dP[:, :, j] = J[:, :, par.channel] * self.D[:, par.channel, j][:, None]
            return p + shift, dP
        return self.device.contact_points(self.side, r[:, 0], r[:, 1], r[:, 2],
                                          self.l_init) + shift, self.dP0

    def variances(self, normals: FloatArray) -> FloatArray:
        """``σ_i² = Σ_k σ_k² (n_i · ∂p_i/∂r_k)²`` (n,), m²."""
        nt = np.ascontiguousarray(normals.T)
        Jt = self._Jt
        out = np.zeros(nt.shape[1])
        for k in range(3):
            a = nt[0] * Jt[0, k] + nt[1] * Jt[1, k] + nt[2] * Jt[2, k]
            out += self._sig2[k] * (a * a)
        return out
