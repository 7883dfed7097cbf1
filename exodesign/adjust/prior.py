r"""What was known before the trial: a prior on where the shoulder centre is.

A fitter does not put the device on blind: it is sized from body measurements (or centred on a
population's median wearer), so before any trial the shoulder centre is expected near the
KCF origin, within a spread the sizing method is known to achieve. A trial's fit on a moving
shoulder is uncertain by ±10 mm along the arm's mean direction (:mod:`exodesign.cor.migration`);
acting on it alone moves sliders for errors the sizing never had (on 50° spirals of ``field``
trials of wearers sized to 5 mm SD per axis, the plan from the fit alone left a mean 12.2 mm,
worse than not moving in 70.5 % of them, where not moving left 8.0 mm; from the fit combined
with the sizing, 6.5 mm: ``benchmarks/results/adjust_robust.md``).

:class:`CorPrior` states that knowledge: the centre is Gaussian about ``mean`` (default the KCF
origin of the setting the trial was measured at) with SDs ``sd`` per KCF axis. :func:`with_prior`
combines it with a COR estimate ``ĉ`` of covariance ``C`` (information ``J = C⁺`` on the
observable directions) into the posterior

.. math:: C_post = (J + P^{-1})^{-1}, \qquad c_post = C_post (J ĉ + P^{-1} m),

which the plans then use as the COR and its covariance. A direction the trial did not
determine is then known as well as the prior says. A COR without a covariance cannot be
combined and is refused.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from exodesign.adjust.cors import Cor
from exodesign.device import Side
from exodesign.exceptions import AdjustmentError
from exodesign.typing import FloatArray

MAX_PRIOR_SD = 0.2
"""Largest prior SD accepted, m (200 mm: beyond it a prior says nothing a slider could use)."""


@dataclass(frozen=True)
class CorPrior:
    """Where each shoulder centre was expected before the trial, in its KCF (SI).

    Attributes:
        sd: SD per KCF axis (3,) m, or one SD for all three; each in (0, 0.2] m.
        mean: side → the expected centre (3,) m in that side's KCF at the measured setting
            (default: the KCF origin, i.e. the device was set up to put it there).
    """

    sd: FloatArray | float
    mean: Mapping[Side, FloatArray] = field(default_factory=dict)

    def __post_init__(self) -> None:
        sd = np.broadcast_to(np.asarray(self.sd, dtype=float), (3,)).copy()
        if not (np.all(np.isfinite(sd)) and np.all(sd > 0) and np.all(sd <= MAX_PRIOR_SD)):
            raise AdjustmentError(f"prior: SDs must be positive and at most "
                                  f"{MAX_PRIOR_SD * 1e3:g} mm, got "
                                  f"{[round(float(v) * 1e3, 3) for v in sd]} mm")
        object.__setattr__(self, "sd", sd)
        means = {}
        for side, m in self.mean.items():
            v = np.asarray(m, dtype=float)
            if v.shape != (3,) or not np.all(np.isfinite(v)):
                raise AdjustmentError(f"prior: the {side} mean must be 3 finite numbers (m)")
            means[side] = v
        object.__setattr__(self, "mean", means)

    def mean_of(self, side: Side) -> FloatArray:
        """The expected centre of ``side`` (3,) m in its KCF."""
        return self.mean.get(side, np.zeros(3))

    def to_json(self) -> dict[str, object]:
        """``{sd_mm, mean_mm}`` (``mean_mm``: side → (3,), only the sides given)."""
        sd = np.asarray(self.sd, dtype=float)
        return {"sd_mm": [round(float(v) * 1e3, 6) for v in sd],
                "mean_mm": {s: [round(float(v) * 1e3, 6) for v in m]
                            for s, m in self.mean.items()}}


def with_prior(cor: Cor, prior: CorPrior, side: Side) -> Cor:
    """The posterior COR of ``cor`` under ``prior`` (module docstring).

    Raises:
        AdjustmentError: the COR has no covariance to combine with.
    """
    if cor.covariance is None:
        raise AdjustmentError(f"{cor.label}: a prior needs the COR's covariance (a fit, or "
                              f"--cor-mm with no covariance cannot be combined)")
    basis = np.eye(3) if cor.observable is None else cor.observable
    c_obs = basis.T @ cor.covariance @ basis
    info = basis @ np.linalg.pinv(c_obs, hermitian=True) @ basis.T
    p_inv = np.diag(1.0 / np.asarray(prior.sd, dtype=float) ** 2)
    post = np.linalg.inv(info + p_inv)
    post = 0.5 * (post + post.T)
    centre = post @ (info @ cor.position + p_inv @ prior.mean_of(side))
    return dataclasses.replace(cor, position=centre, covariance=post, observable=None)


def apply_prior(cors: Mapping[Side, Sequence[Cor]], prior: CorPrior
                ) -> dict[Side, tuple[Cor, ...]]:
    """Every COR of every side combined with the prior (:func:`with_prior`)."""
    return {s: tuple(with_prior(c, prior, s) for c in cs) for s, cs in cors.items()}
