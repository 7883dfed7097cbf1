r"""The COR's uncertainty in the adjustment: expected and worst-case misalignment.

A COR estimate ``c`` with covariance ``Σ`` (m²) leaves the true misalignment after an adjustment
uncertain: with ``e`` the nominal misalignment vector (torso frame) the true one is ``e - δ``,
``δ ~ N(0, Σ)``.

* **Expected** (root-mean-square) misalignment, exact for any distribution with that covariance:

  .. math:: \sqrt{E\|e - δ\|^2} = \sqrt{\|e\|^2 + \operatorname{tr} Σ}.

* **Worst case over the confidence ellipsoid** ``E = {δ : δᵀ Σ⁻¹ δ ≤ κ²}``, with
  ``κ² = χ²₃(level)`` (a 95 % region of a 3-D Gaussian has ``κ = 2.80``). In the principal axes of
  ``Σ`` (semi-axes ``a_i = κ √s_i``, ``y = Uᵀ e``) the S-lemma, which is exact for one ellipsoid,
  gives

  .. math:: \max_{δ ∈ E} \|e - δ\|^2 = \min_{μ > a_{max}^2} \; μ + \sum_i \frac{y_i^2 μ}{μ - a_i^2},

  a convex one-dimensional problem solved here by bisection on its derivative (vectorised), and,
  inside the convex program, the equivalent linear matrix inequality (El Ghaoui & Lebret 1997)

  .. math:: \begin{bmatrix} τ - λ & 0 & eᵀ \\ 0 & λ I & -Lᵀ \\ e & -L & τ I \end{bmatrix} ⪰ 0,
            \quad L = U \operatorname{diag}(a),

  which holds iff ``‖e - δ‖ ≤ τ`` for every ``δ ∈ E``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from exodesign.exceptions import AdjustmentError
from exodesign.typing import FloatArray

_BISECTIONS = 110


def confidence_scale(level: float) -> float:
    """``κ`` of the ``level`` confidence ellipsoid of a 3-D Gaussian: ``κ² = χ²₃⁻¹(level)``.

    Raises:
        AdjustmentError: ``level`` not strictly between 0 and 1.
    """
    if not (isinstance(level, int | float) and 0.0 < float(level) < 1.0):
        raise AdjustmentError(f"confidence level must be strictly between 0 and 1, got {level!r}")
    from scipy import stats  # 0.6 s to import: only the paths that need it pay

    return math.sqrt(float(stats.chi2.ppf(float(level), df=3)))


@dataclass(frozen=True)
class Ellipsoid:
    """A confidence ellipsoid ``{U diag(a) u : ‖u‖ ≤ 1}`` around a COR (torso frame, m).

    Attributes:
        axes: (3, 3) orthonormal principal directions (columns).
        semi: (3,) semi-axis lengths, m (``κ √eigenvalue``), ascending.
    """

    axes: FloatArray
    semi: FloatArray

    @classmethod
    def from_covariance(cls, covariance: npt.ArrayLike, kappa: float) -> Ellipsoid:
        """The ellipsoid ``δᵀ Σ⁻¹ δ ≤ κ²`` of a covariance ``Σ`` (3, 3) m²."""
        w, u = np.linalg.eigh(np.asarray(covariance, dtype=float))
        return cls(axes=u, semi=kappa * np.sqrt(np.clip(w, 0.0, None)))

    @property
    def factor(self) -> FloatArray:
        """``L = U diag(a)`` (3, 3): the ellipsoid is ``{L u : ‖u‖ ≤ 1}``."""
        return self.axes * self.semi


def expected_distance(e: npt.ArrayLike, trace: npt.ArrayLike) -> FloatArray:
    """Root-mean-square misalignment ``√(‖e‖² + tr Σ)`` for vectors ``e`` (..., 3) m."""
    ea = np.asarray(e, dtype=float)
    return np.sqrt(np.einsum("...i,...i->...", ea, ea) + np.asarray(trace, dtype=float))


def worst_case_distance(e: npt.ArrayLike, axes: npt.ArrayLike, semi: npt.ArrayLike) -> FloatArray:
    """``max ‖e - δ‖`` over the ellipsoid ``{U diag(a) u : ‖u‖ ≤ 1}``, exact (S-lemma).

    Args:
        e: nominal misalignment vectors (..., 3), m.
        axes: principal directions ``U`` (..., 3, 3) (columns), broadcast against ``e``.
        semi: semi-axes ``a`` (..., 3), m.

    Returns:
        (...) worst-case distances, m. The value is an upper bound for every iterate of the
        bisection and equals the maximum to floating-point accuracy.
    """
    ea = np.asarray(e, dtype=float)
    y = np.einsum("...ji,...j->...i", np.asarray(axes, dtype=float), ea)
    a2 = np.broadcast_to(np.asarray(semi, dtype=float) ** 2, y.shape)
    y2 = y * y
    top = a2.max(axis=-1)
    g2 = a2 * y2
    lo = top.copy()
    hi = top + np.sqrt(g2.sum(axis=-1))
    for _ in range(_BISECTIONS):
        mid = 0.5 * (lo + hi)
        gap = mid[..., None] - a2
        with np.errstate(divide="ignore", invalid="ignore"):
            slope = 1.0 - np.where(g2 > 0, g2 / (gap * gap), 0.0).sum(axis=-1)
        up = slope >= 0
        hi = np.where(up, mid, hi)
        lo = np.where(up, lo, mid)
    mu = hi[..., None]
    with np.errstate(divide="ignore", invalid="ignore"):
        terms = np.where(y2 > 0, y2 * mu / (mu - a2), 0.0)
    value2 = hi + terms.sum(axis=-1)
    flat = top <= 0.0
    value2 = np.where(flat, y2.sum(axis=-1), value2)
    return np.sqrt(value2)
