"""Algebraic sphere (and circle) fits: Kasa, and the bias-corrected Hyper fit.

Both fit the algebraic sphere ``A |p|² + b·p + E = 0`` (centre ``-b / 2A``, radius
``sqrt(|b|² / 4A² - E / A)``) to points ``p_i`` in ``d`` dimensions (``d`` = 3 for spheres,
2 for circles in a plane):

- **Kasa** fixes ``A = 1`` and solves linear least squares
  ``|p_i|² = 2 c·p_i + (R² - |c|²)``. It is what a user of the seed paper would write, and is
  biased toward small radii when the points cover a small part of the sphere.
- **Hyper** minimises ``Aᵀ M A`` subject to ``Aᵀ T A = 1`` with ``M = ZᵀZ / n``
  (rows ``ζ_i = [|p_i|², p_iᵀ, 1]``) and ``T`` the expected second-order noise term of ``M``
  per unit noise variance (isotropic noise):
  ``T = N_T + d (ζ̄ e₁ᵀ + e₁ ζ̄ᵀ)``, ``N_T = mean(∇ζ ∇ζᵀ)`` the Taubin matrix. With this
  constraint the essential (``O(σ²)``, ``n``-independent) bias of the algebraic fit cancels; for
  ``d = 2`` it is Al-Sharadqah and Chernov's (2009) Hyper fit ``2 N_T - N_Pratt``.

Points are centred and scaled before fitting, so the fits are invariant to the frame's origin.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from exodesign.exceptions import FitError
from exodesign.typing import FloatArray

_EXACT_SV = 1e-8


class SphereEstimate(NamedTuple):
    """An algebraic estimate: ``centre`` (d,) in the points' frame and ``radius``, same unit."""

    centre: FloatArray
    radius: float


def _normalise(points: FloatArray) -> tuple[FloatArray, FloatArray, float]:
    P = np.asarray(points, dtype=float)
    if P.ndim != 2 or P.shape[0] < P.shape[1] + 1:
        raise FitError(f"need at least {P.shape[-1] + 1} points of dimension {P.shape[-1]}, "
                       f"got {P.shape[0] if P.ndim == 2 else P.size}")
    mean = P.mean(axis=0)
    X = P - mean
    scale = float(np.sqrt(np.mean(np.sum(X * X, axis=1))))
    if not np.isfinite(scale) or scale <= 0:
        raise FitError("all points coincide: no sphere can be fitted")
    return X / scale, mean, scale


def _from_algebraic(A: FloatArray, mean: FloatArray, scale: float, name: str) -> SphereEstimate:
    a, b, e = A[0], A[1:-1], A[-1]
    if abs(a) < 1e-12 * max(1.0, float(np.linalg.norm(b))):
        raise FitError(f"{name} fit: the points lie on a plane (or line), not a sphere")
    centre = -b / (2.0 * a)
    r2 = float(centre @ centre - e / a)
    if not np.isfinite(r2) or r2 <= 0:
        raise FitError(f"{name} fit: no real sphere fits the points")
    return SphereEstimate(mean + scale * centre, scale * float(np.sqrt(r2)))


def kasa(points: npt.ArrayLike) -> SphereEstimate:
    """Kasa's algebraic fit: linear least squares on ``|p|² = 2 c·p + k``.

    Args:
        points: (n, d) points, any length unit.

    Returns:
        Centre (d,) and radius in the points' unit.

    Raises:
        FitError: fewer than ``d + 1`` points, coincident or coplanar points.
    """
    X, mean, scale = _normalise(np.asarray(points, dtype=float))
    n, d = X.shape
    design = np.hstack([2.0 * X, np.ones((n, 1))])
    rhs = np.sum(X * X, axis=1)
    sol, _, rank, _ = np.linalg.lstsq(design, rhs, rcond=None)
    if rank < d + 1:
        raise FitError("Kasa fit: the points lie on a plane (or line), not a sphere")
    c = sol[:d]
    r2 = float(sol[d] + c @ c)
    if r2 <= 0:
        raise FitError("Kasa fit: no real sphere fits the points")
    return SphereEstimate(mean + scale * c, scale * float(np.sqrt(r2)))


def hyper_constraint(mean_zeta: FloatArray, d: int) -> FloatArray:
    """The Hyper constraint matrix ``T`` ((d+2, d+2)) for the mean row ``ζ̄`` of centred data."""
    T = np.zeros((d + 2, d + 2))
    T[0, 0] = 4.0 * mean_zeta[0]
    T[0, 1:d + 1] = T[1:d + 1, 0] = 2.0 * mean_zeta[1:d + 1]
    T[1:d + 1, 1:d + 1] = np.eye(d)
    e1 = np.zeros(d + 2)
    e1[0] = 1.0
    return T + d * (np.outer(mean_zeta, e1) + np.outer(e1, mean_zeta))


def hyper(points: npt.ArrayLike) -> SphereEstimate:
    """Hyper fit (essential-bias-free algebraic fit) of a sphere or circle.

    Args:
        points: (n, d) points, any length unit (d = 3 sphere, d = 2 circle).

    Returns:
        Centre (d,) and radius in the points' unit.

    Raises:
        FitError: too few, coincident or coplanar points.
    """
    X, mean, scale = _normalise(np.asarray(points, dtype=float))
    n, d = X.shape
    Z = np.hstack([np.sum(X * X, axis=1, keepdims=True), X, np.ones((n, 1))]) / np.sqrt(n)
    if n < d + 2:
        # Exactly d + 1 points: the sphere through them is Z's null vector (exact, no fit).
        _, s_full, Vt_full = np.linalg.svd(Z, full_matrices=True)
        if s_full[-1] <= _EXACT_SV * s_full[0]:
            raise FitError("Hyper fit: the points lie on a plane (or line), not a sphere")
        return _from_algebraic(Vt_full[-1], mean, scale, "Hyper")
    _, s, Vt = np.linalg.svd(Z, full_matrices=False)
    if s[-1] <= _EXACT_SV * s[0]:
        return _from_algebraic(Vt[-1], mean, scale, "Hyper")
    Y = Vt.T @ np.diag(s) @ Vt
    T = hyper_constraint(np.sqrt(n) * Z.mean(axis=0), d)
    K = Y @ np.linalg.solve(T, Y)
    K = 0.5 * (K + K.T)
    eta, B = np.linalg.eigh(K)
    positive = np.flatnonzero(eta > 0)
    if positive.size == 0:
        raise FitError("Hyper fit: no admissible solution")
    b = B[:, positive[np.argmin(eta[positive])]]
    A = Vt.T @ ((Vt @ b) / s)
    return _from_algebraic(A, mean, scale, "Hyper")


class PlaneFrame(NamedTuple):
    """A plane through ``origin`` spanned by the columns of ``basis`` (3, 2); ``normal`` (3,)."""

    origin: FloatArray
    basis: FloatArray
    normal: FloatArray


def best_plane(points: npt.ArrayLike) -> tuple[PlaneFrame, FloatArray]:
    """The least-squares plane of 3D points and the points' principal spreads (3,), descending."""
    P = np.asarray(points, dtype=float)
    origin = P.mean(axis=0)
    X = P - origin
    # Eigen-decomposition of the 3 x 3 scatter matrix: the same axes as an SVD of X, without
    # forming its (n, 3) left factor.
    w, V = np.linalg.eigh(X.T @ X)
    w, V = w[::-1], V[:, ::-1]
    spreads = np.sqrt(np.maximum(w, 0.0) / max(P.shape[0], 1))
    return PlaneFrame(origin, V[:, :2].copy(), V[:, 2].copy()), spreads


def circle_in_plane(points: npt.ArrayLike, method: str = "hyper") -> tuple[SphereEstimate,
                                                                             PlaneFrame]:
    """A circle fit in the points' best plane; the centre is returned in 3D, in that plane.

    Args:
        points: (n, 3) points.
        method: ``hyper`` or ``kasa`` for the in-plane fit.

    Returns:
        The circle (centre (3,) in the plane, radius) and the plane.
    """
    P = np.asarray(points, dtype=float)
    plane, _ = best_plane(P)
    uv = (P - plane.origin) @ plane.basis
    est = (hyper if method == "hyper" else kasa)(uv)
    return SphereEstimate(plane.origin + plane.basis @ est.centre, est.radius), plane
