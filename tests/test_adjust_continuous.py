"""Continuous optimum against independent solvers (scipy lsq_linear, brute force, closed form)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import lsq_linear, minimize_scalar

from exodesign import Device
from exodesign.adjust import Objective, build_adjustment_problem, recommend
from exodesign.adjust.bilateral import split_axes
from exodesign.adjust.targets import SideTargets
from exodesign.adjust.unconstrained import unconstrained_optimum
from exodesign.device.kinematics import linearise


def _serving(device: Device, side: str) -> np.ndarray:
    return np.array([a.serves(side) for a in device.axes])


def _side_lsq(device: Device, side: str, c: np.ndarray, fixed: dict[int, float] | None = None
              ) -> tuple[np.ndarray, float]:
    """min ‖A dq - c‖ over the box for one side (scipy), optionally with axes fixed."""
    A = device.kcf_jacobian()[side]
    cols = [i for i in np.flatnonzero(_serving(device, side)) if i not in (fixed or {})]
    target = c.copy()
    for i, v in (fixed or {}).items():
        target = target - A[:, i] * v
    q0 = device.setting_vector()
    res = lsq_linear(A[:, cols], target, bounds=(device.lower[cols] - q0[cols],
                                                 device.upper[cols] - q0[cols]),
                     method="bvls", tol=1e-15)
    dq = np.zeros(len(device.axes))
    dq[cols] = res.x
    for i, v in (fixed or {}).items():
        dq[i] = v
    return dq, float(np.linalg.norm(A @ dq - c))


@pytest.mark.parametrize("side", ["right", "left"])
def test_unilateral_equals_lsq_linear(device: Device, side: str) -> None:
    rng = np.random.default_rng(5 if side == "right" else 6)
    for _ in range(12):
        c = rng.normal(size=3) * rng.choice([0.005, 0.02, 0.05])
        adj = recommend(device, {side: c}, stepped=False)
        ref, r = _side_lsq(device, side, c)
        got = np.array([adj.full.change[a.name] for a in device.axes])
        np.testing.assert_allclose(got, ref, atol=1e-7)  # 0.1 µm
        assert adj.full.residual[side] == pytest.approx(r, abs=1e-9)


def _bilateral_brute(device: Device, cors: dict[str, np.ndarray], agg: str
                     ) -> tuple[float, float]:
    """min over the shared height of agg(side optima) (bounded scalar search, scipy)."""
    h = device.axis_names.index("height")
    lo, hi = device.axis("height").lower, device.axis("height").upper

    def f(x: float) -> float:
        r = [_side_lsq(device, s, c, {h: x})[1] for s, c in cors.items()]
        if agg == "rms":
            return float(np.sqrt(np.mean(np.square(r))))
        return float(np.mean(r) if agg == "mean" else np.max(r))

    grid = np.linspace(lo, hi, 61)
    k = int(np.argmin([f(x) for x in grid]))
    res = minimize_scalar(f, bounds=(grid[max(k - 1, 0)], grid[min(k + 1, 60)]),
                          method="bounded", options={"xatol": 1e-12})
    return float(res.x), float(min(res.fun, f(grid[k])))


@pytest.mark.parametrize("agg", ["rms", "mean", "worst"])
def test_bilateral_equals_brute_force_over_shared_axis(device: Device, agg: str) -> None:
    rng = np.random.default_rng(11)
    for _ in range(5):
        cors = {"right": rng.normal(size=3) * 0.03, "left": rng.normal(size=3) * 0.03}
        adj = recommend(device, cors, stepped=False, objective=agg)
        _, best = _bilateral_brute(device, cors, agg)
        assert adj.full.objective <= best + 2e-9
        assert adj.full.objective >= best - 1e-8


def test_bilateral_flat_height_is_broken_by_sum_of_squares(device: Device) -> None:
    # Both sides reachable laterally, wanting heights -10 and +6 mm: the mean is flat in between;
    # the rule picks the point that minimises the sum of squares (the middle, -2 mm).
    cors = {"right": np.array([0.0, -0.010, 0.0]), "left": np.array([0.0, 0.006, 0.0])}
    adj = recommend(device, cors, stepped=False)
    assert adj.full.setting["height"] == pytest.approx(-0.002, abs=1e-7)
    assert adj.full.objective == pytest.approx(0.008, abs=1e-9)


def test_several_cors_mean_and_worst_are_optimal(device: Device) -> None:
    rng = np.random.default_rng(3)
    cors = rng.normal(size=(4, 3)) * 0.02 + np.array([0.01, -0.01, 0.03])
    for agg in ("mean", "worst"):
        adj = recommend(device, {"right": cors}, stepped=False, objective=agg)
        obj = Objective(agg)
        q0 = device.setting_vector()
        A = device.kcf_jacobian()["right"]
        best = adj.full.objective

        def value(dq: np.ndarray, obj: Objective = obj, A: np.ndarray = A) -> float:
            d = np.linalg.norm(A @ dq - cors, axis=1)
            return float(d.mean() if obj.aggregate == "mean" else d.max())

        dq = np.array([adj.full.change[a.name] for a in device.axes])
        assert value(dq) == pytest.approx(best, abs=1e-12)
        serving = _serving(device, "right")
        for _ in range(300):
            step = rng.normal(size=5) * rng.choice([1e-5, 1e-3]) * serving
            trial = np.clip(q0 + dq + step, device.lower, device.upper) - q0
            assert value(trial) >= best - 1e-10
        # the stepped optimum is a feasible point of the continuous problem
        stepped = recommend(device, {"right": cors}, objective=agg)
        assert best <= stepped.full.objective + 1e-12


def test_problem_is_dpp_and_named(device: Device) -> None:
    for unc in ("nominal", "expected", "robust"):
        prob = build_adjustment_problem(5, {"right": 2, "left": 1}, Objective("worst", unc))
        assert prob.is_dpp()
        assert {"lower", "upper", "A_right_0", "m_right_1", "A_left_0"} <= set(prob.param_dict)
    tie = build_adjustment_problem(5, {"right": 1, "left": 1}, Objective(), stage="tiebreak")
    assert tie.is_dpp() and {"bound", "reg"} <= set(tie.param_dict)


def test_unconstrained_closed_form_equals_convex_program(device: Device) -> None:
    from exodesign.adjust.continuous import solve_convex

    rng = np.random.default_rng(8)
    q0 = device.setting_vector()
    lin = linearise(device, q0)
    ranges = device.upper - device.lower
    for agg in ("mean", "worst"):
        for _ in range(4):
            h = {s: lin.origin[s] + rng.normal(size=3) * 0.04 for s in ("right", "left")}
            targets = {s: SideTargets.from_torso(s, v[None]) for s, v in h.items()}
            split = split_axes(device, ["right", "left"], [True] * 5)
            q = unconstrained_optimum(lin, targets, Objective(agg), split, ranges)
            assert q is not None
            res = solve_convex(lin, targets, Objective(agg), -np.ones(5), np.ones(5),
                               ranges=ranges)
            np.testing.assert_allclose(q - q0, res.delta, atol=2e-6)
