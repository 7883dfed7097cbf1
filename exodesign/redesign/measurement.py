"""Measurement error in the loop: accommodation when the device is set from *estimated* CORs.

A wearer is adjusted to the best setting (on the notches, within the ranges) for the COR a
protocol *estimates*, ``ĥ = h + e`` with ``e ~ N(0, Σ)`` per shoulder (independent shoulders);
they count as accommodated when the misalignment that setting leaves at the *true* COR ``h``
(the worse shoulder) stays within the tolerance. ``Σ`` is an input (m², torso frame): a KCR
bound of a protocol (:func:`exodesign.cor.bounds.protocol_bound`), a fit's reported
covariance, or a plain guess; nothing here depends on how it was obtained.

Seeded Monte Carlo: ``draws`` estimates per wearer, ``e = Σ^½ z`` (the symmetric square root,
``z`` standard normal from ``numpy.random.default_rng(seed)``, shape (wearers, 2, 3) per draw),
the same errors for the same seed. The
accommodated fraction is the weighted mean over wearers of each one's share of draws within
the tolerance; misalignment statistics are over all (wearer, draw) pairs, weighted alike. With
``Σ = 0`` every draw is the true COR and the answer is exactly :meth:`Accommodator.evaluate`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from exodesign.exceptions import PopulationError
from exodesign.redesign.accommodation import TIE, Accommodator
from exodesign.redesign.ranges import Ranges, snap
from exodesign.typing import FloatArray


@dataclass(frozen=True, eq=False)
class MeasuredAccommodation:
    """Accommodation with the COR estimation error in the loop.

    Attributes:
        ranges: the ranges evaluated.
        tolerance: allowed misalignment, m.
        covariance: (2, 3, 3) COR estimation covariance per side (SIDES order), m².
        misalignment: (draws, m) worse-shoulder misalignment at the true CORs, m.
        probability: (m,) share of draws within the tolerance, per wearer.
        weight: (m,) per-wearer weights.
        seed: the seed of the draws.
    """

    ranges: Ranges
    tolerance: float
    covariance: FloatArray
    misalignment: FloatArray
    probability: FloatArray
    weight: FloatArray
    seed: int

    @property
    def fraction(self) -> float:
        """Expected weighted fraction of wearers accommodated."""
        return float(np.sum(self.weight * self.probability) / np.sum(self.weight))



def covariance_per_side(cov: npt.ArrayLike) -> FloatArray:
    """A (3, 3) covariance for both sides or (2, 3, 3) per side (m²), checked → (2, 3, 3).

    Raises:
        PopulationError: wrong shape, not finite, not symmetric or not positive semidefinite.
    """
    c = np.asarray(cov, dtype=float)
    if c.shape == (3, 3):
        c = np.stack([c, c])
    if c.shape != (2, 3, 3) or not np.all(np.isfinite(c)):
        raise PopulationError(f"COR covariance must be a finite (3, 3) or (2, 3, 3) array in m², "
                              f"got shape {c.shape}")
    scale = max(float(np.abs(c).max()), 1e-30)
    if np.abs(c - c.transpose(0, 2, 1)).max() > 1e-9 * scale:
        raise PopulationError("COR covariance must be symmetric")
    if np.linalg.eigvalsh(c).min() < -1e-9 * scale:
        raise PopulationError("COR covariance must be positive semidefinite")
    return c


def measured_accommodation(acc: Accommodator, cov: npt.ArrayLike, *,
                           ranges: Ranges | None = None, draws: int = 64,
                           seed: int = 0) -> MeasuredAccommodation:
    """Accommodation when each wearer is set from an estimate of their CORs.

    Args:
        acc: the population against the device.
        cov: COR estimation covariance, m², torso frame: (3, 3) for both sides or (2, 3, 3).
        ranges: the ranges (default: the device's; an on-body evaluation passes
            :func:`~exodesign.redesign.onbody.on_body_ranges`).
        draws: estimates per wearer (>= 1).
        seed: seed of the estimation errors.

    Raises:
        PopulationError: a bad covariance or number of draws.
    """
    if not (isinstance(draws, int) and draws >= 1):
        raise PopulationError(f"draws must be an integer >= 1, got {draws!r}")
    c = covariance_per_side(cov)
    r = snap(acc.kcf, ranges or acc.ranges())
    vals, vecs = np.linalg.eigh(c)
    # the symmetric square root Σ^½ (so that the draws do not depend on an eigenvector order)
    factor = np.einsum("sij,sj,skj->sik", vecs, np.sqrt(np.clip(vals, 0.0, None)), vecs)
    rng = np.random.default_rng(seed)
    true = acc.target + acc.kcf.origin0                              # (m, 2, 3) torso
    present = acc.present
    mis = np.empty((draws, acc.n))
    for k in range(draws):
        e = np.einsum("sij,msj->msi", factor, rng.standard_normal((acc.n, 2, 3)))
        _, q = acc.with_cors(true + e).best(r.lower, r.upper)
        d = np.linalg.norm(acc.origins(q) - true, axis=2)               # (m, 2), exact FK
        mis[k] = np.where(present, d, -np.inf).max(axis=1)
    inside = mis <= acc.tolerance + TIE
    return MeasuredAccommodation(ranges=r, tolerance=acc.tolerance, covariance=c,
                                 misalignment=mis, probability=inside.mean(axis=0),
                                 weight=acc.weight, seed=seed)
