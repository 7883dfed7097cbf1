"""A population study: accommodation now, who is stopped by what, the recommended redesign.

Accommodation is answered twice: with every axis free (``accommodated_fraction``) and with the
axes that need the device taken off left at the current, centred setting
(``accommodated_fraction_on_body``, :mod:`~exodesign.redesign.onbody`); the difference is the
share that needs doffing. Misalignment after adjustment (the worse shoulder's best) is given for
both plans as mean, median and 95th percentile.

:func:`run_study` is what ``exodesign study`` runs; :meth:`Study.summary` is its JSON (mm).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from exodesign.device import Device
from exodesign.exceptions import PopulationError, UnreachableTargetError
from exodesign.limits import check_study_subjects
from exodesign.population import Population
from exodesign.population.plausible import check_plausible
from exodesign.redesign.accommodation import TIE, Accommodation, Accommodator, fraction
from exodesign.redesign.confidence import SMALL_POPULATION, effective_n, wilson_interval
from exodesign.redesign.explore import GrowthCurves, ParetoFront, growth_curves, pareto_front
from exodesign.redesign.onbody import misalignment_stats, on_body_accommodation
from exodesign.redesign.optimise import Progress, RangeDesign, optimise_ranges
from exodesign.redesign.stops import BoundStops, bound_stops
from exodesign.typing import FloatArray

GROUP_COLUMN = "sex"



@dataclass(frozen=True, eq=False)
class Study:
    """Everything a population study found (SI inside).

    Attributes:
        device: the device studied.
        population: the population.
        accommodator: the population against the device.
        current: accommodation by the device's ranges.
        stops: per-bound statistics of the device's ranges.
        design: the recommended redesign.
        redesign: accommodation by the redesigned ranges.
        symmetric: whether mirrored axes were made to grow alike.
        on_body: accommodation with the off-body axes held at the current (centred) setting.
        on_body_redesign: the same for the redesigned ranges (held at their centre).
        curves: growth curves (when explored).
        front: Pareto front (when explored).
        warnings: things the user should know.
        target: the accommodation asked for (``design.target`` unless unreachable).
        best_reachable: when ``target`` cannot be reached, the most any ranges accommodate
            (the redesign then reaches that); ``None`` when it can.
    """

    device: Device
    population: Population
    accommodator: Accommodator
    current: Accommodation
    stops: BoundStops
    design: RangeDesign
    redesign: Accommodation
    symmetric: bool
    on_body: Accommodation
    on_body_redesign: Accommodation
    curves: GrowthCurves | None = None
    front: ParetoFront | None = None
    warnings: list[str] = field(default_factory=list)
    target: float | None = None
    best_reachable: float | None = None

    def groups(self) -> dict[str, dict[str, Any]]:
        """Accommodation per value of the population's ``sex`` column (if it has one)."""
        subj = self.accommodator.subjects
        if GROUP_COLUMN not in subj.attrs:
            return {}
        out = {}
        for value in sorted(set(subj.attrs[GROUP_COLUMN].tolist())):
            m = subj.attrs[GROUP_COLUMN] == value
            w = subj.weight[m]
            entry: dict[str, Any] = {"n_subjects": int(m.sum())}
            for key, acc in (("accommodated_fraction", self.current),
                             ("accommodated_fraction_on_body", self.on_body),
                             ("accommodated_fraction_redesign", self.redesign)):
                entry[key] = fraction(acc.accommodated[m], w)
                entry[f"{key}_ci95"] = list(wilson_interval(acc.accommodated[m], w))
            out[value] = entry
        return out

    def to_json(self) -> dict[str, Any]:
        """The ``exodesign study --json`` object (mm)."""
        subj = self.accommodator.subjects
        stops: dict[str, dict[str, Any]] = {}
        for s in self.stops.stops:
            stops.setdefault(s.axis, {})[s.bound] = {
                "n_stopped": s.n_stopped, "fraction_stopped": s.fraction_stopped,
                "beyond_median_mm": s.beyond_median * 1e3, "beyond_max_mm": s.beyond_max * 1e3,
                "n_freed_alone": s.n_freed_alone,
                "need_median_mm": s.need_median * 1e3, "need_max_mm": s.need_max * 1e3,
                "group": s.group, "n_freed_with_group": s.n_freed_with_group,
                "group_need_median_mm": s.group_need_median * 1e3,
            }
        d = self.design
        out: dict[str, Any] = {
            "population": {"source": self.population.source, "n_subjects": subj.n,
                           "n_shoulders": self.population.n_shoulders,
                           "n_bilateral": int(subj.present.all(axis=1).sum())},
            "device": self.device.name,
            "tolerance_mm": self.accommodator.tolerance * 1e3,
            "target": d.target if self.target is None else self.target,
            "target_reached": self.best_reachable is None,
            "best_reachable_fraction": self.best_reachable,
            "redesign_target": d.target,
            "accommodated_fraction": self.current.fraction,
            "n_accommodated": self.current.n_accommodated,
            "accommodated_fraction_on_body": self.on_body.fraction,
            "n_accommodated_on_body": self.on_body.n_accommodated,
            "needs_doffing_fraction": fraction(self.current.accommodated
                                               & ~self.on_body.accommodated, subj.weight),
            "on_body_axes": [a.name for a in self.device.axes if a.on_body],
            "held_on_body_mm": {a.name: round(a.to_display(float(v)), 6) + 0.0
                                for a, v in zip(self.device.axes, self.on_body.ranges.lower,
                                                strict=True) if not a.on_body},
            "units": {a.name: a.unit for a in self.device.axes},
            "current_ranges_mm": self.current.ranges.to_mm(self.device.axes),
            "ranges_mm": d.ranges.to_mm(self.device.axes),
            "accommodated_fraction_redesign": self.redesign.fraction,
            "n_accommodated_redesign": self.redesign.n_accommodated,
            "accommodated_fraction_on_body_redesign": self.on_body_redesign.fraction,
            "needs_doffing_fraction_redesign": fraction(
                self.redesign.accommodated & ~self.on_body_redesign.accommodated, subj.weight),
            "added_travel_mm": round(d.added_travel * 1e3, 6) + 0.0,
            "added_mm": d.added_mm(self.device.axes),
            "redesign": {"method": d.method, "optimal": d.optimal,
                         "weighted_added_travel_mm": round(d.cost * 1e3, 6) + 0.0,
                         "lower_bound_mm": round(d.lower_bound * 1e3, 6) + 0.0,
                         "axis_weights": dict(zip(d.ranges.names, d.axis_weights.tolist(),
                                                  strict=True)),
                         "symmetric": self.symmetric},
            "misalignment_mm": {"current": _stats(self.current.misalignment),
                                "redesign": _stats(self.redesign.misalignment)},
            "misalignment_after_mm": {
                "on_body": misalignment_stats(self.on_body),
                "full": misalignment_stats(self.current),
                "on_body_redesign": misalignment_stats(self.on_body_redesign),
                "full_redesign": misalignment_stats(self.redesign)},
            "stops": stops,
            "n_need_several_bounds": self.stops.n_need_several,
            "n_unreachable": self.stops.n_unreachable,
            "warnings": list(self.warnings),
        }
        w = subj.weight
        for key, acc in (("accommodated_fraction", self.current),
                         ("accommodated_fraction_on_body", self.on_body),
                         ("accommodated_fraction_redesign", self.redesign),
                         ("accommodated_fraction_on_body_redesign", self.on_body_redesign)):
            out[f"{key}_ci95"] = list(wilson_interval(acc.accommodated, w))
        out["confidence"] = {"method": "wilson", "level": 0.95,
                             "n_effective": effective_n(w)}
        groups = self.groups()
        if groups:
            out["by_sex"] = groups
        if self.front is not None:
            out["pareto_front"] = [{"added_travel_mm": round(x.cost * 1e3, 6) + 0.0,
                                    "accommodated_fraction": x.fraction,
                                    "ranges_mm": x.ranges.to_mm(self.device.axes)}
                                   for x in self.front.designs]
        return out


def _stats(v: FloatArray) -> dict[str, float]:
    mm = v * 1e3
    return {"median": float(np.median(mm)), "p95": float(np.percentile(mm, 95)),
            "max": float(mm.max())}


def run_study(device: Device, population: Population, tolerance: float = 0.010,
              target: float = 0.95, *, symmetric: bool = False,
              axis_weights: npt.ArrayLike | None = None, max_extension: float | None = None,
              time_limit: float = 60.0, explore: bool = False,
              setting: Mapping[str, float] | None = None,
              progress: Progress | None = None) -> Study:
    """Accommodation by the device, per-bound stops, and the least-travel redesign.

    Args:
        device: the device (prismatic adjustment axes).
        population: the shoulders.
        tolerance: allowed misalignment, m.
        target: accommodation the redesign must reach (weighted fraction of subjects).
        symmetric: grow mirrored right/left axes alike.
        axis_weights: cost per m of added travel per axis.
        max_extension: most a bound may grow, m.
        time_limit: seconds for each mixed-integer solve.
        explore: also compute growth curves and the Pareto front (for figures).
        setting: the current setting (axis → SI value) at which the axes that need the device
            taken off stay for the on-body answers; default centred (the redesign: the centre
            of its ranges).
        progress: called with (fraction done, what).
    """
    note = progress or (lambda _f, _m: None)
    check_study_subjects(population.n_subjects, population.source or "the population")
    warnings = check_plausible(population)
    if not device.is_bilateral:
        kept = population.select_sides(device.sides)
        dropped = population.n_shoulders - kept.n_shoulders
        if kept.n_shoulders == 0:
            raise PopulationError(f"{population.source or 'the population'}: no "
                                  f"{device.sides[0]} shoulder for the one-arm device "
                                  f"{device.name}")
        if dropped:
            warnings.append(f"the device has a {device.sides[0]} arm only: {dropped} shoulder "
                            f"row(s) of the other side left out")
        population = kept
    acc = Accommodator(device, population, tolerance)
    with acc.remembering():
        return _study(acc, device, population, target, symmetric, axis_weights,
                      max_extension, time_limit, explore, setting, note, warnings)


def _study(acc: Accommodator, device: Device, population: Population, target: float,
           symmetric: bool, axis_weights: npt.ArrayLike | None, max_extension: float | None,
           time_limit: float, explore: bool, setting: Mapping[str, float] | None,
           note: Progress, warnings: list[str]) -> Study:
    """:func:`run_study` after its checks (``acc`` remembering its evaluations)."""
    note(0.02, "accommodation")
    current = acc.evaluate()
    stops = bound_stops(acc)
    note(0.1, "redesign")
    span = 0.3 if explore else 0.9

    def sub(f: float, what: str) -> None:
        note(0.1 + span * f, what)

    best_reachable = None
    try:
        design = optimise_ranges(acc, target, axis_weights=axis_weights, symmetric=symmetric,
                                 max_extension=max_extension, time_limit=time_limit,
                                 progress=sub)
    except UnreachableTargetError as exc:
        # Still answer: today's accommodation, and the least travel that reaches the best
        # reachable fraction (a tiny positive target when nobody can be: the device as it is).
        best_reachable = exc.best_fraction
        warnings.append(f"{exc}; the redesign below reaches that best fraction instead")
        design = optimise_ranges(acc, max(best_reachable, 2 * TIE), axis_weights=axis_weights,
                                 symmetric=symmetric, max_extension=max_extension,
                                 time_limit=time_limit, progress=sub)
    one_sided = int((~acc.subjects.present.all(axis=1)).sum())
    if one_sided and device.is_bilateral:
        warnings.append(f"{one_sided} subject(s) have only one shoulder listed; they are "
                        f"judged on that side alone")
    if not design.optimal:
        warnings.append(f"the redesign ({design.method}) is not proven least-travel")
    n_eff = effective_n(acc.subjects.weight)
    if n_eff < SMALL_POPULATION:
        warnings.append(f"only {n_eff:.4g} (effective) subjects: every accommodated fraction "
                        f"is uncertain; see the 95 % Wilson intervals (*_ci95)")
    curves = front = None
    if explore:
        note(0.4, "growth curves")
        curves = growth_curves(acc)

        def sub2(f: float, what: str) -> None:
            note(0.45 + 0.55 * f, what)

        front = pareto_front(acc, axis_weights=axis_weights, symmetric=symmetric,
                             max_extension=max_extension, time_limit=time_limit,
                             progress=sub2)
    note(1.0, "done")
    return Study(device=device, population=population, accommodator=acc, current=current,
                 stops=stops, design=design, redesign=acc.evaluate(design.ranges),
                 symmetric=symmetric, on_body=on_body_accommodation(acc, setting=setting),
                 on_body_redesign=on_body_accommodation(acc, design.ranges, setting),
                 curves=curves, front=front, warnings=warnings, target=target,
                 best_reachable=best_reachable)
