"""Range redesign: accommodation of a population, range exploration, optimisation, export.

::

    from exodesign import Device
    from exodesign.population import ansur_population
    from exodesign.redesign import Accommodator, optimise_ranges, export_device

    acc = Accommodator(Device.default(), ansur_population(), tolerance=0.010)   # m
    acc.evaluate().fraction                         # accommodated by the current ranges
    design = optimise_ranges(acc, target=0.95)      # least added travel (exact MILP)
    export_device(Device.default(), design.ranges, "out/")   # URDF + spec
"""

from exodesign.device.affine import AffineKcf, Separable
from exodesign.redesign.accommodation import Accommodation, Accommodator
from exodesign.redesign.explore import GrowthCurves, ParetoFront, growth_curves, pareto_front
from exodesign.redesign.export import ExportedDevice, export_device
from exodesign.redesign.optimise import RangeDesign, cover_all, optimise_ranges
from exodesign.redesign.ranges import Ranges
from exodesign.redesign.stops import BoundStop, BoundStops, bound_stops
from exodesign.redesign.study import Study, run_study

__all__ = [
    "Accommodation",
    "Accommodator",
    "AffineKcf",
    "BoundStop",
    "BoundStops",
    "ExportedDevice",
    "GrowthCurves",
    "ParetoFront",
    "RangeDesign",
    "Ranges",
    "Separable",
    "Study",
    "bound_stops",
    "cover_all",
    "export_device",
    "growth_curves",
    "optimise_ranges",
    "pareto_front",
    "run_study",
]
