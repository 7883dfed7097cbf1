"""Range optimisation: reaches the target (checked independently) with the least travel
(checked by exhaustive search on small cases)."""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pytest

from exodesign import Device
from exodesign.device.affine import _separable
from exodesign.exceptions import PopulationError
from exodesign.population import Population, ansur_population
from exodesign.redesign import Accommodator, AffineKcf, Ranges
from exodesign.redesign import cover as cover_mod
from exodesign.redesign.optimise import cover_all, optimise_ranges
from exodesign.redesign.stops import mirrored_bounds, unbounded

DEVICE = Device.default()
KCF = AffineKcf.from_device(DEVICE)
TOL = 0.010


def population(rng: np.random.Generator, m: int, spread: float = 0.022) -> Population:
    centre = KCF.origin(DEVICE.setting_vector())
    right = centre[0] + rng.normal(0, 1, (m, 3)) * spread * np.array([0.6, 1.0, 0.6])
    left = right * np.array([1, 1, -1]) + rng.normal(0, 0.004, (m, 3))
    cor = np.stack([right, left], axis=1).reshape(-1, 3)
    return Population(np.repeat([f"s{i}" for i in range(m)], 2), np.tile(["right", "left"], m),
                      cor)


def brute_fraction(kcf: AffineKcf, acc: Accommodator, r: Ranges) -> float:
    """Accommodated fraction by enumerating every notch combination (no clipping logic)."""
    values = [np.arange(lo, hi + 0.5 * a.step, a.step)
              for a, lo, hi in zip(kcf.axes, r.lower, r.upper, strict=True)]
    origins = kcf.origin(np.array(list(itertools.product(*values))))
    ok = 0.0
    for i in range(acc.n):
        d = np.where(acc.subjects.present[i],
                     np.linalg.norm(origins - acc.subjects.cor[i], axis=2), -np.inf).max(1)
        ok += acc.weight[i] * (d.min() <= TOL + 1e-12)
    return ok / acc.weight.sum()


def exhaustive(acc: Accommodator, target: float, K: int, groups: np.ndarray,
               weights: np.ndarray | None = None, rows: np.ndarray | None = None
               ) -> tuple[float, float]:
    """Least cost and the best fraction reachable over all extensions of 0..K notches."""
    base = acc.ranges()
    n_groups = int(groups.max()) + 1
    step = np.repeat(acc.kcf.step, 2)
    w = np.repeat(np.ones(acc.kcf.n_axes) if weights is None else weights, 2)
    combos = np.array(list(itertools.product(range(K + 1), repeat=n_groups)))
    ext = combos[:, groups] * step                                   # (C, 2 n)
    cost = (ext * w).sum(axis=1)
    lo = base.lower - ext[:, 0::2]
    hi = base.upper + ext[:, 1::2]
    subj = np.arange(acc.n) if rows is None else rows
    C, m = combos.shape[0], subj.size
    ok = acc.accommodated(np.repeat(lo, m, axis=0), np.repeat(hi, m, axis=0),
                          np.tile(subj, C)).reshape(C, m)
    if rows is None:
        frac = (ok * acc.weight).sum(axis=1) / acc.weight.sum()
        feasible = frac >= target - 1e-12
    else:
        frac = ok.mean(axis=1)
        feasible = ok.all(axis=1)
    return float(cost[feasible].min(initial=np.inf)), float(frac.max())


def groups_of(symmetric: bool) -> np.ndarray:
    g = np.arange(2 * KCF.n_axes)
    if symmetric:
        for k, grp in enumerate(mirrored_bounds(KCF)):
            for j, s in grp.members:
                g[2 * j + s] = k
    return g


@pytest.mark.parametrize(("seed", "symmetric", "K", "m"), [(1, True, 4, 14), (2, True, 4, 14),
                                                           (3, True, 4, 14), (4, False, 2, 9)])
def test_milp_is_least_travel_against_exhaustive_search(seed: int, symmetric: bool,
                                                        K: int, m: int) -> None:
    rng = np.random.default_rng(seed)
    acc = Accommodator(KCF, population(rng, m), TOL)
    groups = groups_of(symmetric)
    _, best_reachable = exhaustive(acc, 1.0, K, groups)
    f0 = acc.fraction()
    target = min(best_reachable, f0 + 0.3)
    assert target > f0
    design = optimise_ranges(acc, target, symmetric=symmetric)
    assert design.method == "milp" and design.optimal
    cost, _ = exhaustive(acc, target, K, groups)
    assert design.cost == pytest.approx(cost, abs=1e-12)
    assert design.lower_bound == pytest.approx(cost, abs=1e-9)
    assert brute_fraction(KCF, acc, design.ranges) >= target - 1e-12
    assert design.fraction == pytest.approx(brute_fraction(KCF, acc, design.ranges))
    down, up = design.added
    assert np.all(down >= 0) and np.all(up >= 0)
    k = np.concatenate([down, up]) / np.tile(KCF.step, 2)
    np.testing.assert_allclose(k, np.round(k), atol=1e-9)          # whole notches
    if symmetric:
        assert design.added_mm()["width_right"] == design.added_mm()["width_left"]


def test_axis_weights_change_the_optimum_and_stay_least_cost() -> None:
    rng = np.random.default_rng(11)
    acc = Accommodator(KCF, population(rng, 14, spread=0.025), TOL)
    groups = groups_of(True)
    weights = np.array([4.0, 1, 1, 1, 1])                  # height travel is expensive
    _, best = exhaustive(acc, 1.0, 3, groups)
    target = min(best, acc.fraction() + 0.3)
    d = optimise_ranges(acc, target, symmetric=True, axis_weights=weights)
    cost, _ = exhaustive(acc, target, 3, groups, weights)
    assert d.cost == pytest.approx(cost) and d.fraction >= target - 1e-12


def test_cover_all_stepped_is_least_travel() -> None:
    rng = np.random.default_rng(12)
    acc = Accommodator(KCF, population(rng, 14, spread=0.03), TOL)
    base = acc.evaluate()
    chosen = np.flatnonzero(~base.accommodated)[:4]
    assert chosen.size >= 2
    mask = np.zeros(acc.n, dtype=bool)
    mask[chosen] = True
    d = cover_all(acc, mask, symmetric=True)
    assert d.optimal
    cost, _ = exhaustive(acc, 1.0, 4, groups_of(True), rows=chosen)
    assert d.cost == pytest.approx(cost)
    assert np.all(acc.evaluate(d.ranges).accommodated[chosen])


def _subset_brute_force(acc: Accommodator, target: float) -> float:
    base = acc.ranges()
    b = acc.evaluate()
    reach = acc.evaluate(unbounded(acc, base)).accommodated
    cand = np.flatnonzero(~b.accommodated & reach)
    k = int(np.ceil(target * acc.n - b.n_accommodated - 1e-9))
    best = np.inf
    for subset in itertools.combinations(cand, k):
        prob = cover_mod.build_cover_problem(acc, np.array(subset), base)
        best = min(best, cover_mod.solve_cover_problem(prob, base).added_travel(base))
    return best


@pytest.mark.parametrize("seed", [3, 8, 13])
def test_continuous_axes_least_travel_against_every_subset(seed: int) -> None:
    kc = dataclasses.replace(KCF, axes=tuple(dataclasses.replace(a, step=0.0)
                                             for a in KCF.axes))
    rng = np.random.default_rng(seed)
    acc = Accommodator(kc, population(rng, 10, spread=0.025), TOL)
    target = 0.8
    assert acc.fraction() < target
    d = optimise_ranges(acc, target)
    best = _subset_brute_force(acc, target)
    assert d.fraction >= target - 1e-12
    assert d.added_travel <= best + 1e-6                 # the SOCPs use tol - 1e-7 m
    assert d.added_travel >= best - 1e-5


def test_continuous_cover_all_is_the_socp_and_tight() -> None:
    kc = dataclasses.replace(KCF, axes=tuple(dataclasses.replace(a, step=0.0)
                                             for a in KCF.axes))
    acc = Accommodator(kc, population(np.random.default_rng(14), 20), TOL)
    mask = ~acc.evaluate().accommodated
    d = cover_all(acc, mask)
    assert d.method == "socp" and d.optimal
    assert np.all(acc.evaluate(d.ranges).accommodated[mask])
    down, up = d.added
    for j in range(kc.n_axes):                  # no grown bound can give back 0.05 mm
        for which, amount in ((0, down[j]), (1, up[j])):
            if amount > 1e-4:
                lo, hi = d.ranges.lower.copy(), d.ranges.upper.copy()
                if which == 0:
                    lo[j] += 5e-5
                else:
                    hi[j] -= 5e-5
                assert not np.all(acc.accommodated(lo, hi, np.flatnonzero(mask)))


def test_general_device_iterative_convex_reaches_the_target() -> None:
    J = KCF.jacobian.copy()
    J[0, :, 1] = [np.sin(0.3), 0.0, np.cos(0.3)]
    J[1, :, 3] = [np.sin(0.3), 0.0, -np.cos(0.3)]
    tk = dataclasses.replace(KCF, jacobian=J, separable=_separable(J))
    acc = Accommodator(tk, population(np.random.default_rng(15), 12), TOL)
    target = min(1.0, acc.fraction() + 0.25)
    d = optimise_ranges(acc, target)
    assert d.method == "iterative convex" and not d.optimal
    assert brute_fraction(tk, acc, d.ranges) >= target - 1e-12
    down, up = d.added                            # pruned: no single notch can go
    for j in range(tk.n_axes):
        for which, amount in ((0, down[j]), (1, up[j])):
            if amount > 0:
                e = np.zeros((2, tk.n_axes))
                e[which, j] = tk.step[j]
                smaller = Ranges(d.ranges.names, d.ranges.lower + e[0], d.ranges.upper - e[1])
                assert acc.fraction(smaller) < target - 1e-12


def test_targets_and_limits() -> None:
    centre = KCF.origin(DEVICE.setting_vector())
    uneven = centre + np.array([[0, 0.03, 0], [0, -0.03, 0]])    # 60 mm height difference
    pop = Population(np.array(["a", "a", "b", "b"]), np.tile(["right", "left"], 2),
                     np.concatenate([uneven, centre]))
    acc = Accommodator(KCF, pop, TOL)
    assert optimise_ranges(acc, 0.5).method == "none needed"
    with pytest.raises(PopulationError, match=r"cannot be reached: .* at most 0\.5000"):
        optimise_ranges(acc, 1.0)
    with pytest.raises(PopulationError, match="target must be an accommodation fraction"):
        optimise_ranges(acc, 1.5)
    with pytest.raises(PopulationError, match="cannot be accommodated by any ranges"):
        cover_all(acc, [True, False])
    with pytest.raises(PopulationError, match="axis weights must be 5 finite numbers"):
        optimise_ranges(acc, 0.5, axis_weights=[1, 2])
    far = Population(np.array(["c"]), np.array(["right"]), centre[:1] + np.array([0, 0.1, 0]))
    acc2 = Accommodator(KCF, far, TOL)
    with pytest.raises(PopulationError, match="grown by up to 50 mm"):
        optimise_ranges(acc2, 1.0, max_extension=0.05)
    d = optimise_ranges(acc2, 1.0, max_extension=0.07)
    assert d.added_mm()["height"] == [0.0, 60.0]


def test_ansur_redesign_for_95_percent_is_proven_least_travel() -> None:
    acc = Accommodator(DEVICE, ansur_population(), TOL)
    d = optimise_ranges(acc, 0.95)
    assert d.method == "milp" and d.optimal
    assert d.fraction >= 0.95 and d.fraction_base < 0.95
    assert d.lower_bound == pytest.approx(d.cost)
