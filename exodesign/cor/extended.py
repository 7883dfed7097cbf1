"""Terms the fit does not estimate, evaluated at its solution: the extended model.

:func:`extended_evaluation` evaluates the fitted model with extra error terms appended (at
zero) at a fit's solution; the screening of candidate terms
(:mod:`exodesign.cor.selection`), the discrepancy test (:mod:`exodesign.cor.discrepancy`) and
the consider covariance below all start from it.

Errors no trial can determine (a theta zero offset rotates every point and the COR with them)
are "consider" parameters: with a stated SD (the sensors' zero tolerance) their first-order
effect on the centre is added to the covariance (:func:`consider_shifts`).
"""

from __future__ import annotations

import numpy as np

from exodesign.cor.problem import Evaluation, Layout, evaluate
from exodesign.cor.selfcal import CalParam
from exodesign.cor.solver import Solution
from exodesign.typing import FloatArray


def extended_evaluation(sol: Solution, extended_model: object, n_extra: int
                        ) -> tuple[Evaluation, Layout]:
    """``extended_model`` evaluated at the solution ``sol``, and the layout it was evaluated in.

    ``extended_model`` is the fitted model with ``n_extra`` terms appended; they are at zero.
    """
    lay = sol.layout
    ext = Layout(lay.c_ref, lay.B, lay.n_cal + n_extra, lay.fixed_radius)
    x0 = np.concatenate([sol.x, np.zeros(n_extra)])
    return evaluate(extended_model, ext, x0), ext  # type: ignore[arg-type]


def consider_shifts(sol: Solution, extended_model: object, terms: tuple[CalParam, ...],
                    sds: FloatArray) -> dict[str, FloatArray]:
    """The centre's shift (3,), m, per one stated SD of each error the fit does not estimate.

    A term ``κ_j`` with prior SD ``σ_j`` that the fit does not estimate ("consider") biases the
    solution by ``b = −H⁻¹ Jᵀ J_κ κ`` (first order); the centre rows ``S`` of ``−H⁻¹ Jᵀ J_κ``
    times ``σ_j`` are the shifts ``g_j``, and the centre's covariance grows by
    ``Σ_j g_j g_jᵀ = S diag(σ²) Sᵀ``. Term name → ``g_j`` in the frame.
    """
    lay = sol.layout
    k = lay.k
    ev, ext = extended_evaluation(sol, extended_model, len(terms))
    Jall = ev.jac(ext)
    p = lay.size
    J, Jk = Jall[:, :p], Jall[:, p:]
    H = J.T @ J
    S = -np.linalg.lstsq(0.5 * (H + H.T), J.T @ Jk, rcond=1e-12)[0][:k]
    G = lay.B @ (S * np.asarray(sds, dtype=float))
    return {t.name: G[:, j].copy() for j, t in enumerate(terms)}


def without_footprint(sol: Solution, extended_model: object, terms: tuple[CalParam, ...]
                      ) -> tuple[FloatArray, FloatArray]:
    """The residuals (n,) less what the considered terms would leave in them, and ``Z`` (n, m).

    A considered term ``κ_j`` leaves in the residuals the part of its column ``J_κ`` that the
    fitted parameters cannot absorb, ``Z = J_κ − J H⁻¹ Jᵀ J_κ``; the block jackknife reads that
    part as scatter between blocks, and the consider covariance counts the same term again.
    Returns ``e − Z γ`` with ``γ`` the least-squares coefficients (``Jᵀ`` of it is still zero),
    and ``Z``, along which the random errors' part went out too
    (:func:`~exodesign.cor.covariance.block_jackknife` adds it back in expectation).
    """
    ev, ext = extended_evaluation(sol, extended_model, len(terms))
    Jall = ev.jac(ext)
    p = sol.layout.size
    J, Jk = Jall[:, :p], Jall[:, p:]
    H = J.T @ J
    Z = Jk - J @ np.linalg.lstsq(0.5 * (H + H.T), J.T @ Jk, rcond=1e-12)[0]
    e = sol.evaluation.e
    gamma = np.linalg.lstsq(Z, e, rcond=1e-10)[0]
    return e - Z @ gamma, Z
