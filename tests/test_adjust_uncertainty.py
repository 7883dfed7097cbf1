"""COR uncertainty: expected (RMS) misalignment and the worst case over the confidence ellipsoid."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.optimize import minimize

from exodesign import Device
from exodesign.adjust import Cor, Objective, confidence_scale, recommend, worst_case_distance
from exodesign.adjust.uncertainty import Ellipsoid, expected_distance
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


def test_robust_convex_optimum_equals_direct_minimisation(device: Device) -> None:
    """The LMI program's optimum equals a derivative-free minimisation of the exact worst case."""
    rng = np.random.default_rng(2)
    cors = _cors(rng, 2)
    obj = Objective("mean", "robust", 0.9)
    adj = recommend(device, {"right": cors}, stepped=False, objective="mean",
                    uncertainty="robust", confidence=0.9)
    A = device.kcf_jacobian()["right"]
    cols = [0, 1, 2]
    ells = [Ellipsoid.from_covariance(c.covariance, obj.kappa) for c in cors]
    lo, hi = device.lower[cols], device.upper[cols]

    def f(x: np.ndarray) -> float:
        x = np.clip(x, lo, hi)
        return float(np.mean([worst_case_distance(A[:, cols] @ x - c.position, el.axes, el.semi)
                              for c, el in zip(cors, ells, strict=True)]))

    got = np.array([adj.full.change[n] for n in ("height", "width_right", "depth_right")])
    assert adj.full.objective == pytest.approx(f(got), abs=1e-10)
    res = minimize(f, rng.uniform(lo, hi), method="Nelder-Mead",
                   options={"xatol": 1e-9, "fatol": 1e-12, "maxiter": 1500})
    assert adj.full.objective <= res.fun + 1e-9
    # no feasible point nearby is better (all at once: one vectorised evaluation)
    X = np.clip(got + rng.normal(size=(4000, 3)) * rng.choice([1e-6, 1e-4], (4000, 1)), lo, hi)
    near = np.mean([worst_case_distance(X @ A[:, cols].T - c.position, el.axes, el.semi)
                    for c, el in zip(cors, ells, strict=True)], axis=0)
    assert near.min() >= adj.full.objective - 1e-10


@pytest.mark.parametrize("uncertainty", ["expected", "robust"])
def test_stepped_uncertainty_equals_exhaustive(device: Device, uncertainty: str) -> None:
    rng = np.random.default_rng(7)
    cors = _cors(rng, 3)
    obj = Objective("worst", uncertainty)  # type: ignore[arg-type]
    adj = recommend(device, {"right": cors}, objective="worst", uncertainty=uncertainty)  # type: ignore[arg-type]
    grids = [np.arange(-0.03, 0.0301, 0.01), np.arange(-0.02, 0.0201, 0.005),
             np.arange(-0.02, 0.0201, 0.005)]
    dq = np.array(list(itertools.product(*grids)))  # 567 notch combinations
    A = device.kcf_jacobian()["right"][:, :3]
    values = []
    for c in cors:
        e = dq @ A.T - c.position
        if uncertainty == "expected":
            values.append(expected_distance(e, np.trace(c.covariance)))
        else:
            values.append(worst_case_distance(e, *_axes(c, obj.kappa)))
    best = float(np.max(values, axis=0).min())
    assert adj.full.objective == pytest.approx(best, abs=1e-12)


def _axes(c: Cor, kappa: float) -> tuple[np.ndarray, np.ndarray]:
    ell = Ellipsoid.from_covariance(c.covariance, kappa)
    return ell.axes, ell.semi


def test_uncertainty_needs_a_covariance(device: Device) -> None:
    with pytest.raises(AdjustmentError, match="needs a covariance"):
        recommend(device, {"right": np.zeros(3)}, uncertainty="expected")


def test_robust_is_more_cautious_near_a_bound(device: Device) -> None:
    # COR 5 mm beyond the width range, elongated along z: nominal and robust values differ,
    # and the robust worst case is at least the nominal misalignment plus the smallest semi-axis.
    cov = np.diag([1e-6, 1e-6, 16e-6])
    cor = Cor(np.array([0.0, 0.0, 0.025]), covariance=cov)
    nominal = recommend(device, {"right": [cor]}, stepped=False)
    robust = recommend(device, {"right": [cor]}, stepped=False, uncertainty="robust")
    k = confidence_scale(0.95)
    assert nominal.full.objective == pytest.approx(0.005, abs=1e-9)
    assert robust.full.objective == pytest.approx(0.005 + 4e-3 * k, abs=1e-8)
