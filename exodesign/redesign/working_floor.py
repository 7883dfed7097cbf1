"""The working-range floor over a population: when no range helps and a passive DOF would.

A static alignment of a migrating shoulder leaves, over a working range ``LO``–``HI`` of arm
elevation, at least the floor ``‖m‖ (HI − LO) / √12`` (RMS; maximum ``‖m‖ (HI − LO) / 2``) of
:mod:`exodesign.adjust.working_range`, whatever the device's ranges. A population's CORs are
static (one centre per shoulder) and carry no migration rate, so each shoulder's rate is drawn
from the literature's ranges (issue 20, :data:`RATE_RANGES_MM_PER_DEG`, the same ranges whose
RMS :data:`~exodesign.cor.migration.RATE_RMS_MM_PER_DEG` gives), seeded. A person's floor is
that of the worse shoulder (accommodation asks for both). The share whose floor exceeds the
tolerance cannot be accommodated over that range by any range redesign: only a degree of
freedom that follows the centre (a passive slide) can.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from exodesign.adjust.working_range import WorkingRange, floor
from exodesign.population import Population
from exodesign.typing import FloatArray

RATE_RANGES_MM_PER_DEG = ((-0.3, 0.3), (0.3, 0.8), (0.0, 0.4))
"""Uniform ranges of the migration rate (mm/deg) along the KCF's x (anterior–posterior),
y (superior) and z (medial–lateral; its sign does not change the floor)."""
_PER_DEG = 180.0 / math.pi * 1e-3


@dataclass(frozen=True)
class PopulationFloor:
    """The floor per person over a working range (SI).

    Attributes:
        working: the working range.
        floor_rms: per subject, the worse shoulder's RMS floor, m (m,).
        floor_max: per subject, the worse shoulder's maximum floor, m (m,).
        nominal_rms: the RMS floor at the literature's nominal rate
            (:data:`~exodesign.cor.migration.NOMINAL_RATE_MM_PER_DEG` superior), m.
        exceeds: weighted share of subjects whose RMS floor exceeds the tolerance.
        exceeds_max: weighted share whose maximum floor exceeds it.
        tolerance: the tolerance, m.
        seed: the seed of the rate draws.
    """

    working: WorkingRange
    floor_rms: FloatArray
    floor_max: FloatArray
    nominal_rms: float
    exceeds: float
    exceeds_max: float
    tolerance: float
    seed: int

    def to_json(self) -> dict[str, Any]:
        """The ``study --json`` keys for the working range (mm)."""
        def stats(v: FloatArray) -> dict[str, float]:
            mm = np.asarray(v) * 1e3
            return {k: round(float(x), 6) + 0.0 for k, x in (
                ("mean", mm.mean()), ("p5", np.percentile(mm, 5)), ("p50", np.median(mm)),
                ("p95", np.percentile(mm, 95)), ("max", mm.max()))}

        return {
            "working_range_deg": self.working.to_deg(),
            "misalignment_floor_mm": stats(self.floor_rms),
            "misalignment_floor_max_mm": stats(self.floor_max),
            "nominal_floor_mm": round(self.nominal_rms * 1e3, 6) + 0.0,
            "floor_exceeds_tolerance_fraction": self.exceeds,
            "floor_max_exceeds_tolerance_fraction": self.exceeds_max,
            "rate_ranges_mm_per_deg": [list(r) for r in RATE_RANGES_MM_PER_DEG],
            "seed": self.seed,
        }


def draw_rates(n: int, seed: int) -> FloatArray:
    """``n`` migration rates (n, 3) m/rad drawn uniformly from :data:`RATE_RANGES_MM_PER_DEG`."""
    rng = np.random.default_rng(seed)
    lo = np.array([r[0] for r in RATE_RANGES_MM_PER_DEG])
    hi = np.array([r[1] for r in RATE_RANGES_MM_PER_DEG])
    return rng.uniform(lo, hi, size=(n, 3)) * _PER_DEG


def population_floor(population: Population, working: WorkingRange, tolerance: float,
                     seed: int = 0) -> PopulationFloor:
    """The floor of every subject of ``population`` over ``working`` (see the module)."""
    from exodesign.cor.migration import NOMINAL_RATE_MM_PER_DEG

    subj = population.subjects
    rates = draw_rates(subj.n * 2, seed).reshape(subj.n, 2, 3)
    rms, worst = floor(rates, working)
    rms = np.where(subj.present, rms, 0.0).max(axis=1)
    worst = np.where(subj.present, worst, 0.0).max(axis=1)
    nominal, _ = floor(np.array([0.0, NOMINAL_RATE_MM_PER_DEG * _PER_DEG, 0.0]), working)
    return PopulationFloor(working=working, floor_rms=rms, floor_max=worst,
                           nominal_rms=float(nominal), exceeds=subj.fraction(rms > tolerance),
                           exceeds_max=subj.fraction(worst > tolerance),
                           tolerance=float(tolerance), seed=int(seed))
