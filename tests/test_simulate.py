"""simulate_trial: the closed chain, ground truth, determinism, limits, protocol geometry."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from exodesign import Device, SimulationError
from exodesign.simulate import (
    PROTOCOLS,
    Cone,
    Spiral,
    ZeroOffset,
    csv_truth,
    simulate_trial,
)
from exodesign.trial import trial_csv_text

DATA = Path(__file__).parent / "data"
TOL_M = 1e-12  # 1e-9 mm


@pytest.fixture(scope="module")
def offset_device() -> Device:
    return Device.load(DATA / "sim_offset.toml")


def sphere_error(device: Device, trial, cor) -> float:
    """Largest | |P - c| - r | (m) of the trial's readings turned back into contact points."""
    P = device.contact_points(trial.side, trial.phi, trial.theta, trial.d_l, l_init=trial.l_init)
    return float(np.abs(np.linalg.norm(P - np.asarray(cor), axis=1)
                        - trial.truth["radius_mm"] * 1e-3).max())


@pytest.mark.parametrize("side", ["right", "left"])
@pytest.mark.parametrize("protocol", list(PROTOCOLS))
def test_noise_free_readings_lie_on_the_sphere(device, side, protocol):
    cor = np.array([0.024, 0.005, -0.016])
    trial = simulate_trial(device, side, cor, protocol=protocol, errors="none", seed=1,
                           n_samples=300)
    assert sphere_error(device, trial, cor) < TOL_M
    assert trial.truth["cor_kcf_mm"] == pytest.approx(cor * 1e3)
    r0 = np.linalg.norm(device.contact_points(side, [np.radians(
        trial.truth["protocol_params"]["start_phi_deg"])], [np.radians(
            trial.truth["protocol_params"]["start_theta_deg"])], [0.0])[0] - cor)
    assert trial.truth["radius_mm"] == pytest.approx(r0 * 1e3, abs=1e-9)


@pytest.mark.parametrize("side", ["right", "left"])
@pytest.mark.parametrize("protocol", ["spiral", "paper-circle", "planar", "cone"])
def test_offset_axes_device_readings_lie_on_the_sphere(device, offset_device, side, protocol):
    cor = np.array([-0.015, 0.007, 0.02])
    trial = simulate_trial(offset_device, side, cor, protocol=protocol, errors="none",
                           seed=2, n_samples=300)
    assert sphere_error(offset_device, trial, cor) < TOL_M
    # The offsets matter: the same readings through the default chain are mm off the sphere.
    assert sphere_error(device, trial, cor) > 1e-3


@settings(max_examples=25, deadline=None)
@given(cor_mm=st.tuples(*[st.floats(-30, 30)] * 3),
       start_phi=st.floats(-20, 20), start_theta=st.floats(0, 60),
       side=st.sampled_from(["right", "left"]))
def test_sphere_property_for_random_cors_and_start_poses(device, cor_mm, start_phi,
                                                         start_theta, side):
    cor = np.array(cor_mm) * 1e-3
    proto = Spiral(start_phi_deg=start_phi, start_theta_deg=start_theta, half_angle_deg=30)
    trial = simulate_trial(device, side, cor, protocol=proto, errors="none", n_samples=60)
    assert sphere_error(device, trial, cor) < TOL_M


def test_noise_free_measured_equals_truth_and_metadata(device):
    setting = {"width_right": 0.01, "height": -0.02}
    trial = simulate_trial(device, "right", [0.01, 0.0, 0.0], errors="none", seed=4,
                           n_samples=50, rate_hz=50.0, setting=setting)
    np.testing.assert_array_equal(trial.phi, trial.truth["phi_true_rad"])
    np.testing.assert_array_equal(trial.d_l, trial.truth["dl_true_m"])
    np.testing.assert_allclose(trial.time, np.arange(50) / 50.0)
    assert trial.l_init == device.l_init
    assert trial.setting == device.check_setting(setting)
    origin = device.kcf_origin(setting)["right"]
    np.testing.assert_allclose(trial.truth["cor_torso_mm"], (origin + np.array([0.01, 0, 0])) * 1e3,
                               atol=1e-9)
    assert {"protocol", "errors", "seed", "radius_mm", "l_init_true_mm"} <= set(trial.truth)


def test_cor_in_torso_frame_is_the_same_trial(device):
    setting = {"depth_left": -0.015}
    cor = np.array([0.005, -0.01, 0.012])
    a = simulate_trial(device, "left", cor, seed=5, n_samples=80, setting=setting)
    torso = device.kcf_origin(setting)["left"] + cor
    b = simulate_trial(device, "left", cor_torso=torso, seed=5, n_samples=80, setting=setting)
    np.testing.assert_allclose(b.readings, a.readings, atol=1e-12)
    np.testing.assert_allclose(b.truth["cor_kcf_mm"], cor * 1e3, atol=1e-9)


def test_same_seed_same_bytes_and_different_seeds_differ(device):
    def text(seed: int) -> str:
        t = simulate_trial(device, "right", [0.01, 0.002, -0.005], errors="field", seed=seed,
                           n_samples=200)
        return trial_csv_text(dataclasses.replace(t, truth=csv_truth(t.truth)))
    assert text(7) == text(7)
    a, b = (simulate_trial(device, "right", [0.01, 0, 0], seed=s, n_samples=200)
            for s in (7, 8))
    assert not np.allclose(a.phi, b.phi)
    assert np.abs(a.d_l - b.d_l).max() > 1e-4


def test_csv_truth_drops_the_per_sample_arrays(device):
    t = simulate_trial(device, "right", [0.01, 0, 0], n_samples=20)
    kept = csv_truth(t.truth)
    assert "contact_true_m" in t.truth and "contact_true_m" not in kept
    assert not any(isinstance(v, np.ndarray) for v in kept.values())
    assert kept["cor_kcf_mm"] == pytest.approx([10.0, 0.0, 0.0])


# --------------------------------------------------------------------------- reading limits
def test_protocol_leaving_the_reading_limits_raises(device):
    with pytest.raises(SimulationError, match=r"protocol 'spiral' needs theta = -6\d\.\d\d deg "
                                              r".* outside the device's range \[-60.0, 135.0\]"):
        simulate_trial(device, "right", [0, 0, 0], start_theta_deg=-20, errors="none")
    with pytest.raises(SimulationError, match=r"needs d_l = .* mm .* outside"):
        simulate_trial(device, "right", [0.06, 0.0, 0.0], protocol="spiral", errors="none")


def test_errors_pushing_a_reading_past_its_limit_raise(device):
    proto = Cone(start_theta_deg=90.0, half_angle_deg=44.0, turns=1.0)  # theta up to 134°
    t = simulate_trial(device, "right", [0, 0, 0], protocol=proto, errors="none", n_samples=201)
    assert np.degrees(t.theta.max()) == pytest.approx(134.0)
    with pytest.raises(SimulationError,
                       match=r"error model 'zero-offset' pushes theta = 135\.\d\d deg at sample"):
        simulate_trial(device, "right", [0, 0, 0], protocol=proto, n_samples=201,
                       errors=ZeroOffset(theta_deg=2.0))


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"protocol": "nope"}, r"unknown protocol 'nope'; protocols are spiral, paper-circle"),
    ({"errors": "nope"}, r"unknown error model 'nope'; presets are none, noise"),
    ({"turn": 3}, r"protocol 'spiral': unknown parameter\(s\) turn; parameters are"),
    ({"half_angle_deg": 95}, r"protocol 'spiral': half_angle_deg must be a number in \[1, 89\]"),
    ({"seed": -1}, r"seed must be an integer >= 0"),
    ({"n_samples": 3}, r"n_samples must be an integer >= 5"),
    ({"rate_hz": 0.0}, r"rate_hz must be between"),
    ({"cor_torso": [0, 0, 0]}, r"exactly one of them"),
    ({"protocol": Cone(), "turns": 2}, r"given with a protocol object"),
])
def test_bad_arguments_are_one_line_simulation_errors(device, kwargs, message):
    with pytest.raises(SimulationError, match=message) as info:
        simulate_trial(device, "right", [0.0, 0.0, 0.0], **kwargs)
    assert "\n" not in str(info.value)


def test_bad_cor_and_side(device):
    with pytest.raises(SimulationError, match="cor_kcf must be three finite numbers"):
        simulate_trial(device, "right", [0.0, np.nan, 0.0])
    with pytest.raises(SimulationError, match="side must be 'right' or 'left'"):
        simulate_trial(device, "up", [0.0, 0.0, 0.0])  # type: ignore[arg-type]


# --------------------------------------------------------------------------- observability
def _information_singular_values(P: np.ndarray, cor: np.ndarray) -> np.ndarray:
    """Singular values of the geometric sphere fit's Jacobian d|P - c| - r / d(c, r)."""
    n = (P - cor) / np.linalg.norm(P - cor, axis=1, keepdims=True)
    return np.linalg.svd(np.hstack([-n, -np.ones((len(P), 1))]), compute_uv=False)


@pytest.mark.parametrize("side", ["right", "left"])
def test_planar_motion_stays_in_its_plane(device, offset_device, side):
    for dev in (device, offset_device):
        t = simulate_trial(dev, side, [0.015, -0.004, 0.006], protocol="planar",
                           errors="none", n_samples=200)
        np.testing.assert_allclose(t.theta, np.radians(90.0), atol=1e-12)
        normal = np.array(t.truth["plane_normal_kcf"])
        P = dev.contact_points(side, t.phi, t.theta, t.d_l)
        assert np.ptp(P @ normal) < 1e-12
        assert np.ptp(t.phi) > np.radians(80)  # and it really moves
    # default device: the plane is the KCF's X-Y plane (the paper's 2D presets)
    np.testing.assert_allclose(normal, [0, 0, 1], atol=1e-12)


def test_cone_leaves_the_cor_unobservable_along_its_axis(device):
    cor = np.array([0.01, 0.004, -0.008])
    t = simulate_trial(device, "right", cor, protocol="cone", errors="none", n_samples=200)
    axis = np.array(t.truth["cone_axis_kcf"])
    P = t.truth["contact_true_m"]
    assert np.ptp((P - cor) @ axis) < 1e-12  # one circle ...
    for delta in (0.01, -0.02):  # ... so spheres centred anywhere on the axis fit exactly
        d = np.linalg.norm(P - (cor + delta * axis), axis=1)
        assert np.ptp(d) < 1e-12
    side_step = np.cross(axis, [0, 1, 0])
    d = np.linalg.norm(P - (cor + 0.01 * side_step / np.linalg.norm(side_step)), axis=1)
    assert np.ptp(d) > 1e-3
    s = _information_singular_values(P, cor)
    assert s[-1] / s[0] < 1e-6


def test_default_protocol_makes_the_cor_observable(device):
    cor = np.array([0.01, 0.004, -0.008])
    t = simulate_trial(device, "right", cor, errors="none")
    s = _information_singular_values(t.truth["contact_true_m"], cor)
    assert s[-1] / s[0] > 0.01
    s_circle = _information_singular_values(simulate_trial(
        device, "right", cor, protocol="paper-circle", errors="none").truth["contact_true_m"],
        cor)
    assert s_circle[-1] / s_circle[0] > 1e-3  # weakly, through the radial legs and dips


def test_truth_carries_the_time_averaged_cor_under_migration(device, tmp_path):
    from exodesign.simulate import csv_truth
    from exodesign.trial import read_trial_csv, write_trial_csv

    trial = simulate_trial(device, "right", np.array([0.010, 0.0, 0.0]), errors="field",
                           n_samples=200, seed=0)
    mean = np.asarray(trial.truth["cor_path_m"]).mean(axis=0) * 1e3
    assert np.allclose(trial.truth["cor_kcf_mean_mm"], mean, atol=1e-9)
    assert np.linalg.norm(mean - np.asarray(trial.truth["cor_kcf_mm"])) > 0.01  # it migrates
    path = tmp_path / "t.csv"
    write_trial_csv(dataclasses.replace(trial, truth=csv_truth(trial.truth)), path)
    back = read_trial_csv(path, device=device)
    assert np.allclose(back.truth["cor_kcf_mean_mm"], mean, atol=1e-9)
