"""The sphere-fit problem shared by the geometric, sensor-space ML and robust estimators.

Parameters ``x = [z, R, κ]``: the centre ``c = c_ref + B z`` in an orthonormal basis ``B``
(3, k) of its observable directions (``B = I`` when all are), the radius ``R`` and calibration
parameters ``κ`` (m of them) on which the contact points depend. The residual of point ``i`` is
the gradient-weighted (Sampson) distance

    e_i = (|p_i(κ) - c| - R) / σ_i,        σ_i² = n_iᵀ S_i n_i,

with ``n_i`` the unit normal at the point and ``S_i`` its noise covariance. To first order it is
the Mahalanobis distance of the noisy point (or of the noisy readings, when
``S_i = J_i Σ J_iᵀ``) to the sphere, so minimising ``Σ e_i²`` is maximum likelihood for Gaussian
noise. The weights ``σ_i`` are evaluated at the current estimate and held fixed for the
derivatives:

    ∂e_i/∂z = -n_iᵀ B / σ_i,   ∂e_i/∂R = -1 / σ_i,   ∂e_i/∂κ_j = n_iᵀ ∂p_i/∂κ_j / σ_i.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from exodesign.typing import FloatArray

_TINY = float(np.finfo(float).tiny)


class PointModel(Protocol):
    """Contact points as a function of calibration parameters, and their noise."""

    @property
    def n_points(self) -> int:
        """Number of points."""
        ...

    @property
    def n_cal(self) -> int:
        """Number of calibration parameters ``κ``."""
        ...

    def points(self, kappa: FloatArray, exact: bool = False) -> tuple[FloatArray, FloatArray]:
        """Points (n, 3) m and ``∂p/∂κ`` (n, 3, m) at calibration ``κ``.

        With ``exact`` the derivative is evaluated at ``κ``; otherwise a model may reuse one
        evaluated at ``κ = 0`` (cheaper; the fit's fixed point is unchanged).
        """
        ...

    def variances(self, normals: FloatArray) -> FloatArray:
        """``σ_i² = n_iᵀ S_i n_i`` (n,), in the unit the residuals are normalised by (m²)."""
        ...


@dataclass(frozen=True)
class FixedPoints:
    """Measured points with no calibration parameters.

    Attributes:
        P: (n, 3) points, m.
        sigma: isotropic point noise SD, m (a scalar); ignored when ``cov`` is given.
        cov: optional point covariances, (3, 3) for all points or (n, 3, 3), m².
    """

    P: FloatArray
    sigma: float = 5e-4
    cov: FloatArray | None = None

    @property
    def n_points(self) -> int:
        """Number of points."""
        return int(self.P.shape[0])

    @property
    def n_cal(self) -> int:
        """No calibration parameters."""
        return 0

    def points(self, kappa: FloatArray, exact: bool = False) -> tuple[FloatArray, FloatArray]:
        """The fixed points and an empty derivative."""
        return self.P, np.zeros((self.P.shape[0], 3, 0))

    def variances(self, normals: FloatArray) -> FloatArray:
        """``σ²`` for isotropic noise, ``nᵀ S n`` otherwise."""
        if self.cov is None:
            return np.full(normals.shape[0], self.sigma**2)
        S = np.asarray(self.cov, dtype=float)
        if S.ndim == 2:
            return np.einsum("ni,ij,nj->n", normals, S, normals)
        return np.einsum("ni,nij,nj->n", normals, S, normals)


@dataclass(frozen=True)
class Layout:
    """How ``x`` maps to the model: ``c = c_ref + B z``, then ``R``, then ``κ`` (m).

    With ``fixed_radius`` set, ``R`` is that value and is not part of ``x``.
    """

    c_ref: FloatArray
    B: FloatArray
    n_cal: int
    fixed_radius: float | None = None

    @property
    def k(self) -> int:
        """Number of free centre coordinates."""
        return int(self.B.shape[1])

    @property
    def is_identity(self) -> bool:
        """Whether the centre basis is the frame's axes (``B = I``): ``x`` starts with ``c``."""
        return self.B.shape == (3, 3) and bool(np.array_equal(self.B, np.eye(3)))

    @property
    def n_r(self) -> int:
        """1 when the radius is a parameter, 0 when it is fixed."""
        return 0 if self.fixed_radius is not None else 1

    @property
    def size(self) -> int:
        """Length of ``x``."""
        return self.k + self.n_r + self.n_cal

    def centre(self, x: FloatArray) -> FloatArray:
        """The centre (3,) m of a parameter vector."""
        return self.c_ref + self.B @ x[: self.k]

    def radius(self, x: FloatArray) -> float:
        """The radius, m."""
        return float(x[self.k]) if self.fixed_radius is None else float(self.fixed_radius)

    def kappa(self, x: FloatArray) -> FloatArray:
        """The calibration parameters."""
        return x[self.k + self.n_r:]

    def pack(self, centre: FloatArray, radius: float, kappa: FloatArray) -> FloatArray:
        """A parameter vector for a centre (projected on the basis), radius and ``κ``."""
        z = self.B.T @ (np.asarray(centre, dtype=float) - self.c_ref)
        r = [radius] if self.fixed_radius is None else []
        return np.concatenate([z, r, np.asarray(kappa, dtype=float).reshape(-1)])


@dataclass(frozen=True)
class Evaluation:
    """Residuals and derivatives at one parameter vector.

    Attributes:
        e: normalised residuals (n,), dimensionless (``e_i`` above).
        d: geometric residuals ``|p_i - c| - R`` (n,), m.
        sigma: ``σ_i`` (n,), m.
        normals: unit normals (n, 3).
        points: contact points (n, 3), m.
        jac_full: ``∂e/∂[c, R, κ]`` (n, 4 + m), centre in the frame's axes.
    """

    e: FloatArray
    d: FloatArray
    sigma: FloatArray
    normals: FloatArray
    points: FloatArray
    jac_full: FloatArray

    def jac(self, layout: Layout) -> FloatArray:
        """``∂e/∂x`` (n, k + 1 + m) for the layout's centre basis (no radius column if fixed)."""
        if layout.fixed_radius is None and layout.is_identity:
            return self.jac_full
        Jc = self.jac_full[:, :3] @ layout.B
        rest = self.jac_full[:, 3:] if layout.fixed_radius is None else self.jac_full[:, 4:]
        return np.hstack([Jc, rest])


def evaluate(model: PointModel, layout: Layout, x: FloatArray, exact: bool = False,
             sigma: FloatArray | None = None) -> Evaluation:
    """Residuals and their Jacobian at ``x``.

    The weights ``σ_i`` come from the normals at ``x``, or are the given ``sigma`` (n,) m
    (the solver holds them fixed within one Gauss–Newton step).
    """
    c = layout.centre(x)
    R = layout.radius(x)
    P, dP = model.points(layout.kappa(x), exact=exact)
    # Work on (3, n) rows: row-wise arithmetic on contiguous arrays is several times faster
    # than on (n, 3) columns; the (n, 3) arrays returned are transposed views.
    Pt = np.ascontiguousarray(P.T)
    Dt = Pt - c[:, None]
    dist = np.sqrt(Dt[0] * Dt[0] + Dt[1] * Dt[1] + Dt[2] * Dt[2])
    dist = np.maximum(dist, _TINY)
    Nt = Dt / dist
    normals = Nt.T
    if sigma is None:
        sigma = np.sqrt(np.maximum(model.variances(normals), _TINY))
    d = dist - R
    inv = 1.0 / sigma
    m = dP.shape[2]
    jt = np.empty((4 + m, Pt.shape[1]))
    np.multiply(Nt, -inv, out=jt[:3])
    np.negative(inv, out=jt[3])
    if m:
        dPt = dP.transpose(2, 1, 0)  # (m, 3, n); contiguous when the model stores it so
        for j in range(m):
            a = dPt[j]
            np.multiply(Nt[0] * a[0] + Nt[1] * a[1] + Nt[2] * a[2], inv, out=jt[4 + j])
    return Evaluation(d * inv, d, sigma, normals, Pt.T, jt.T)
