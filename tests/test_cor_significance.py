"""Self-calibration and the trial covariance on readings no simulator shaped.

The readings are made here, independently of ``exodesign.simulate``: a spiral in sensor space
(the arm circling while it rises), the exact slide for a sphere, then this file's own errors —
white noise, AR(1) noise on every channel (sensor drift), or a dead band on both angle joints.
Calibration terms must stand out against their block-jackknife SD: slow sensor drift must not
switch them on, real joint play must. The coverage band [0.89, 0.985] over 200 trials holds a
right covariance with probability > 0.999 and rejects one 2× too small or too large (checked
on the same trials).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from exodesign.cor.selfcal import play
from exodesign.cor.sensor_ml import fit_ml

CHI2 = 7.815  # chi-squared, 3 degrees of freedom, 95 %
BAND = (0.89, 0.985)
L_INIT = 0.18
OLD_DEFAULTS = ("backlash_dl", "l_init_error", "theta_offset",
                "migration_x", "migration_y", "migration_z")
"""What ``"auto"`` tried before issue 11's significance change (no angle play)."""


def spiral_angles(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    """phi, theta (rad): four turns of a spiral whose radius grows from 5° to 45°."""
    s = np.linspace(0.0, 1.0, n)
    a = np.radians(5.0 + 40.0 * s)
    w = 2 * np.pi * 4 * s + rng.uniform(0, 2 * np.pi)
    return a * np.sin(w), np.radians(20.0) + a * np.cos(w)


def slide(phi: np.ndarray, theta: np.ndarray, centre: np.ndarray, radius: float) -> np.ndarray:
    """The slide reading (m) that puts the contact point on the sphere."""
    u = np.stack([np.cos(phi) * np.sin(theta), np.sin(phi), np.cos(phi) * np.cos(theta)], 1)
    uc = u @ centre
    return uc + np.sqrt(uc**2 - centre @ centre + radius**2) - L_INIT


def ar1(rng: np.random.Generator, n: int, rho: float, sd: float) -> np.ndarray:
    x = np.empty(n)
    x[0] = sd * rng.standard_normal()
    k = math.sqrt(1 - rho**2) * sd
    for i in range(1, n):
        x[i] = rho * x[i - 1] + k * rng.standard_normal()
    return x


def readings(rng: np.random.Generator, n: int, errors: str, rho: float = 0.9
             ) -> tuple[np.ndarray, np.ndarray]:
    """(readings (n, 3), true centre (3,)) with the named errors (``rho``: the drift's lag-1)."""
    centre = rng.uniform(-0.02, 0.02, 3)
    phi, theta = spiral_angles(rng, n)
    dl = slide(phi, theta, centre, 0.175)
    white = np.array([math.radians(0.1), math.radians(0.1), 1e-4])
    if errors == "play":  # dead bands of 0.6° on both angle joints, the sensors behind them
        half = math.radians(0.6)
        phi, theta = play(phi, half), play(theta, half)
    r = np.stack([phi, theta, dl], axis=1) + white * rng.standard_normal((n, 3))
    if errors == "drift":  # AR(1) on every channel: 0.3° / 0.3 mm
        r += np.stack([ar1(rng, n, rho, sd) for sd in
                       (math.radians(0.3), math.radians(0.3), 3e-4)], axis=1)
    return r, centre


def test_sensor_drift_does_not_switch_calibration_on(device):
    rng = np.random.default_rng(7)
    kept = []
    for _ in range(30):
        r, _ = readings(rng, 1500, "drift", rho=0.98)  # correlation time ~100 samples
        fit = fit_ml(device, "right", r, l_init=L_INIT)
        kept.append(bool(fit.calibration))
    # The rule before (a white-noise test with the variance scaled by sqrt(tau)) kept a term
    # in 7 of these 30.
    assert sum(kept) <= 2, f"calibration switched on in {sum(kept)} of 30 drift trials"


def test_joint_play_is_found_and_halves_the_error(device):
    rng = np.random.default_rng(8)
    found, err, err_old = 0, [], []
    for _ in range(10):
        r, centre = readings(rng, 1500, "play")
        fit = fit_ml(device, "right", r, l_init=L_INIT)
        old = fit_ml(device, "right", r, l_init=L_INIT, calibrate=OLD_DEFAULTS)
        widths = [math.degrees(v) for k, v in fit.calibration.items() if k.startswith("backlash")]
        found += bool(widths)
        # The fit sees 0.4-0.5° of the 0.6° band: its regressor (the direction of motion)
        # switches over a few samples at a reversal, the mechanism over the whole band.
        assert all(0.35 < w < 0.65 for w in widths), widths
        err.append(np.linalg.norm(fit.centre - centre))
        err_old.append(np.linalg.norm(old.centre - centre))
    assert found >= 7
    assert np.median(err) < 0.5 * np.median(err_old)


def _squared_distances(device, errors: str, calibrate: str, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    q = []
    for _ in range(200):
        r, centre = readings(rng, 600, errors)
        fit = fit_ml(device, "right", r, l_init=L_INIT, calibrate=calibrate)
        e = fit.centre - centre
        q.append(float(e @ np.linalg.solve(fit.covariance, e)))
    return np.asarray(q)


@pytest.mark.parametrize("errors", ["white", "drift"])
def test_trial_coverage_catches_half_and_double(device, errors):
    q = _squared_distances(device, errors, "auto", 11)
    coverage = float(np.mean(q <= CHI2))
    assert BAND[0] <= coverage <= BAND[1], coverage
    assert np.mean(q / 0.5 <= CHI2) < BAND[0]   # covariance halved: caught
    assert np.mean(q / 2.0 <= CHI2) > BAND[1]   # covariance doubled: caught


def test_play_left_out_of_the_model_widens_the_ellipsoid(device):
    # The dead band biases the centre alike in every time block; with the play terms kept out
    # of the model, only the discrepancy test can see it. One-sided: the widening is
    # conservative here (the ellipsoid halved still holds 95 % of these trials).
    q = _squared_distances(device, "play", "none", 11)
    assert np.mean(q <= CHI2) >= BAND[0]
