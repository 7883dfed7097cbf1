"""The working-set cover program against the whole cover program it replaces.

:class:`~exodesign.redesign.cover.WorkingCover` solves the cover SOCP for a small working set
and adds violated people until none is left: its ranges must be the whole program's optimum
(same cost, everybody covered), its pushes those of the people at the tolerance, and
:meth:`~exodesign.redesign.cover.WorkingCover.reaches` the exact continuous answer.
"""

from __future__ import annotations

import numpy as np
import pytest
from test_redesign_accommodation import KCF, TOL, continuous, random_population, tilted

from exodesign.redesign import Accommodator, Ranges
from exodesign.redesign import cover as cover_mod
from exodesign.redesign.accommodation import TIE
from exodesign.redesign.optimise import _groups
from exodesign.redesign.stops import unbounded


def _setup(seed: int, m: int = 160) -> tuple[Accommodator, Ranges, np.ndarray]:
    acc = Accommodator(continuous(tilted(KCF)), random_population(
        np.random.default_rng(seed), m, spread=0.028), TOL)
    base = acc.ranges()
    reachable = acc.evaluate(unbounded(acc, base)).accommodated
    cand = np.flatnonzero(~acc.evaluate(base).accommodated & reachable)
    assert cand.size > 40
    return acc, base, cand


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_working_set_gives_the_whole_programs_optimum(seed: int) -> None:
    acc, base, cand = _setup(seed)
    rng = np.random.default_rng(seed)
    w = np.array([1.0, 2.0, 1.0, 2.0, 1.0])
    cover = cover_mod.WorkingCover(acc, cand, base, w)
    keep = cand
    for _ in range(4):                       # a shrinking set, as the iterative method asks
        whole = cover_mod.build_cover_problem(acc, keep, base, w)
        r_whole = cover_mod.solve_cover_problem(whole, base)
        r_work, push = cover.solve(keep)
        assert r_work.added_travel(base, w) == pytest.approx(r_whole.added_travel(base, w),
                                                             abs=1e-8)
        assert np.allclose(r_work.lower, r_whole.lower, atol=1e-6)
        assert np.allclose(r_work.upper, r_whole.upper, atol=1e-6)
        mis, _ = acc.best(r_work.lower, r_work.upper, keep, continuous=True)
        assert mis.max() <= TOL + TIE                       # every asked person covered
        p_whole = cover_mod.pushes(whole)[:keep.size]
        strong = p_whole > 1e-4                             # the people really pushing
        assert np.all(push[strong] > 1e-4)
        # the same duals, to the solvers' accuracy (a split between two people the least)
        assert np.allclose(push, np.where(push > 0, p_whole, 0.0), atol=1e-3)
        assert push.sum() == pytest.approx(p_whole.sum(), abs=1e-4)
        # pushing people are at the tolerance; nobody else pushes
        assert np.all(mis[push > 0] > TOL - cover_mod.MARGIN - 2 * cover_mod.NEAR)
        keep = np.sort(rng.choice(keep, keep.size - 15, replace=False))


def test_reaches_is_the_exact_continuous_answer() -> None:
    acc, base, cand = _setup(4)
    cover = cover_mod.WorkingCover(acc, cand, base)
    keep = cand[::2]
    r, _ = cover.solve(keep)
    mis, _ = acc.best(r.lower, r.upper, cand, continuous=True)
    got = float(acc.weight[cand][mis <= TOL + TIE].sum())
    assert got >= float(acc.weight[keep].sum()) - 1e-9
    assert cover.reaches(acc.weight[cand], got)
    assert not cover.reaches(acc.weight[cand], got + 1e-6)


def test_rows_must_be_among_check() -> None:
    acc, base, cand = _setup(5)
    cover = cover_mod.WorkingCover(acc, cand[1:], base)
    with pytest.raises(ValueError, match="rows must be among check"):
        cover.solve(cand[:3])


def test_working_set_with_mirrored_groups_and_a_growth_limit() -> None:
    acc, base, cand = _setup(6)
    groups = _groups(acc, True)
    limit = 0.2
    whole = cover_mod.build_cover_problem(acc, cand, base, None, groups, limit)
    r_whole = cover_mod.solve_cover_problem(whole, base)
    r_work, _ = cover_mod.WorkingCover(acc, cand, base, None, groups, limit).solve(cand)
    assert r_work.added_travel(base) == pytest.approx(r_whole.added_travel(base), abs=1e-8)
    down, up = r_work.added(base)
    ext = np.stack([down, up], axis=1).reshape(-1)
    for g in np.unique(groups):                      # mirrored bounds grew alike
        assert np.ptp(ext[groups == g]) < 1e-8
