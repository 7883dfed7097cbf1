"""Gauss–Newton with backtracking for the sphere problem (:mod:`exodesign.cor.problem`).

Vectorised over points; the normal equations are small (``k + 1 + m`` unknowns) and solved by a
scaled symmetric eigen-decomposition, so directions the data cannot determine (an all-zero
calibration column, a confounded pair) get no step instead of a huge one. Robust losses are
applied by iterative reweighting (:mod:`exodesign.cor.losses`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from exodesign.cor.losses import LINEAR, Loss
from exodesign.cor.problem import Evaluation, Layout, PointModel, evaluate
from exodesign.typing import FloatArray

_RCOND = 1e-12
_HALVINGS = 12
_FLAT = 1e-12
"""A predicted relative cost decrease below this is converged (below it, rounding in the cost
sum decides whether a step is accepted: the parameters are then within about 1e-6 of their
standard deviations of the optimum)."""


@dataclass(frozen=True)
class Solution:
    """A converged (or stopped) solve.

    Attributes:
        x: parameters ``[z, R, κ]``.
        layout: the parameter layout.
        evaluation: residuals and derivatives at ``x``.
        weights: robust weights (n,) at ``x`` (ones for least squares).
        cost: objective value at ``x``.
        n_iter: Gauss–Newton iterations taken.
        converged: whether the step or cost change fell below tolerance.
    """

    x: FloatArray
    layout: Layout
    evaluation: Evaluation
    weights: FloatArray
    cost: float
    n_iter: int
    converged: bool


def lstsq_step(J: FloatArray, r: FloatArray) -> FloatArray:
    """The Gauss–Newton step ``-pinv(JᵀJ) Jᵀ r`` with column scaling and rank truncation."""
    H = J.T @ J
    g = J.T @ r
    scale = np.sqrt(np.diag(H))
    scale = np.where(scale > 0, scale, 1.0)
    Hs = H / np.outer(scale, scale)
    w, V = np.linalg.eigh(Hs)
    keep = w > _RCOND * max(float(w[-1]), np.finfo(float).tiny)
    step = V[:, keep] @ ((V[:, keep].T @ (g / scale)) / w[keep])
    return -step / scale


def reweight(model: PointModel, ev: Evaluation) -> Evaluation:
    """The evaluation with the weights ``σ_i`` recomputed at its own normals.

    The points are not re-evaluated.
    """
    sigma = np.sqrt(np.maximum(model.variances(ev.normals), np.finfo(float).tiny))
    ratio = ev.sigma / sigma
    return Evaluation(ev.d / sigma, ev.d, sigma, ev.normals, ev.points,
                      (ev.jac_full.T * ratio).T)


def solve(model: PointModel, layout: Layout, x0: FloatArray, *, loss: Loss = LINEAR,
          noise: float = 1.0, exact: bool = False, max_iter: int = 60, tol: float = 1e-11
          ) -> Solution:
    """Minimise the (robust) sum of squared Sampson residuals from ``x0``.

    Args:
        model: the point model.
        layout: the parameter layout (centre basis, number of calibration parameters).
        x0: start ``[z, R, κ]``.
        loss: robust loss (default: least squares).
        noise: SD of the normalised residuals the loss scale refers to.
        exact: evaluate point derivatives exactly at every iterate.
        max_iter: iteration limit.
        tol: relative tolerance on the step and on the cost decrease.

    Returns:
        The solution (``converged`` False when the iteration limit was reached).
    """
    x = np.asarray(x0, dtype=float).copy()
    ev = evaluate(model, layout, x, exact)
    cost = loss.cost(ev.e, noise)
    converged = False
    it = 0
    for it in range(1, max_iter + 1):  # noqa: B007
        if loss.name == "linear":
            J, r = ev.jac(layout), ev.e
        else:
            sw = np.sqrt(loss.weights(ev.e, noise))
            J, r = ev.jac(layout) * sw[:, None], ev.e * sw
        step = lstsq_step(J, r)
        Js = J @ step
        predicted = -float(r @ Js) - 0.5 * float(Js @ Js)
        if predicted <= _FLAT * max(cost, 1e-300) or not np.all(np.isfinite(step)):
            converged = True
            break
        t = 1.0
        accepted = False
        for _ in range(_HALVINGS):
            x_new = x + t * step
            ev_new = evaluate(model, layout, x_new, exact, ev.sigma)
            cost_new = loss.cost(ev_new.e, noise)
            if np.isfinite(cost_new) and cost_new <= cost:
                accepted = True
                break
            t *= 0.5
        if not accepted:
            converged = predicted <= 1e-6 * max(cost, 1e-300)
            break
        small_step = np.linalg.norm(t * step) <= tol * (1.0 + np.linalg.norm(x))
        x = x_new
        ev = reweight(model, ev_new)
        cost = loss.cost(ev.e, noise)
        if small_step:
            converged = True
            break
    return Solution(x, layout, ev, loss.weights(ev.e, noise), cost, it, converged)
