"""What a plan leaves behind under the COR's uncertainty: the true misalignment's distribution.

A fit gives the COR ``ĥ`` with covariance ``Σ``; the true COR is ``ĥ + δ``, ``δ ~ N(0, Σ)``. After
a plan that puts the KCF origin at ``o`` the true misalignment is ``‖P (o − ĥ) − δ‖`` (``P`` the
projector on the observable directions, in which ``Σ`` lives). Its distribution has no closed
form (a generalised noncentral chi), so it is sampled: :data:`DRAWS` standard normal draws from
``numpy.random.default_rng(SEED)`` give the expected value and the central :data:`LEVEL` range
(2.5 % and 97.5 % points). A side with several CORs combines them per draw by the objective's
rule (independent draws per COR). The same draws serve every setting, so the difference between
"before" and "after" is not blurred by sampling noise (common random numbers): the share of
draws in which a plan's true misalignment is below not moving's is the probability that the
plan helps (``better``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from exodesign.adjust.objective import Objective
from exodesign.adjust.targets import SideTargets
from exodesign.device import Side
from exodesign.typing import FloatArray

DRAWS = 4000
"""Monte-Carlo draws of the COR error per prediction."""
SEED = 0
"""Seed of those draws (every prediction uses the same ones)."""
LEVEL = 0.95
"""Probability content of the reported range."""
_MOVED = 1e-12
"""Least KCF displacement (m) that counts as moving a side (``better`` is judged)."""


def _mm(v: float | None) -> float | None:
    return None if v is None else round(float(v) * 1e3, 6) + 0.0


@dataclass(frozen=True)
class Prediction:
    """One side's misalignment after a setting, m.

    Attributes:
        nominal: at the estimated COR (``‖P (o − ĥ)‖``, the side's CORs aggregated).
        expected: its expected true value under the covariance (``None``: no covariance).
        low: the 2.5 % point of the true value (``None``: no covariance).
        high: the 97.5 % point (``None``: no covariance).
        better: the probability that the true misalignment is below not moving's (``None``:
            no covariance, or a side the setting does not move).
    """

    nominal: float
    expected: float | None = None
    low: float | None = None
    high: float | None = None
    better: float | None = None

    @property
    def decisive(self) -> float:
        """What a comparison of settings uses: the expected value, else the nominal one."""
        return self.nominal if self.expected is None else self.expected

    def to_json(self) -> dict[str, Any]:
        """The JSON object (``null`` without covariance; ``p_better`` also for not moving).

        Keys: ``nominal_mm``, ``expected_mm``, ``low_95_mm``, ``high_95_mm``, ``p_better``.
        """
        return {"nominal_mm": _mm(self.nominal), "expected_mm": _mm(self.expected),
                "low_95_mm": _mm(self.low), "high_95_mm": _mm(self.high),
                "p_better": None if self.better is None else round(self.better, 4)}

    def text(self) -> str:
        """``expected 6.1 mm, 95 % range 2.0–11.3 mm`` (empty without covariance)."""
        if self.expected is None or self.low is None or self.high is None:
            return ""
        return (f"expected {self.expected * 1e3:.1f} mm, 95 % range {self.low * 1e3:.1f}–"
                f"{self.high * 1e3:.1f} mm")


def _factors(cov: FloatArray) -> FloatArray:
    """``L`` with ``L Lᵀ = Σ`` for each (k, 3, 3) covariance (eigen-decomposition: PSD-safe)."""
    w, u = np.linalg.eigh(cov)
    return np.asarray(u * np.sqrt(np.clip(w, 0.0, None))[:, None, :])


_DRAWN: dict[int, FloatArray] = {}


def _draws(k: int) -> FloatArray:
    """The (DRAWS, k, 3) standard normal draws (the same on every call)."""
    if k not in _DRAWN:
        _DRAWN[k] = np.random.default_rng(SEED).standard_normal((DRAWS, k, 3))
    return _DRAWN[k]


def side_draws(objective: Objective, origin: npt.ArrayLike, t: SideTargets) -> FloatArray | None:
    """The side's true misalignment for each draw (:data:`DRAWS`,), m; ``None`` without Σ."""
    if t.cov is None:
        return None
    o = np.asarray(origin, dtype=float)
    e = np.einsum("kij,kj->ki", t.proj, o[None, :] - t.h[0])
    z = _draws(t.n_cors)
    delta = np.einsum("kij,nkj->nki", _factors(t.cov), z)
    d = np.linalg.norm(e[None] - delta, axis=-1)
    return objective.reduce(d, axis=1)


def predict(objective: Objective, origins: Mapping[Side, npt.ArrayLike],
            targets: Mapping[Side, SideTargets],
            before: Mapping[Side, npt.ArrayLike] | None = None) -> dict[Side, Prediction]:
    """Each side's :class:`Prediction` with the KCF origins ``origins`` (torso frame, m).

    ``before``: the origins of not moving, against which ``better`` is judged (``None``: not
    judged).
    """
    nominal = Objective(objective.aggregate, "nominal")
    out: dict[Side, Prediction] = {}
    for s, t in targets.items():
        o = np.asarray(origins[s], dtype=float)
        value = float(nominal.side_value(nominal.cor_values(o[None], t))[0, 0])
        draws = side_draws(objective, o, t)
        if draws is None:
            out[s] = Prediction(value)
            continue
        lo, hi = np.quantile(draws, [(1 - LEVEL) / 2, (1 + LEVEL) / 2])
        better = None
        if before is not None and np.linalg.norm(o - np.asarray(before[s])) > _MOVED:
            stay = side_draws(objective, before[s], t)
            assert stay is not None
            better = float(np.mean(draws < stay))
        out[s] = Prediction(value, float(draws.mean()), float(lo), float(hi), better)
    return out
