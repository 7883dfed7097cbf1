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

from typing import NamedTuple

import numpy as np
import numpy.typing as npt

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


class Absorbed(NamedTuple):
    """The extended model's columns at a solution and what the fitted parameters absorb.

    Attributes:
        J: the fitted parameters' columns (n, p).
        Jk: the extra terms' columns ``J_κ`` (n, m).
        X: ``H⁻¹ Jᵀ J_κ`` (p, m), ``H = JᵀJ``: the least-squares response of the fitted
            parameters to each extra term.
    """

    J: FloatArray
    Jk: FloatArray
    X: FloatArray


def absorbed(sol: Solution, extended_model: object, n_extra: int) -> Absorbed:
    """:class:`Absorbed` of ``extended_model`` (the fitted model with ``n_extra`` terms)."""
    ev, ext = extended_evaluation(sol, extended_model, n_extra)
    Jall = ev.jac(ext)
    p = sol.layout.size
    J, Jk = Jall[:, :p], Jall[:, p:]
    H = J.T @ J
    X = np.linalg.lstsq(0.5 * (H + H.T), J.T @ Jk, rcond=1e-12)[0]
    return Absorbed(J, Jk, np.asarray(X, dtype=float))


def consider_shifts(sol: Solution, extended_model: object, terms: tuple[CalParam, ...],
                    sds: FloatArray, columns: Absorbed | None = None) -> dict[str, FloatArray]:
    """The centre's shift (3,), m, per one stated SD of each error the fit does not estimate.

    A term ``κ_j`` with prior SD ``σ_j`` that the fit does not estimate ("consider") biases the
    solution by ``b = −H⁻¹ Jᵀ J_κ κ`` (first order); the centre rows ``S`` of ``−H⁻¹ Jᵀ J_κ``
    times ``σ_j`` are the shifts ``g_j``, and the centre's covariance grows by
    ``Σ_j g_j g_jᵀ = S diag(σ²) Sᵀ``. Term name → ``g_j`` in the frame. ``columns``: the
    extended model's :func:`absorbed`, when already at hand.
    """
    lay = sol.layout
    cols = absorbed(sol, extended_model, len(terms)) if columns is None else columns
    G = lay.B @ (-cols.X[:lay.k] * np.asarray(sds, dtype=float))
    return {t.name: G[:, j].copy() for j, t in enumerate(terms)}


def consider_variance(columns: Absorbed, sds: FloatArray) -> FloatArray:
    """What the considered terms add to each fitted parameter's variance (p,), SI².

    The first-order bias ``−H⁻¹ Jᵀ J_κ κ`` of every fitted parameter (not only the centre's,
    :func:`consider_shifts`), per stated SD ``sds`` (m,): ``Σ_j (X_ij σ_j)²``.
    """
    return np.sum((columns.X * np.asarray(sds, dtype=float)) ** 2, axis=1)


def footprint(columns: Absorbed, which: npt.NDArray[np.bool_] | None = None) -> FloatArray:
    """The extra terms' footprint ``Z = J_κ − J H⁻¹ Jᵀ J_κ`` (n, m) in ``columns``.

    What the fitted parameters cannot absorb of the columns of the terms ``which`` selects (a
    boolean mask (m,); all by default).
    """
    if which is None:
        return columns.Jk - columns.J @ columns.X
    return columns.Jk[:, which] - columns.J @ columns.X[:, which]


def less_footprint(e: FloatArray, Z: FloatArray) -> FloatArray:
    """``e − Z γ`` (n,): the residuals less their least-squares part along a footprint ``Z``."""
    return np.asarray(e - Z @ np.linalg.lstsq(Z, e, rcond=1e-10)[0])


def without_footprint(sol: Solution, columns: Absorbed, which: npt.NDArray[np.bool_]
                      ) -> tuple[FloatArray, FloatArray]:
    """The residuals (n,) less what the extra terms ``which`` would leave in them, and ``Z``.

    A considered term ``κ_j`` leaves in the residuals the part of its column ``J_κ`` that the
    fitted parameters cannot absorb, :func:`footprint` ``Z`` (n, m); the block jackknife reads
    that part as scatter between blocks, and the consider covariance counts the same term
    again. ``columns`` is the extended model's :func:`absorbed` and ``which`` selects its extra
    terms (a boolean mask, (m,)). Returns ``e − Z γ`` with ``γ`` the least-squares
    coefficients (``Jᵀ`` of it is still zero), and ``Z``, along which the random errors' part
    went out too (:func:`~exodesign.cor.covariance.block_jackknife` adds it back in
    expectation).
    """
    Z = footprint(columns, which)
    return less_footprint(sol.evaluation.e, Z), Z
