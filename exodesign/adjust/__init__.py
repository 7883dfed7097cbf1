"""Best reachable adjustment settings, by constrained optimisation (cvxpy + Clarabel).

The human COR enters in the KCF at the current setting (that is what a fit gives: the
misalignment); the device's kinematics move it to the torso frame; the decision is the new
setting of every adjustment axis within its range, on its notches when stepped.

* :func:`recommend` — one person (one or both shoulders, one or several CORs per side): the
  on-body plan and the full plan, active bounds with the travel they would need, instructions.
* :func:`recommend_batch` — many shoulders at once, vectorised (populations, redesign).
* :func:`build_adjustment_problem` — the parametrised convex program itself.
"""

from exodesign.adjust.batch import BatchAdjustment, recommend_batch
from exodesign.adjust.cors import Cor, as_cors
from exodesign.adjust.objective import Objective
from exodesign.adjust.program import build_adjustment_problem
from exodesign.adjust.recommend import MIN_DOFF_GAIN, current_setting, recommend
from exodesign.adjust.result import Adjustment, Limit, Plan
from exodesign.adjust.uncertainty import confidence_scale, worst_case_distance

__all__ = [
    "MIN_DOFF_GAIN",
    "Adjustment",
    "BatchAdjustment",
    "Cor",
    "Limit",
    "Objective",
    "Plan",
    "as_cors",
    "build_adjustment_problem",
    "confidence_scale",
    "current_setting",
    "recommend",
    "recommend_batch",
    "worst_case_distance",
]
