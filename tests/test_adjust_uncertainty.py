"""COR uncertainty: the expected and robust (percentile) plans, the ellipsoid worst case."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.optimize import minimize

from exodesign import Device
from exodesign.adjust import Cor, confidence_scale, recommend, worst_case_distance
from exodesign.adjust.uncertainty import (
    Ellipsoid,
    covariance_factor,
    expected_distance,
    normal_sample,
    sampled_distances,
)
from exodesign.exceptions import AdjustmentError


def _random_cov(rng: np.random.Generator, scale: float) -> np.ndarray:
    M = rng.normal(size=(3, 3)) * scale
    return M @ M.T


def test_confidence_scale_is_chi2_three_dof() -> None:
    assert confidence_scale(0.95) == pytest.approx(2.7955, abs=1e-4)
    with pytest.raises(AdjustmentError, match="strictly between"):
        confidence_scale(1.0)


def test_worst_case_matches_dense_sampling_of_the_ellipsoid() -> None:
    rng = np.random.default_rng(0)
    u = rng.normal(size=(100_000, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    for _ in range(12):
        ell = Ellipsoid.from_covariance(_random_cov(rng, 0.004), 2.0)
        e = rng.normal(size=3) * rng.choice([0.0, 0.002, 0.02])
        exact = float(worst_case_distance(e, ell.axes, ell.semi))
        sampled = np.linalg.norm(e - u @ ell.factor.T, axis=1).max()
        assert exact >= sampled - 1e-12
        assert exact == pytest.approx(sampled, rel=5e-4)


def test_worst_case_closed_forms() -> None:
    iso = Ellipsoid.from_covariance(np.eye(3) * 1e-6, 3.0)  # sphere of radius 3 mm
    e = np.array([0.004, 0.0, 0.0])
    assert float(worst_case_distance(e, iso.axes, iso.semi)) == pytest.approx(0.007, abs=1e-12)
    flat = Ellipsoid.from_covariance(np.diag([4e-6, 0.0, 0.0]), 1.0)  # a 2 mm segment along x
    e = np.array([0.0, 0.003, 0.0])  # perpendicular: sqrt(3² + 2²)
    assert float(worst_case_distance(e, flat.axes, flat.semi)) == pytest.approx(
        np.hypot(0.003, 0.002), abs=1e-12)
    none = Ellipsoid.from_covariance(np.zeros((3, 3)), 2.0)
    assert float(worst_case_distance(e, none.axes, none.semi)) == pytest.approx(0.003)


def test_expected_distance_is_the_rms_over_the_covariance() -> None:
    rng = np.random.default_rng(1)
    cov = _random_cov(rng, 0.003)
    e = np.array([0.004, -0.002, 0.001])
    draws = rng.multivariate_normal(np.zeros(3), cov, size=400_000)
    rms = np.sqrt(np.mean(np.sum((e - draws) ** 2, axis=1)))
    assert float(expected_distance(e, np.trace(cov))) == pytest.approx(rms, rel=3e-3)


def _cors(rng: np.random.Generator, k: int) -> list[Cor]:
    return [Cor(rng.normal(size=3) * 0.02 + np.array([0.0, 0.0, 0.03]),
                covariance=_random_cov(rng, 0.002)) for _ in range(k)]


def _sampled(c: Cor, e: np.ndarray) -> np.ndarray:
    """Distances ``‖e - L z_j‖`` over the objective's fixed sample, (..., K)."""
    return sampled_distances(e, covariance_factor(c.covariance), normal_sample())


def _cvar(d: np.ndarray, level: float) -> np.ndarray:
    """Conditional value at risk of sampled distances (..., K) at ``level`` (RU formula)."""
    eta = np.quantile(d, level, axis=-1)
    return eta + np.mean(np.maximum(d - eta[..., None], 0.0), axis=-1) / (1.0 - level)


def test_robust_continuous_plan_minimises_the_tail(device: Device) -> None:
    """The convex program minimises the CVaR; a derivative-free search finds nothing better."""
    rng = np.random.default_rng(2)
    cors = _cors(rng, 2)
    adj = recommend(device, {"right": cors}, stepped=False, objective="mean",
                    uncertainty="robust", confidence=0.9, robust_margin=0.0)
    A = device.kcf_jacobian()["right"]
    cols = [0, 1, 2]
    lo, hi = device.lower[cols], device.upper[cols]

    def cvar(X: np.ndarray) -> np.ndarray:
        X = np.clip(X, lo, hi)
        return np.mean([_cvar(_sampled(c, X @ A[:, cols].T - c.position), 0.9) for c in cors],
                       axis=0)

    got = np.array([adj.full.change[n] for n in ("height", "width_right", "depth_right")])
    res = minimize(lambda x: float(cvar(x[None])[0]), rng.uniform(lo, hi), method="Nelder-Mead",
                   options={"xatol": 1e-9, "fatol": 1e-12, "maxiter": 1500})
    assert float(cvar(got[None])[0]) <= res.fun + 1e-8
    X = got + rng.normal(size=(2000, 3)) * rng.choice([1e-6, 1e-4], (2000, 1))
    assert cvar(X).min() >= float(cvar(got[None])[0]) - 1e-8
    # what the plan reports is the percentile itself at that setting
    q = np.mean([np.quantile(_sampled(c, A[:, cols] @ got - c.position), 0.9) for c in cors])
    assert adj.full.objective == pytest.approx(q, abs=1e-9)


@pytest.mark.parametrize("uncertainty", ["expected", "robust"])
def test_stepped_uncertainty_equals_exhaustive(device: Device, uncertainty: str) -> None:
    rng = np.random.default_rng(7)
    cors = _cors(rng, 3)
    adj = recommend(device, {"right": cors}, objective="worst", uncertainty=uncertainty,  # type: ignore[arg-type]
                    robust_margin=0.0)
    grids = [np.arange(-0.03, 0.0301, 0.01), np.arange(-0.02, 0.0201, 0.005),
             np.arange(-0.02, 0.0201, 0.005)]
    dq = np.array(list(itertools.product(*grids)))  # 567 notch combinations
    A = device.kcf_jacobian()["right"][:, :3]
    values = []
    for c in cors:
        d = _sampled(c, dq @ A.T - c.position)
        values.append(d.mean(axis=-1) if uncertainty == "expected"
                      else np.quantile(d, 0.95, axis=-1))
    best = float(np.max(values, axis=0).min())
    assert adj.full.objective == pytest.approx(best, abs=1e-12)


def test_expected_plan_beats_nominal_on_fresh_draws(device: Device) -> None:
    """Judged by independent draws of the COR error, the expected plan is never worse."""
    rng = np.random.default_rng(11)
    differ = 0
    for _ in range(25):
        cov = _random_cov(rng, 0.006) + np.diag([1e-6, 1e-6, 1e-6])
        cor = Cor(rng.uniform(-0.03, 0.03, 3), covariance=cov)
        plans = {u: recommend(device, {"right": cor}, uncertainty=u).full  # type: ignore[arg-type]
                 for u in ("nominal", "expected")}
        delta = rng.multivariate_normal(np.zeros(3), cov, size=40_000)
        A = device.kcf_jacobian()["right"]
        mean = {}
        for u, p in plans.items():
            dq = np.array([p.change[a.name] for a in device.axes])
            mean[u] = float(np.linalg.norm(A @ dq - cor.position - delta, axis=1).mean())
        differ += plans["nominal"].setting != plans["expected"].setting
        assert mean["expected"] <= mean["nominal"] + 2e-5  # 20 µm: the sample's own error
    assert differ >= 3


def test_a_plan_expected_to_harm_is_not_recommended(device: Device) -> None:
    rng = np.random.default_rng(5)
    stays = 0
    for _ in range(30):  # small misalignments, large and skewed covariances
        M = rng.normal(size=(3, 3)) * rng.choice([0.002, 0.005, 0.01])
        cov = M @ M.T + np.diag(rng.uniform(0, 1e-7, 3))
        cor = Cor(rng.uniform(-0.004, 0.004, 3), covariance=cov)
        adj = recommend(device, {"right": cor})
        before = adj.prediction_before["right"].expected
        after = adj.plan.prediction["right"].expected
        assert after <= before + 1e-6
        if adj.recommended == "none":
            stays += 1
            assert adj.on_body.prediction["right"].expected > before
            assert adj.instructions[0].startswith("leave every scale where it is: the on-body "
                                                  "plan is expected to leave the right shoulder "
                                                  "worse")
            assert adj.to_json()["change_mm"] == {a.name: 0.0 for a in device.axes}
    assert stays >= 1


def test_uncertainty_needs_a_covariance(device: Device) -> None:
    with pytest.raises(AdjustmentError, match="needs a covariance"):
        recommend(device, {"right": np.zeros(3)}, uncertainty="expected")


def test_robust_is_more_cautious_near_a_bound(device: Device) -> None:
    # COR 5 mm beyond the width range, elongated along z: nominal and robust values differ,
    # and the robust value is the 95th percentile of the true misalignment there.
    cov = np.diag([1e-6, 1e-6, 16e-6])
    cor = Cor(np.array([0.0, 0.0, 0.025]), covariance=cov)
    nominal = recommend(device, {"right": [cor]}, stepped=False)
    robust = recommend(device, {"right": [cor]}, stepped=False, uncertainty="robust",
                       robust_margin=0.0)
    assert nominal.full.objective == pytest.approx(0.005, abs=1e-9)
    delta = np.random.default_rng(0).multivariate_normal(np.zeros(3), cov, size=200_000)
    p95 = np.quantile(np.linalg.norm(np.array([0.0, 0.0, 0.005]) - delta, axis=1), 0.95)
    assert robust.full.objective == pytest.approx(p95, rel=0.02)


def test_robust_plan_must_buy_its_margin(device: Device) -> None:
    """``robust`` is recommended only where it lowers the percentile by the margin."""
    from exodesign.adjust.objective import Objective, evaluate
    from exodesign.adjust.recommend import ROBUST_MARGIN
    from exodesign.adjust.targets import side_targets
    from exodesign.device.kinematics import kinematics

    kin = kinematics(device)
    seen = set()
    for seed in (2, 3):  # seeds 0-2 and 6-7 keep the percentile's plan, 3-5 give way
        cors = _cors(np.random.default_rng(seed), 2)
        pure = recommend(device, {"right": cors}, uncertainty="robust", robust_margin=0.0)
        exp = recommend(device, {"right": cors}, uncertainty="expected")
        got = recommend(device, {"right": cors}, uncertainty="robust")
        t = {"right": side_targets(device, "right", pure.cors["right"], pure.current)}

        p95 = [evaluate(Objective("rms", "robust", 0.95),
                        kin.origins(np.array([a.setting[x.name] for x in device.axes])), t)[0]
               for a in (exp, pure)]
        lowered = p95[0] - p95[1]
        assert lowered >= -1e-12                      # the percentile's plan is its optimum
        if lowered >= ROBUST_MARGIN or pure.setting == exp.setting:
            assert got.setting == pure.setting and got.objective.uncertainty == "robust"
            seen.add("robust")
        else:
            assert got.setting == exp.setting and got.objective.uncertainty == "expected"
            assert any("the expected plan is recommended" in w for w in got.warnings)
            seen.add("expected")
    assert seen == {"robust", "expected"}
