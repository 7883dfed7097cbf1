r"""The COR's uncertainty in the adjustment: the true misalignment's distribution.

A COR estimate ``c`` with covariance ``Σ`` (m²) leaves the true misalignment after an adjustment
uncertain: with ``e`` the nominal misalignment vector (torso frame) the true one is ``‖e - δ‖``,
``δ ~ N(0, Σ)``. The plans of ``recommend`` use it through a fixed sample of ``δ``
(:func:`normal_sample`: :data:`SAMPLE_SIZE` scrambled Sobol points mapped to a standard normal,
seeded, the same for every call, so plans are reproducible and every solver sees one function):

* **expected**: the mean of ``‖e - L z_j‖`` over the sample (``L Lᵀ = Σ``): the expected true
  misalignment, which the ``expected`` plan minimises. (The root-mean-square
  ``√(‖e‖² + tr Σ)`` of :func:`expected_distance` differs from ``‖e‖`` by a constant and
  would choose the nominal plan.)
* **robust**: the ``confidence`` quantile of ``‖e - L z_j‖`` over the sample: the tail of the
  true misalignment (its 95th percentile by default), which the ``robust`` plan minimises on
  the notches; on continuous axes the convex program minimises the conditional value at risk
  at that level (the mean of the worst 5 %, a convex upper bound on the percentile; Rockafellar
  & Uryasev 2000) and the percentile is reported.

Also here, for reference and for callers who want a guarantee over a region:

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
SAMPLE_SIZE = 512
"""Draws of the COR error in the plans' objective (a power of two: a balanced Sobol set)."""
SAMPLE_SEED = 20261220
"""Seed of the scrambled Sobol sample."""
_SAMPLES: dict[int, FloatArray] = {}


def normal_sample(n: int = SAMPLE_SIZE) -> FloatArray:
    """``n`` (a power of two) standard normal 3-vectors (n, 3): seeded scrambled Sobol points."""
    if n not in _SAMPLES:
        from scipy import stats
        from scipy.stats import qmc

        u = qmc.Sobol(d=3, scramble=True, seed=SAMPLE_SEED).random_base2(int(math.log2(n)))
        _SAMPLES[n] = np.asarray(stats.norm.ppf(np.clip(u, 1e-12, 1 - 1e-12)), dtype=float)
    return _SAMPLES[n]


def covariance_factor(cov: npt.ArrayLike) -> FloatArray:
    """``L`` with ``L Lᵀ = Σ`` for (..., 3, 3) covariances (eigen-decomposition: PSD-safe)."""
    w, u = np.linalg.eigh(np.asarray(cov, dtype=float))
    return np.asarray(u * np.sqrt(np.clip(w, 0.0, None))[..., None, :])


def sampled_distances(e: npt.ArrayLike, factor: npt.ArrayLike, sample: FloatArray) -> FloatArray:
    """``‖e - L z_j‖`` for misalignments ``e`` (..., 3) m, ``L`` (..., 3, 3), draws (K, 3).

    Returns:
        (..., K) distances, m.
    """
    ea = np.asarray(e, dtype=float)
    delta = np.einsum("...ij,kj->...ki", np.asarray(factor, dtype=float), sample)
    return np.asarray(np.linalg.norm(ea[..., None, :] - delta, axis=-1))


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
