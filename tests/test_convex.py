"""Clarabel's answers: optimal, re-solved when inexact, or a clear SolverError."""

from __future__ import annotations

import cvxpy as cp
import numpy as np
import pytest

from exodesign.convex import RESOLVE_ATTEMPTS, reached, solve_clarabel
from exodesign.exceptions import SolverError


class _Scripted:
    """A stand-in program whose solves end with the given statuses, in turn."""

    def __init__(self, *statuses: str) -> None:
        self.statuses = list(statuses)
        self.calls: list[dict[str, float]] = []
        self.status = ""

    def solve(self, **kwargs: float) -> None:
        self.calls.append(kwargs)
        self.status = self.statuses.pop(0)


def test_a_real_program_is_solved_to_its_optimum() -> None:
    x = cp.Variable(2)
    problem = cp.Problem(cp.Minimize(cp.norm(x - np.array([1.0, 2.0]))), [x <= 1.5])
    solve_clarabel(problem, "test SOCP", RESOLVE_ATTEMPTS)
    assert problem.status == cp.OPTIMAL
    np.testing.assert_allclose(x.value, [1.0, 1.5], atol=1e-6)


def test_an_infeasible_program_is_an_error_naming_its_status() -> None:
    x = cp.Variable()
    problem = cp.Problem(cp.Minimize(x), [x >= 1, x <= 0])
    with pytest.raises(SolverError, match=r"test LP: Clarabel failed .*infeasible"):
        solve_clarabel(problem, "test LP", RESOLVE_ATTEMPTS)


def test_an_inexact_answer_is_solved_again() -> None:
    program = _Scripted(cp.OPTIMAL_INACCURATE, cp.OPTIMAL)
    solve_clarabel(program, "p", RESOLVE_ATTEMPTS)
    assert len(program.calls) == 2
    assert program.calls[1]["max_iter"] > program.calls[0]["max_iter"]


def test_an_answer_that_stays_inexact_is_refused() -> None:
    with pytest.raises(SolverError, match=r"p: .*optimal_inaccurate.*reduced tolerances, 0.0001"):
        solve_clarabel(_Scripted(cp.OPTIMAL_INACCURATE, cp.OPTIMAL_INACCURATE), "p",
                       RESOLVE_ATTEMPTS)


def test_an_inexact_answer_within_the_required_accuracy_counts() -> None:
    tight = {"tol_gap_abs": 1e-12, "tol_gap_rel": 1e-12, "tol_feas": 1e-12,
             "reduced_tol_gap_abs": 1e-9, "reduced_tol_gap_rel": 1e-9, "reduced_tol_feas": 1e-9}
    assert reached(tight, inexact=True) == 1e-9 and reached(tight, inexact=False) == 1e-12
    program = _Scripted(cp.OPTIMAL_INACCURATE)
    solve_clarabel(program, "p", (tight,), required=1e-8)
    assert len(program.calls) == 1
    with pytest.raises(SolverError):
        solve_clarabel(_Scripted(cp.OPTIMAL_INACCURATE), "p", (tight,), required=1e-10)
