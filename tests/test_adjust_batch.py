"""recommend_batch: many shoulders at once, equal to recommend() one by one."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import lsq_linear

from exodesign import Device
from exodesign.adjust import recommend, recommend_batch
from exodesign.adjust.batch import BoxLsq
from exodesign.exceptions import AdjustmentError


def _population(device: Device, n: int, seed: int) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    o = device.kcf_origin()
    return {s: o[s] + rng.normal(size=(n, 3)) * 0.025 for s in ("right", "left")}


@pytest.mark.parametrize("objective", ["worst", "mean", "rms"])
def test_stepped_batch_equals_recommend(device: Device, objective: str) -> None:
    h = _population(device, 12, 1)
    batch = recommend_batch(device, h, objective=objective)  # type: ignore[arg-type]
    o = device.kcf_origin()
    for i in range(12):
        adj = recommend(device, {s: h[s][i] - o[s] for s in h}, objective=objective)  # type: ignore[arg-type]
        np.testing.assert_allclose(batch.setting[i],
                                   [adj.full.setting[n] for n in device.axis_names], atol=1e-12)
        assert batch.objective[i] == pytest.approx(adj.full.objective, abs=1e-12)
        for s in h:
            assert batch.residual[s][i] == pytest.approx(adj.full.residual[s], abs=1e-12)


@pytest.mark.parametrize("objective", ["worst", "mean", "rms"])
def test_continuous_batch_equals_the_convex_program(device: Device, objective: str) -> None:
    h = _population(device, 8, 2)
    h["right"][0] = device.kcf_origin()["right"] + [0.0, -0.010, 0.0]  # a flat-height case
    h["left"][0] = device.kcf_origin()["left"] + [0.0, 0.006, 0.0]
    batch = recommend_batch(device, h, objective=objective, stepped=False)  # type: ignore[arg-type]
    o = device.kcf_origin()
    for i in range(8):
        adj = recommend(device, {s: h[s][i] - o[s] for s in h}, objective=objective,  # type: ignore[arg-type]
                        stepped=False)
        # both stay within the tie band of the optimum; where the objective is flat to second
        # order the tie-break point moves with the band's last digits (1e-5 m here)
        assert batch.objective[i] == pytest.approx(adj.full.objective, abs=1e-9)
        np.testing.assert_allclose(batch.setting[i],
                                   [adj.full.setting[n] for n in device.axis_names], atol=1e-5)


def test_unilateral_continuous_batch_equals_lsq_linear(device: Device) -> None:
    h = _population(device, 20, 3)["left"]
    batch = recommend_batch(device, {"left": h}, stepped=False)
    cols = [0, 3, 4]
    A = device.kcf_jacobian()["left"][:, cols]
    o = device.kcf_origin()["left"]
    for i in range(20):
        ref = lsq_linear(A, h[i] - o, bounds=(device.lower[cols], device.upper[cols]),
                         method="bvls", tol=1e-15)
        np.testing.assert_allclose(batch.setting[i, cols], ref.x, atol=1e-12)
    assert np.all(batch.setting[:, [1, 2]] == 0.0)  # right axes held


def test_box_lsq_is_exact_on_random_problems() -> None:
    rng = np.random.default_rng(4)
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    for k, orthogonal in ((1, False), (2, False), (3, False), (2, True), (3, True)):
        A = Q[:, :k] * rng.uniform(0.5, 2.0, k) if orthogonal else rng.normal(size=(3, k))
        assert BoxLsq(A, -np.ones(k), np.ones(k)).separable == (orthogonal or k == 1)
        lo, hi = -rng.uniform(0.1, 1, k), rng.uniform(0.1, 1, k)
        b = rng.normal(size=(30, 3)) * 2
        x, r = BoxLsq(A, lo, hi).solve(b)
        for i in range(30):
            ref = lsq_linear(A, b[i], bounds=(lo, hi), method="bvls", tol=1e-15)
            np.testing.assert_allclose(x[i], ref.x, atol=1e-10)
            assert r[i] == pytest.approx(np.linalg.norm(A @ ref.x - b[i]), abs=1e-12)


def test_redesigned_ranges_and_kcf_frame(device: Device) -> None:
    h = _population(device, 50, 5)
    base = recommend_batch(device, h)
    wide = recommend_batch(device, h, lower=device.lower * 2, upper=device.upper * 2)
    assert np.all(wide.objective <= base.objective + 1e-12)
    assert np.any(wide.objective < base.objective - 1e-6)
    o = device.kcf_origin()
    kcf = recommend_batch(device, {s: h[s] - o[s] for s in h}, frame="kcf")
    np.testing.assert_allclose(kcf.setting, base.setting)
    assert base.at_bound.shape == (50, 5) and base.at_bound.any()


def test_batch_bad_inputs(device: Device) -> None:
    h = _population(device, 3, 6)
    bad = {"right": h["right"].copy()}
    bad["right"][1, 2] = np.nan
    with pytest.raises(AdjustmentError, match="row 1 is not finite"):
        recommend_batch(device, bad)
    with pytest.raises(AdjustmentError, match="same number of rows"):
        recommend_batch(device, {"right": h["right"], "left": h["left"][:2]})
    with pytest.raises(AdjustmentError, match="lower <= upper"):
        recommend_batch(device, h, lower=device.upper, upper=device.lower)
    with pytest.raises(AdjustmentError, match=r"\(n, 3\)"):
        recommend_batch(device, {"right": h["right"][:, :2]})
    with pytest.raises(AdjustmentError, match="frame"):
        recommend_batch(device, h, frame="world")


def test_rotary_device_batch(device: Device) -> None:
    from pathlib import Path

    tilt = Device.load(Path(__file__).parent / "data" / "lucy_tilt.toml")
    h = _population(tilt, 4, 7)
    with pytest.raises(AdjustmentError, match="all prismatic"):
        recommend_batch(tilt, h, stepped=False)
    batch = recommend_batch(tilt, {"right": h["right"]})
    o = tilt.kcf_origin()["right"]
    for i in range(4):
        adj = recommend(tilt, {"right": h["right"][i] - o})
        assert batch.objective[i] == pytest.approx(adj.full.objective, abs=1e-12)
