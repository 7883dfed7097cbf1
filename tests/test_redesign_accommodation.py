"""Accommodation: exact and vectorised, checked against per-subject brute force."""

from __future__ import annotations

import dataclasses
import itertools

import cvxpy as cp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from exodesign import Device
from exodesign.device.affine import _separable
from exodesign.exceptions import DeviceError, PopulationError
from exodesign.population import Population
from exodesign.redesign import Accommodator, AffineKcf, Ranges
from exodesign.redesign.stops import bound_stops, mirrored_bounds, unbounded

DEVICE = Device.default()
KCF = AffineKcf.from_device(DEVICE)
TOL = 0.010


def continuous(kcf: AffineKcf) -> AffineKcf:
    return dataclasses.replace(kcf, axes=tuple(dataclasses.replace(a, step=0.0)
                                               for a in kcf.axes))


def tilted(kcf: AffineKcf, angle: float = 0.35) -> AffineKcf:
    """The width sliders tilted in the transverse plane: a general (not axis-aligned) A."""
    J = kcf.jacobian.copy()
    c, s = np.cos(angle), np.sin(angle)
    J[0, :, 1] = [s, 0.0, c]          # width_right: mostly +z, partly forward
    J[1, :, 3] = [s, 0.0, -c]         # width_left: mostly -z, partly forward
    return dataclasses.replace(kcf, jacobian=J, separable=_separable(J))


def random_population(rng: np.random.Generator, m: int, spread: float = 0.03,
                      asym: float = 0.01, one_sided: float = 0.2) -> Population:
    centre = KCF.origin(DEVICE.setting_vector())
    right = centre[0] + rng.normal(0, spread, (m, 3))
    left = right * np.array([1, 1, -1]) + rng.normal(0, asym, (m, 3))
    cor = np.stack([right, left], axis=1).reshape(-1, 3)
    subject = np.repeat([f"s{i}" for i in range(m)], 2)
    side = np.tile(["right", "left"], m)
    keep = rng.random(2 * m) > one_sided
    keep[0::2] |= ~keep[1::2]                          # at least one side per person
    return Population(subject[keep], side[keep], cor[keep])


def random_ranges(rng: np.random.Generator, kcf: AffineKcf) -> Ranges:
    step = np.where(kcf.step > 0, kcf.step, 0.004)
    down = rng.integers(0, 4, kcf.n_axes) * step
    up = rng.integers(0, 4, kcf.n_axes) * step
    return Ranges.of(kcf).extended(down, up)


def brute_notches(kcf: AffineKcf, acc: Accommodator, r: Ranges,
                  only: int | None = None) -> np.ndarray:
    """Per subject: the best worst-side misalignment over EVERY notch combination.

    ``only``: that subject alone (the others NaN).
    """
    values = [np.arange(lo, hi + 0.5 * a.step, a.step)
              for a, lo, hi in zip(kcf.axes, r.lower, r.upper, strict=True)]
    grid = np.array(list(itertools.product(*values)))
    origins = kcf.origin(grid)                                   # (K, 2, 3)
    out = np.full(acc.n, np.nan)
    for i in range(acc.n) if only is None else (only,):
        dist = np.linalg.norm(origins - acc.subjects.cor[i], axis=2)
        dist = np.where(acc.subjects.present[i], dist, -np.inf).max(axis=1)
        out[i] = dist.min()
    return out


def brute_cvxpy(kcf: AffineKcf, acc: Accommodator, r: Ranges) -> np.ndarray:
    """Per subject: a freshly built cvxpy SOCP (the naive way)."""
    out = np.empty(acc.n)
    for i in range(acc.n):
        q = cp.Variable(kcf.n_axes)
        t = cp.Variable()
        cons = [q >= r.lower, q <= r.upper]
        for s in range(2):
            if acc.subjects.present[i, s]:
                o = kcf.origin0[s] + kcf.jacobian[s] @ q
                cons.append(cp.norm(o - acc.subjects.cor[i, s]) <= t)
        cp.Problem(cp.Minimize(t), cons).solve(solver=cp.CLARABEL)
        out[i] = t.value
    return out


def test_affine_model_matches_pinocchio_fk() -> None:
    rng = np.random.default_rng(0)
    assert KCF.separable is not None and KCF.separable.shared == 0
    for _ in range(20):
        q = rng.uniform(DEVICE.lower, DEVICE.upper)
        fk = DEVICE.kcf_origin(DEVICE.setting_from_vector(q))
        np.testing.assert_allclose(KCF.origin(q), np.stack([fk["right"], fk["left"]]),
                                   atol=1e-12)
    # The Jacobian against central finite differences of the FK.
    q0 = DEVICE.setting_vector()
    h = 1e-6
    for j in range(KCF.n_axes):
        dq = np.zeros(KCF.n_axes)
        dq[j] = h
        plus = DEVICE.kcf_origin(DEVICE.setting_from_vector(q0 + dq))
        minus = DEVICE.kcf_origin(DEVICE.setting_from_vector(q0 - dq))
        for s, side in enumerate(("right", "left")):
            np.testing.assert_allclose((plus[side] - minus[side]) / (2 * h),
                                       KCF.jacobian[s, :, j], atol=1e-8)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_stepped_accommodation_equals_brute_force_over_all_notches(seed: int) -> None:
    rng = np.random.default_rng(seed)
    acc = Accommodator(KCF, random_population(rng, 40), TOL)
    r = random_ranges(rng, KCF) if seed > 1 else Ranges.of(KCF)
    res = acc.evaluate(r)
    truth = brute_notches(KCF, acc, r)
    np.testing.assert_allclose(res.misalignment, truth, atol=1e-12)
    np.testing.assert_array_equal(res.accommodated, truth <= TOL + 1e-12)
    assert 0 < res.n_accommodated < acc.n                  # the test is not trivial
    # The returned setting is on notches, within the ranges, and achieves the value.
    q = res.setting
    assert np.all(q >= r.lower - 1e-12) and np.all(q <= r.upper + 1e-12)
    k = (q - r.lower) / KCF.step
    np.testing.assert_allclose(k, np.round(k), atol=1e-9)
    o = KCF.origin(q)
    d = np.where(acc.present, np.linalg.norm(o - acc.subjects.cor, axis=2), -np.inf).max(1)
    np.testing.assert_allclose(d, res.misalignment, atol=1e-12)


@pytest.mark.parametrize("seed", [4, 5])
def test_continuous_accommodation_equals_per_subject_cvxpy(seed: int) -> None:
    rng = np.random.default_rng(seed)
    kc = continuous(KCF)
    acc = Accommodator(kc, random_population(rng, 30), TOL)
    r = random_ranges(rng, kc)
    res = acc.evaluate(r)
    np.testing.assert_allclose(res.misalignment, brute_cvxpy(kc, acc, r), atol=1e-7)
    assert 0 < res.n_accommodated < acc.n


def test_general_jacobian_stepped_and_continuous() -> None:
    rng = np.random.default_rng(6)
    tk = tilted(KCF)
    assert tk.separable is None
    pop = random_population(rng, 25)
    acc = Accommodator(tk, pop, TOL)
    r = Ranges.of(tk).extended(np.tile(tk.step, 1), 0)
    res = acc.evaluate(r)
    truth = brute_notches(tk, acc, r)
    np.testing.assert_array_equal(res.accommodated, truth <= TOL + 1e-12)
    assert 0 < res.n_accommodated < acc.n
    fit = res.accommodated                   # exact where it fits, a lower bound elsewhere
    np.testing.assert_allclose(res.misalignment[fit], truth[fit], atol=1e-12)
    assert np.all(res.misalignment[~fit] <= truth[~fit] + 1e-9)
    tc = continuous(tk)
    accc = Accommodator(tc, pop, TOL)
    res = accc.evaluate(r)
    np.testing.assert_allclose(res.misalignment, brute_cvxpy(tc, accc, r), atol=1e-7)
    # No random setting in the ranges beats the optimum.
    q = rng.uniform(r.lower, r.upper, (4000, tk.n_axes))
    o = tc.origin(q)
    for i in range(5):
        d = np.where(accc.present[i], np.linalg.norm(o - accc.subjects.cor[i], axis=2),
                     -np.inf).max(axis=1)
        assert d.min() >= res.misalignment[i] - 1e-9


@settings(max_examples=25, deadline=None)
@given(st.lists(st.floats(-0.08, 0.08), min_size=6, max_size=6),
       st.lists(st.integers(0, 2), min_size=10, max_size=10))
def test_one_person_matches_brute_force_and_growth_never_hurts(offset: list[float],
                                                               ext: list[int]) -> None:
    centre = KCF.origin(DEVICE.setting_vector())
    cor = centre + np.reshape(offset, (2, 3))
    pop = Population(np.array(["p", "p"]), np.array(["right", "left"]), cor)
    acc = Accommodator(KCF, pop, TOL)
    base = Ranges.of(KCF)
    e = np.asarray(ext) * np.repeat(KCF.step, 2)
    grown = base.extended(e[0::2], e[1::2])
    m0 = acc.evaluate(base).misalignment[0]
    m1 = acc.evaluate(grown).misalignment[0]
    assert m1 <= m0 + 1e-15
    assert m1 == pytest.approx(brute_notches(KCF, acc, grown)[0], abs=1e-12)


def test_per_subject_ranges_broadcast() -> None:
    rng = np.random.default_rng(7)
    acc = Accommodator(KCF, random_population(rng, 20), TOL)
    ranges = [random_ranges(rng, KCF) for _ in range(acc.n)]
    lo = np.stack([r.lower for r in ranges])
    hi = np.stack([r.upper for r in ranges])
    mis, _ = acc.best(lo, hi)
    for i, r in enumerate(ranges):
        assert mis[i] == pytest.approx(acc.evaluate(r).misalignment[i], abs=1e-15)


def test_weighted_fraction() -> None:
    centre = KCF.origin(DEVICE.setting_vector())
    cor = np.stack([centre[0], centre[0] + [0, 0.2, 0]])       # one in, one far out
    pop = Population(np.array(["in", "out"]), np.array(["right", "right"]), cor,
                     columns={"weight": np.array(["3", "1"])})
    res = Accommodator(KCF, pop, TOL).evaluate()
    assert list(res.accommodated) == [True, False] and res.fraction == pytest.approx(0.75)


def test_bad_inputs() -> None:
    pop = random_population(np.random.default_rng(0), 3)
    with pytest.raises(PopulationError, match="tolerance must be a positive length"):
        Accommodator(KCF, pop, 0.0)
    with pytest.raises(DeviceError, match="not on the scale's notches"):
        Accommodator(KCF, pop, TOL).evaluate(Ranges.of(KCF).extended(0.001, 0))
    with pytest.raises(DeviceError, match="lower <= upper"):
        Ranges(KCF.names, KCF.upper, KCF.lower)
    with pytest.raises(DeviceError, match="unknown axis 'tilt'"):
        Ranges.from_mm(KCF, {"tilt": [0, 1]})


def test_the_affine_form_refuses_rotary_devices() -> None:
    """(Accommodation of rotary devices goes through adjust's search: test_redesign_rotary.)"""
    from pathlib import Path

    tilt = Path(__file__).parent / "data" / "lucy_tilt.toml"
    if not tilt.is_file():
        pytest.skip("no rotary test device")
    with pytest.raises(DeviceError, match="prismatic adjustment axes only"):
        AffineKcf.from_device(Device.load(tilt))


def test_bound_stops_on_a_constructed_population() -> None:
    """A person 25 mm above the height range needs 2 notches (20 mm) of the upper bound."""
    centre = KCF.origin(DEVICE.setting_vector())
    high = np.stack([centre[0] + [0, 0.055, 0], centre[1] + [0, 0.055, 0]])   # 25 mm above
    wide = np.stack([centre[0] + [0, 0, 0.034], centre[1] + [0, 0, -0.034]])  # 14 mm out
    cor = np.concatenate([high, wide, centre])
    pop = Population(np.repeat(["high", "wide", "fit"], 2), np.tile(["right", "left"], 3), cor)
    acc = Accommodator(KCF, pop, TOL)
    bs = bound_stops(acc)
    assert list(bs.base.accommodated) == [False, False, True]
    by = {(s.axis, s.bound): s for s in bs.stops}
    h = by["height", "upper"]
    assert h.n_stopped == 1 and h.beyond_median == pytest.approx(0.025)
    assert h.n_freed_alone == 1 and h.need_median == pytest.approx(0.020)
    w = by["width_right", "upper"]
    assert w.n_stopped == 1 and w.n_freed_alone == 0          # the left side needs it too
    assert w.group == "width upper" and w.n_freed_with_group == 1
    assert w.group_need_median == pytest.approx(0.005)
    assert by["height", "lower"].n_stopped == 0
    assert bs.n_unreachable == 0 and bs.n_need_several == 0
    names = [g.name for g in mirrored_bounds(KCF)]
    assert names == ["height lower", "height upper", "width lower", "width upper",
                     "depth lower", "depth upper"]


def test_needs_are_least_extensions() -> None:
    rng = np.random.default_rng(8)
    acc = Accommodator(KCF, random_population(rng, 60, one_sided=0.0, asym=0.003), TOL)
    bs = bound_stops(acc)
    base = acc.ranges()
    groups = bs.groups
    checked = 0
    for g, grp in enumerate(groups):
        step = KCF.step[grp.members[0][0]]
        for i in np.flatnonzero(np.isfinite(bs.group_needs[:, g]) & ~bs.base.accommodated):
            need = bs.group_needs[i, g]
            for amount, expect in ((need, True), (need - step, False)):
                lo, hi = base.lower.copy(), base.upper.copy()
                for j, side in grp.members:
                    (lo if side == 0 else hi)[j] += (-1 if side == 0 else 1) * amount
                assert acc.accommodated(lo, hi, [i])[0] == expect
            checked += 1
    assert checked > 5
    unlimited = acc.evaluate(unbounded(acc, base)).accommodated
    np.testing.assert_array_equal(unlimited, bs.reachable)
