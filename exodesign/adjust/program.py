r"""The continuous adjustment problem as a parametrised cvxpy program (DPP, solved by Clarabel).

Around a linearisation point ``q_lin`` (the current setting for a prismatic device, where the
model is exact; the current iterate of the sequential method otherwise) the KCF origin of side
``s`` is ``o_s + J_s Δ``, and with ``z = 1000 Δ`` (mm for sliders, mrad for rotary axes; the
program is posed in millimetres so that solver tolerances mean micrometres)

.. math::

    \min_z \; \operatorname{agg}_s \operatorname{agg}_k \; t_{s,k}
    \quad\text{s.t.}\quad \ell \le z \le u, \quad
    t_{s,k} \ge \| A_{s,k} z - m_{s,k} \|

with ``A_{s,k} = P_k J_s`` and ``m_{s,k} = 1000 P_k (h_k - o_s)`` (``P_k`` the projector on the
COR's observable directions). The ``expected`` variant replaces the norm by the mean of
``‖A z - m - L z_j‖`` over the fixed normal sample ``z_j`` of
:func:`~exodesign.adjust.uncertainty.normal_sample` (``L Lᵀ = P Σ_k P``, mm); the ``robust`` one
by the conditional value at risk of those distances at the confidence level,
``min_η η + Σ_j max(0, d_j − η) / ((1 − α) K)`` (a convex upper bound on their ``α`` quantile).
Partly observable CORs held fixed add ``H_{s,k} z = g_{s,k}`` (no motion along unobservable
directions).

The ``tiebreak`` stage keeps the objective within ``bound`` of its optimum and minimises the sum of
squared side values plus a tiny weighted ``‖z + z₀‖²`` (``z₀`` the change already made, for the
sequential method: the smallest total change wins; :mod:`~exodesign.adjust.objective`).

Parameters (``problem.param_dict``; all in mm / mm per milli-unit): ``lower``, ``upper`` (n,);
per side ``s`` and COR ``k``: ``A_s_k`` (3, n), ``m_s_k`` (3,); ``expected`` and ``robust``:
``L_s_k`` (3, 3); held CORs: ``H_s_k`` (3, n), ``g_s_k`` (3,); ``tiebreak``: ``bound`` (),
``reg`` (n,) and ``reg_offset`` (n,) (``reg ⊙ z₀``). The decision variable is
``problem.var_dict["z"]``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Literal

import cvxpy as cp
import numpy as np

from exodesign.adjust.objective import Objective
from exodesign.adjust.uncertainty import normal_sample
from exodesign.device import Side

Stage = Literal["primary", "tiebreak"]


def _cor_term(name: str, z: cp.Variable, n: int, objective: Objective,
              constraints: list[cp.Constraint]) -> cp.Expression:
    A = cp.Parameter((3, n), name=f"A_{name}")
    m = cp.Parameter(3, name=f"m_{name}")
    e = A @ z - m
    if objective.uncertainty == "nominal":
        return cp.norm(e, 2)
    L = cp.Parameter((3, 3), name=f"L_{name}")
    sample = normal_sample()
    k = sample.shape[0]
    spread = cp.reshape(e, (3, 1), order="C") @ np.ones((1, k)) - L @ sample.T
    d = cp.norm(spread, 2, axis=0)
    if objective.uncertainty == "expected":
        return cp.sum(d) / k
    eta = cp.Variable(name=f"eta_{name}")
    tail = cp.Variable(name=f"cvar_{name}", nonneg=True)  # epigraph: a known-sign value
    constraints.append(tail >= eta + cp.sum(cp.pos(d - eta)) / ((1.0 - objective.confidence) * k))
    return tail


def build_adjustment_problem(n_axes: int, n_cors: Mapping[Side, int], objective: Objective,
                             *, hold: bool = False, stage: Stage = "primary") -> cp.Problem:
    """Build the parametrised continuous adjustment problem (not solved).

    Args:
        n_axes: number of adjustment axes (entries of ``z``).
        n_cors: side → number of CORs of that side (sides absent or 0 are not in the problem).
        objective: aggregate (rms/mean/worst) and uncertainty (nominal/expected/robust).
        hold: add the equality constraints that hold partly observable CORs' unknown directions.
        stage: ``primary`` (minimise the objective) or ``tiebreak`` (see the module docstring).

    Returns:
        The DPP-compliant ``cvxpy.Problem``; set its parameters, then solve with Clarabel.
    """
    z = cp.Variable(n_axes, name="z")
    lower = cp.Parameter(n_axes, name="lower")
    upper = cp.Parameter(n_axes, name="upper")
    constraints: list[cp.Constraint] = [z >= lower, z <= upper]
    side_values = []
    for side, k in n_cors.items():
        if k <= 0:
            continue
        terms = []
        for i in range(k):
            name = f"{side}_{i}"
            terms.append(_cor_term(name, z, n_axes, objective, constraints))
            if hold:
                H = cp.Parameter((3, n_axes), name=f"H_{name}")
                g = cp.Parameter(3, name=f"g_{name}")
                constraints.append(H @ z == g)
        stacked = cp.hstack(terms) if len(terms) > 1 else terms[0]
        if len(terms) == 1:
            side_values.append(terms[0])
        elif objective.aggregate == "rms":
            side_values.append(cp.norm(stacked, 2) / np.sqrt(len(terms)))
        elif objective.aggregate == "mean":
            side_values.append(cp.sum(stacked) / len(terms))
        else:
            side_values.append(cp.max(stacked))
    if not side_values:
        raise ValueError("build_adjustment_problem: no COR in n_cors")
    sides = cp.hstack(side_values) if len(side_values) > 1 else side_values[0]
    if len(side_values) == 1:
        primary = side_values[0]
    elif objective.aggregate == "rms":
        primary = cp.norm(sides, 2) / np.sqrt(len(side_values))
    elif objective.aggregate == "mean":
        primary = cp.sum(sides) / len(side_values)
    else:
        primary = cp.max(sides)
    if stage == "primary":
        return cp.Problem(cp.Minimize(primary), constraints)
    bound = cp.Parameter(name="bound", nonneg=True)
    reg = cp.Parameter(n_axes, name="reg", nonneg=True)
    offset = cp.Parameter(n_axes, name="reg_offset")
    secondary = cp.sum_squares(sides) + cp.sum_squares(cp.multiply(reg, z) + offset)
    return cp.Problem(cp.Minimize(secondary), [*constraints, primary <= bound])
