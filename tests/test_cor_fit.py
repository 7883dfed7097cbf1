import math

import numpy as np
import pytest

from exodesign.cor import METHODS, fit_points, fit_trial
from exodesign.cor.algebraic import hyper, kasa
from exodesign.cor.segments import fit_segments
from exodesign.exceptions import FitError
from exodesign.simulate import simulate_trial

CORS = [np.array(v) * 1e-3 for v in ([0.0, 0.0, 0.0], [12.0, -7.0, 20.0], [-24.0, 5.0, -16.0])]


@pytest.mark.parametrize("side", ["right", "left"])
@pytest.mark.parametrize("cor", CORS, ids=["zero", "pos", "neg"])
def test_exact_recovery_3d_trials(device, side, cor):
    trial = simulate_trial(device, side, cor, protocol="spiral", errors="none", seed=1,
                           n_samples=300)
    r = trial.truth["radius_mm"] * 1e-3
    for method in METHODS:
        fit = fit_trial(trial, device, method=method)
        assert fit.fully_observable
        np.testing.assert_allclose(fit.centre, cor, atol=1e-9, err_msg=method)
        assert fit.radius == pytest.approx(r, abs=1e-9)
        assert fit.misalignment == pytest.approx(np.linalg.norm(cor), abs=1e-9)


@pytest.mark.parametrize("side", ["right", "left"])
def test_planar_trial_recovers_in_plane_and_nulls_the_normal(device, side):
    cor = np.array([8.0, -4.0, 0.0]) * 1e-3
    trial = simulate_trial(device, side, cor, protocol="planar", errors="none", seed=2,
                           n_samples=200)
    for method in METHODS:
        fit = fit_trial(trial, device, method=method)
        assert fit.observable.tolist() == [True, True, False]
        np.testing.assert_allclose(fit.centre[:2], cor[:2], atol=1e-9)
        assert math.isnan(fit.centre[2]) and math.isnan(fit.covariance[2, 2])
        js = fit.to_json()
        assert js["cor_mm"][2] is None and js["observable"] == ["x", "y"]
        assert any("not observable along z" in w for w in js["warnings"])
        assert js["misalignment_mm"] is None


def test_planar_with_noise_still_nulls_the_normal(device):
    trial = simulate_trial(device, "right", [0.01, 0.0, 0.0], protocol="planar",
                           errors="noise", seed=3, n_samples=400)
    assert fit_trial(trial, device).observable.tolist() == [True, True, False]


def test_pure_cone_leaves_its_axis_unobservable(device):
    trial = simulate_trial(device, "right", [0.01, -0.005, 0.008], protocol="cone",
                           errors="none", seed=1, n_samples=300)
    fit = fit_trial(trial, device)
    assert fit.observable_basis.shape[1] == 2
    axis = np.asarray(trial.truth["cone_axis_kcf"], dtype=float)
    assert np.linalg.norm(fit.observable_basis.T @ axis) < 1e-6


@pytest.mark.parametrize("method", ["kasa", "hyper", "geometric", "ml", "robust"])
def test_exact_recovery_points_3d_and_2d(method):
    rng = np.random.default_rng(4)
    c = np.array([0.02, -0.01, 0.03])
    v = rng.normal(size=(50, 3))
    v /= np.linalg.norm(v, axis=1)[:, None]
    fit = fit_points(c + 0.15 * v, method=method)
    np.testing.assert_allclose(fit.centre, c, atol=1e-10)
    a = rng.uniform(0, 2 * np.pi, 40)
    circle = c + 0.1 * np.stack([np.cos(a), np.zeros_like(a), np.sin(a)], axis=1)
    fit2 = fit_points(circle, method=method)
    assert fit2.observable.tolist() == [True, False, True]
    np.testing.assert_allclose(fit2.centre[[0, 2]], c[[0, 2]], atol=1e-10)
    assert fit2.to_json()["cor_mm"][1] is None


def test_algebraic_fits_are_frame_invariant():
    rng = np.random.default_rng(5)
    P = rng.normal(size=(30, 3))
    P = 0.2 * P / np.linalg.norm(P, axis=1)[:, None] + rng.normal(0, 1e-3, (30, 3))
    shift = np.array([1.0, -2.0, 3.0])
    for f in (kasa, hyper):
        np.testing.assert_allclose(f(P + shift).centre, f(P).centre + shift, atol=1e-9)


def test_unknown_method_and_option_are_named():
    P = [*np.eye(3).tolist(), [0.0, 0.0, -1.0]]
    with pytest.raises(FitError, match="unknown method 'nope'; methods are kasa"):
        fit_points(P, method="nope")
    with pytest.raises(FitError, match="unknown option"):
        fit_points(P, wobble=1)
    with pytest.raises(FitError, match="at least 4"):
        fit_points(P[:3])
    with pytest.raises(FitError, match="line"):
        fit_points([[0, 0, i] for i in range(6)])


def test_self_calibration_recovers_slide_backlash(device):
    from exodesign.simulate import Backlash, ErrorModel
    model = ErrorModel("bl", (Backlash(width_mm=2.0),), "backlash only")
    trial = simulate_trial(device, "right", [0.012, -0.008, 0.015], protocol="spiral",
                           errors=model, seed=1, n_samples=1000)
    plain = fit_trial(trial, device, calibrate="none")
    cal = fit_trial(trial, device)
    assert cal.calibration["backlash_dl"] == pytest.approx(2e-3, abs=2e-4)
    truth = np.array([0.012, -0.008, 0.015])
    assert cal.error(truth) < 0.25 * plain.error(truth)
    assert "theta_offset" in cal.calibration_dropped


def test_segments_give_cors_near_truth(device):
    cor = np.array([0.01, -0.006, 0.012])
    trial = simulate_trial(device, "right", cor, protocol="spiral", errors="none",
                           seed=1, n_samples=800)
    seg = fit_segments(trial, device, window_deg=60.0)
    assert seg.n_segments >= 4
    np.testing.assert_allclose(seg.centres, np.tile(cor, (seg.n_segments, 1)), atol=1e-8)
    assert seg.rms_spread < 1e-8
    assert len(seg.to_json()["segment_cors_mm"]) == seg.n_segments
    with pytest.raises(FitError, match="window_deg"):
        fit_segments(trial, device, window_deg=0.0)


def test_a_stated_zero_tolerance_enters_ml_and_is_named_by_the_point_fits(device):
    trial = simulate_trial(device, "right", [0.01, -0.005, 0.008], errors="field", seed=4,
                           n_samples=800)
    assert trial.zero_sd == pytest.approx(math.radians(1.0))
    stated = fit_trial(trial, device)
    trusted = fit_trial(trial, device, zero_sd_deg=0.0)
    assert stated.quality.zero_sd == pytest.approx(math.radians(1.0))
    assert trusted.quality.zero_sd == 0.0 and trusted.quality.tolerance_sd == 0.0
    assert stated.quality.tolerance_sd > 1e-4  # the zeros' first-order effect, in the cov
    assert {"phi_offset", "theta_offset"} <= set(stated.systematic)
    assert not {"phi_offset", "theta_offset"} & set(trusted.systematic)
    for method in ("kasa", "hyper", "geometric"):
        fit = fit_trial(trial, device, method=method)
        assert any("zero_sd_deg" in w and f"the {method} fit leaves" in w
                   for w in fit.warnings)
        with pytest.raises(FitError, match="zero_sd_deg applies to the sensor-space fits"):
            fit_trial(trial, device, method=method, zero_sd_deg=1.0)
