"""Solving a convex program with Clarabel (through cvxpy): optimal, or a clear failure.

Clarabel ends ``OPTIMAL`` when its gap and residuals meet the tolerances it was given, and
``OPTIMAL_INACCURATE`` when it stalls and meets only its *reduced* tolerances. An inexact
answer is never passed on as optimal here: :func:`solve_clarabel` accepts one only when the
reduced tolerances of that attempt are no looser than the accuracy the caller asked for
(``required``; it is then optimal to that accuracy), re-solves with the next settings
otherwise, and raises :class:`~exodesign.exceptions.SolverError` when no attempt reaches it.
The adjustment (:mod:`exodesign.adjust.continuous`) and the redesign
(:mod:`exodesign.redesign.cover`, :mod:`exodesign.redesign.general`) solve through it.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from typing import Any

from exodesign.exceptions import SolverError

_TOLERANCES = ("tol_gap_abs", "tol_gap_rel", "tol_feas")
_CLARABEL_DEFAULTS: dict[str, float] = {
    "tol_gap_abs": 1e-8, "tol_gap_rel": 1e-8, "tol_feas": 1e-8, "reduced_tol_gap_abs": 5e-5,
    "reduced_tol_gap_rel": 5e-5, "reduced_tol_feas": 1e-4, "max_iter": 200,
    "static_regularization_constant": 1e-8}
"""Clarabel's own settings (``clarabel.DefaultSettings()``), for settings that leave them out."""

RESOLVE_ATTEMPTS: tuple[dict[str, float], ...] = (
    _CLARABEL_DEFAULTS,
    {**_CLARABEL_DEFAULTS, "max_iter": 1000, "static_regularization_constant": 1e-7})
"""Clarabel's defaults, then (when it stalled there) more iterations and more regularisation
at the same tolerances: an inexact answer is re-solved once, then refused. Every attempt sets
all (Clarabel keeps its settings between solves of one problem)."""


def reached(settings: Mapping[str, float], inexact: bool) -> float:
    """The loosest tolerance a solve with ``settings`` met: its reduced ones when ``inexact``."""
    full = {**_CLARABEL_DEFAULTS, **settings}
    return max(float(full[("reduced_" if inexact else "") + name]) for name in _TOLERANCES)


def solve_clarabel(problem: Any, what: str, attempts: Sequence[Mapping[str, float]] = ({},),
                   *, required: float = 1e-8) -> None:
    """Solve ``problem`` (a ``cvxpy.Problem``) to the accuracy ``required``, or raise.

    Args:
        problem: the program; its variables hold the solution afterwards.
        what: what is solved, for the error message (``subject #3: accommodation SOCP``).
        attempts: Clarabel settings tried in turn (each sets every tolerance it relies on:
            Clarabel keeps its settings between solves of one problem).
        required: the loosest gap and feasibility tolerance accepted. An ``OPTIMAL`` status
            of an attempt whose own tolerances are looser does not count either.

    Raises:
        SolverError: no attempt reached ``required`` (the message names the last status).
    """
    import cvxpy as cp

    failure = "not solved"
    cause: Exception | None = None
    for settings in attempts:
        try:
            with warnings.catch_warnings():
                # cvxpy's "Solution may be inaccurate" is the status checked just below.
                warnings.filterwarnings("ignore", message="Solution may be inaccurate",
                                        category=UserWarning)
                problem.solve(solver=cp.CLARABEL, **settings)
        except (cp.error.SolverError, ValueError, ArithmeticError) as exc:
            failure, cause = str(exc), exc
            continue
        status = problem.status
        if status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) and \
                reached(settings, status == cp.OPTIMAL_INACCURATE) <= required:
            return
        failure, cause = f"status {status!r}", None
        if status == cp.OPTIMAL_INACCURATE:
            failure += (f" (met only its reduced tolerances, "
                        f"{reached(settings, True):g} > {required:g})")
    raise SolverError(f"{what}: Clarabel failed ({failure})") from cause
