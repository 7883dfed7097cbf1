"""The vectorised general-affine accommodators against brute force and per-subject SOCPs.

The notch search (:mod:`exodesign.redesign.notch_grid`) must give every subject's exact best
notch, also for people far outside the ranges and with per-subject bounds; the certified
minimax (:mod:`exodesign.redesign.minimax`) the continuous optimum within its gap.
"""

from __future__ import annotations

import numpy as np
import pytest
from test_redesign_accommodation import (
    KCF,
    TOL,
    brute_cvxpy,
    brute_notches,
    continuous,
    random_population,
    random_ranges,
    tilted,
)

from exodesign.redesign import Accommodator
from exodesign.redesign.minimax import GAP_M, ContinuousMinimax
from exodesign.redesign.notch_grid import NotchGrid


@pytest.mark.parametrize("seed", [11, 12, 13])
def test_notch_search_is_exact_for_everyone(seed: int) -> None:
    rng = np.random.default_rng(seed)
    tk = tilted(KCF, angle=rng.uniform(0.1, 0.6))
    acc = Accommodator(tk, random_population(rng, 40, spread=0.05), TOL)
    r = random_ranges(rng, tk)
    res = acc.evaluate(r)
    truth = brute_notches(tk, acc, r)
    np.testing.assert_allclose(res.misalignment, truth, atol=1e-12)   # not only where it fits
    assert 0 < res.n_accommodated < acc.n
    o = tk.origin(res.setting)                    # the reported notch achieves the value
    d = np.where(acc.present, np.linalg.norm(o - acc.subjects.cor, axis=2), -np.inf).max(axis=1)
    np.testing.assert_allclose(d, res.misalignment, atol=1e-12)
    k = (res.setting - r.lower) / tk.step
    np.testing.assert_allclose(k, np.rint(k), atol=1e-9)
    assert np.all(res.setting >= r.lower - 1e-12) and np.all(res.setting <= r.upper + 1e-12)


def test_notch_search_with_per_subject_bounds() -> None:
    rng = np.random.default_rng(21)
    tk = tilted(KCF)
    acc = Accommodator(tk, random_population(rng, 25), TOL)
    ranges = [random_ranges(rng, tk) for _ in range(acc.n)]
    lo = np.stack([r.lower for r in ranges])
    hi = np.stack([r.upper for r in ranges])
    grid = NotchGrid(tk, acc.target, acc.present)
    mis, _, ok = grid.solve(np.arange(acc.n), lo, hi)
    assert ok.all()
    for i, r in enumerate(ranges):
        assert mis[i] == pytest.approx(brute_notches(tk, acc, r, only=i)[i], abs=1e-12)


def test_certified_minimax_matches_the_socp() -> None:
    rng = np.random.default_rng(31)
    tc = continuous(tilted(KCF))
    acc = Accommodator(tc, random_population(rng, 30, spread=0.05), TOL)
    r = random_ranges(rng, tc)
    solver = ContinuousMinimax(tc, acc.target, acc.present)
    n = acc.n
    mis, q, ok = solver.solve(np.arange(n), np.tile(r.lower, (n, 1)), np.tile(r.upper, (n, 1)))
    assert ok.mean() > 0.9
    ref = brute_cvxpy(tc, acc, r)
    np.testing.assert_allclose(mis[ok], ref[ok], atol=GAP_M + 2e-8)   # Clarabel's tolerance
    o = tc.origin(q)
    d = np.where(acc.present, np.linalg.norm(o - acc.subjects.cor, axis=2), -np.inf).max(axis=1)
    np.testing.assert_allclose(d, mis, atol=1e-12)     # the setting achieves what is reported
    assert np.all(q >= r.lower - 1e-15) and np.all(q <= r.upper + 1e-15)
    res = acc.evaluate(r)                              # uncertified rows: the SOCP's answer
    np.testing.assert_allclose(res.misalignment, ref, atol=GAP_M + 2e-8)


@pytest.mark.parametrize("seed", [31, 32])
def test_within_is_exact_up_to_it_and_above_it_elsewhere(seed: int) -> None:
    rng = np.random.default_rng(seed)
    tk = tilted(KCF, angle=rng.uniform(0.1, 0.6))
    acc = Accommodator(tk, random_population(rng, 40, spread=0.05), TOL)
    r = random_ranges(rng, tk)
    truth = brute_notches(tk, acc, r)
    mis, q = acc.best(r.lower, r.upper, within=acc.within)
    good = truth <= acc.within
    assert 0 < good.sum() < acc.n
    np.testing.assert_allclose(mis[good], truth[good], atol=1e-12)
    assert np.all(mis[~good] > acc.within)
    o = tk.origin(q[good])                        # the notch reported where it fits
    d = np.where(acc.present[good], np.linalg.norm(o - acc.subjects.cor[good], axis=2),
                 -np.inf).max(axis=1)
    np.testing.assert_allclose(d, truth[good], atol=1e-12)
    np.testing.assert_array_equal(acc.accommodated(r.lower, r.upper),
                                  acc.evaluate(r).accommodated)
