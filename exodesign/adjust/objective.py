r"""What "best" means: the misalignment objective shared by every solver of this package.

Per COR ``k`` of a side the value is the distance between the KCF origin ``o`` and the human COR
``h_k`` (observable part ``P_k`` only), in one of three senses:

* ``nominal``: ``‖P_k (o - h_k)‖``;
* ``expected``: the expected true misalignment ``E‖P_k (o - h_k) - δ‖``, ``δ ~ N(0, P Σ_k P)``;
* ``robust``: its ``confidence`` quantile (the 95th percentile by default): the tail of the
  true misalignment.

Both are means and quantiles over one fixed sample of ``δ``
(:func:`~exodesign.adjust.uncertainty.normal_sample`), so every setting and every solver sees
the same function.

A side's value aggregates its CORs (segment CORs, a migrating COR) and the objective aggregates the
sides, both by the same rule: ``rms`` (root-mean-square, the default), ``mean`` or ``worst``
(maximum). ``rms`` is the default because a mean of distances lets one shoulder be sacrificed for
the other (a gain of 1 mm on one side pays for a loss of 1 mm on the other, however large the
loss already is); the root-mean-square weighs each millimetre by the misalignment it adds to, and
``worst`` looks at the worse side only (the accommodation criterion of the redesign).

Settings that tie on the objective (within 1e-6 mm) are told apart by the smaller sum of squared
side values, then by the smaller change: every solver here applies that same rule, so answers
are unique and reproducible.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt

from exodesign.adjust.targets import SideTargets
from exodesign.adjust.uncertainty import (
    Ellipsoid,
    confidence_scale,
    covariance_factor,
    normal_sample,
    sampled_distances,
)
from exodesign.device import Device, Side
from exodesign.device.kinematics import kinematics
from exodesign.exceptions import AdjustmentError
from exodesign.typing import FloatArray

Aggregate = Literal["rms", "mean", "worst"]
Uncertainty = Literal["nominal", "expected", "robust"]

AGGREGATES = ("rms", "mean", "worst")
UNCERTAINTIES = ("nominal", "expected", "robust")
TIE_TOL = 1e-9
"""Objective values closer than this (m, i.e. 1e-6 mm) are a tie."""
TIE_BAND = 0.5 * TIE_TOL
"""How far above its optimum (m) a continuous search lets the objective go to break a tie."""
_NEAR2 = 1e-8  # m², (0.1 mm)²


@dataclass(frozen=True)
class Objective:
    """The adjustment objective.

    Attributes:
        aggregate: ``rms`` (root-mean-square), ``mean`` or ``worst`` over a side's CORs and
            over the sides.
        uncertainty: ``nominal``, ``expected`` (the expected true misalignment under the COR's
            covariance) or ``robust`` (its ``confidence`` quantile).
        confidence: the quantile ``robust`` minimises (0.95: the 95th percentile).
    """

    aggregate: Aggregate = "rms"
    uncertainty: Uncertainty = "nominal"
    confidence: float = 0.95

    def __post_init__(self) -> None:
        if self.aggregate not in AGGREGATES:
            raise AdjustmentError(f"objective must be rms, mean or worst, got "
                                  f"{self.aggregate!r}")
        if self.uncertainty not in UNCERTAINTIES:
            raise AdjustmentError(f"uncertainty must be nominal, expected or robust, got "
                                  f"{self.uncertainty!r}")
        if self.uncertainty == "robust":
            confidence_scale(self.confidence)

    @property
    def kappa(self) -> float:
        """Scale of the confidence ellipsoid (``robust``), ``√χ²₃(confidence)``."""
        return confidence_scale(self.confidence)

    def check(self, targets: Mapping[Side, SideTargets]) -> None:
        """Raise when the targets lack what this objective needs (a covariance per COR)."""
        if self.uncertainty == "nominal":
            return
        for t in targets.values():
            if t.cov is None:
                raise AdjustmentError(f"uncertainty={self.uncertainty!r} needs a covariance for "
                                      f"every COR; the {t.side} side has a COR without one")

    def ellipsoids(self, t: SideTargets) -> list[Ellipsoid]:
        """The confidence ellipsoid of each COR of a side (``robust``)."""
        assert t.cov is not None
        return [Ellipsoid.from_covariance(c, self.kappa) for c in t.cov]

    def cor_values(self, origins: npt.ArrayLike, t: SideTargets) -> FloatArray:
        """Per-COR values (n, k, m) for candidate KCF origins (m, 3) in the torso frame, m."""
        o = np.asarray(origins, dtype=float).reshape(-1, 3)
        if self.uncertainty == "nominal" and not t.partial:
            # ‖o - h‖² = ‖o‖² - 2 o·h + ‖h‖² (one matrix product for all pairs), about a common
            # reference point; pairs closer than 0.1 mm are recomputed directly (no cancellation).
            ref = o.mean(axis=0)
            oc = o - ref
            h = t.h.reshape(-1, 3) - ref
            d2 = (np.einsum("mi,mi->m", oc, oc)[None, :] - 2.0 * (h @ oc.T)
                  + np.einsum("ni,ni->n", h, h)[:, None])
            near = np.argwhere(d2 < _NEAR2)
            if near.size:
                diff = oc[near[:, 1]] - h[near[:, 0]]
                d2[near[:, 0], near[:, 1]] = np.einsum("ij,ij->i", diff, diff)
            return np.sqrt(np.clip(d2, 0.0, None)).reshape(t.h.shape[0], t.h.shape[1], -1)
        e = np.einsum("kij,nkmj->nkmi", t.proj, o[None, None, :, :] - t.h[:, :, None, :])
        if self.uncertainty == "nominal":
            return np.sqrt(np.einsum("...i,...i->...", e, e))
        assert t.cov is not None
        cov = np.einsum("kij,kjl,kml->kim", t.proj, t.cov, t.proj)
        d = sampled_distances(e, covariance_factor(cov)[None, :, None], normal_sample())
        if self.uncertainty == "expected":
            return np.asarray(d.mean(axis=-1))
        return np.asarray(np.quantile(d, self.confidence, axis=-1))

    def reduce(self, values: FloatArray, axis: int) -> FloatArray:
        """Aggregate ``values`` along ``axis`` by this objective's rule (rms, mean, worst)."""
        if self.aggregate == "rms":
            return np.asarray(np.sqrt(np.mean(values * values, axis=axis)))
        if self.aggregate == "mean":
            return np.asarray(values.mean(axis=axis))
        return np.asarray(values.max(axis=axis))

    def side_value(self, values: FloatArray) -> FloatArray:
        """A side's value from its per-COR values (..., k, m) → (..., m)."""
        return self.reduce(values, axis=-2)

    def combine(self, sides: Sequence[FloatArray]) -> FloatArray:
        """The objective from the sides' values (each broadcastable to one shape)."""
        return self.reduce(np.stack(np.broadcast_arrays(*sides)), axis=0)


def evaluate(objective: Objective, origins: Mapping[Side, npt.ArrayLike],
             targets: Mapping[Side, SideTargets]) -> tuple[float, dict[Side, float],
                                                            dict[Side, FloatArray]]:
    """Objective, side values and per-COR values for one setting's KCF origins (m).

    Args:
        objective: the objective.
        origins: side → (3,) KCF origin in the torso frame, m.
        targets: side → its targets (one shoulder).

    Returns:
        ``(objective value, {side: side value}, {side: (k,) per-COR values})``, m.
    """
    per_cor = {s: objective.cor_values(np.asarray(origins[s])[None], t)[0, :, 0]
               for s, t in targets.items()}
    side = {s: float(objective.side_value(v[:, None])[0]) for s, v in per_cor.items()}
    value = float(objective.combine([np.asarray(v) for v in side.values()]))
    return value, side, per_cor


def evaluate_setting(device: Device, objective: Objective, setting: Mapping[str, float],
                     targets: Mapping[Side, SideTargets]
                     ) -> tuple[float, dict[Side, float], dict[Side, FloatArray]]:
    """:func:`evaluate` at a setting (axis → SI value; the device's KCF origins by FK)."""
    q = np.array([setting[a.name] for a in device.axes])
    return evaluate(objective, kinematics(device).origins(q), targets)
