"""Which directions of the COR a trial determines, decided from the information matrix.

The Fisher information of ``[c, R, κ]`` is ``F = Jᵀ J`` with ``J = ∂e/∂[c, R, κ]``
(normalised residuals). Eliminating the nuisance parameters ``(R, κ)`` leaves the centre's
information ``F_c = F_cc − F_co F_oo⁺ F_oc`` (a Schur complement, pseudo-inverse for exactly
confounded nuisances). A direction ``v`` (unit eigenvector of ``F_c`` with eigenvalue ``λ``) is
*observable* when its standard deviation ``sqrt(s² / λ)`` is at most ``max_sd`` and ``λ`` is not
numerically zero. Points in one plane or on one circle give ``λ = 0`` along the normal (the
centre slides along it while the radius compensates); a small range of motion gives a large SD.
An axis component ``c_j`` is determined exactly when ``e_j`` lies in the observable subspace.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from exodesign.typing import FloatArray

AXES = ("x", "y", "z")
REL_TOL = 1e-10
"""Eigenvalues below this fraction of the largest are numerically zero."""
AXIS_TOL = 0.02
"""An axis is observable when it is within this angle (rad) of the observable subspace."""


def schur_information(F: FloatArray, keep: npt.ArrayLike) -> FloatArray:
    """Information of the parameters ``keep`` with all others eliminated (profiled out)."""
    F = np.asarray(F, dtype=float)
    keep_idx = np.asarray(keep, dtype=int)
    rest = np.setdiff1d(np.arange(F.shape[0]), keep_idx)
    A = F[np.ix_(keep_idx, keep_idx)]
    if rest.size == 0:
        return A
    Bm = F[np.ix_(keep_idx, rest)]
    C = F[np.ix_(rest, rest)]
    return A - Bm @ np.linalg.pinv(C, rcond=1e-12, hermitian=True) @ Bm.T


class Observability(NamedTuple):
    """The centre's observable and unobservable directions.

    Attributes:
        basis: orthonormal observable directions (3, k), in the points' frame.
        null: orthonormal unobservable directions (3, 3 - k).
        sd: SD along each observable direction (k,), m.
        axes: per axis ``x, y, z``: whether that component is determined (3,) bool.
    """

    basis: FloatArray
    null: FloatArray
    sd: FloatArray
    axes: npt.NDArray[np.bool_]

    @property
    def full(self) -> bool:
        """All three directions observable."""
        return self.basis.shape[1] == 3

    def describe_null(self) -> str:
        """The unobservable directions in words, for a warning."""
        names = []
        for v in self.null.T:
            j = int(np.argmax(np.abs(v)))
            if abs(v[j]) > np.cos(AXIS_TOL):
                names.append(AXES[j])
            else:
                names.append("[" + ", ".join(f"{c:+.3f}" for c in v) + "]")
        return ", ".join(names)


def axes_in_subspace(basis: FloatArray, tol: float = AXIS_TOL) -> npt.NDArray[np.bool_]:
    """Whether each frame axis lies (within ``tol`` rad) in the span of ``basis`` (3, k)."""
    if basis.shape[1] == 0:
        return np.zeros(3, dtype=bool)
    proj = np.linalg.norm(basis.T @ np.eye(3), axis=0)
    return np.asarray(proj >= np.cos(tol))


def centre_observability(F: FloatArray, noise2: float, max_sd: float,
                         exclude: FloatArray | None = None) -> Observability:
    """Observable centre directions from the information ``F`` of ``[c (3), R, κ...]``.

    Args:
        F: information matrix of ``[c, R, κ]`` (normalised residuals).
        noise2: variance factor ``s²`` applied to ``F⁻¹`` for the SD test (use at least 1).
        max_sd: largest SD, m, of a direction still called observable.
        exclude: a unit direction known to be unobservable (the normal of points that are
            planar within their noise: the information there comes from noise alone).
    """
    Fc = schur_information(F, [0, 1, 2])
    Fc = 0.5 * (Fc + Fc.T)
    if exclude is not None:
        P = np.eye(3) - np.outer(exclude, exclude)
        Fc = P @ Fc @ P
    lam, V = np.linalg.eigh(Fc)
    top = max(float(lam[-1]), np.finfo(float).tiny)
    with np.errstate(divide="ignore", over="ignore"):
        sd = np.where(lam > 0, np.sqrt(noise2 / np.maximum(lam, np.finfo(float).tiny)), np.inf)
    ok = (lam > REL_TOL * top) & (sd <= max_sd)
    basis = V[:, ok]
    # Snap directions that are frame axes to within rounding, so masks come out clean.
    return Observability(basis, V[:, ~ok], sd[ok], axes_in_subspace(basis))


def restricted_covariance(F: FloatArray, B: FloatArray, noise2: float) -> FloatArray:
    """Covariance (3, 3) of the centre within the observable subspace ``B`` (3, k).

    ``F`` is the information of ``[c, R, κ]``; the result is ``s² B (Bᵀ F_c B)⁻¹ Bᵀ`` with
    ``F_c`` the profiled centre information: zero along unobservable directions.
    """
    if B.shape[1] == 0:
        return np.zeros((3, 3))
    Fc = schur_information(F, [0, 1, 2])
    Fz = B.T @ Fc @ B
    return noise2 * B @ np.linalg.pinv(0.5 * (Fz + Fz.T), rcond=1e-14, hermitian=True) @ B.T
