"""Self-calibration and the trial covariance on readings no simulator shaped.

The readings are made here, independently of ``exodesign.simulate`` and of the fit's own
error models: a spiral in sensor space (the arm circling while it rises), the exact slide for a
sphere, then this file's own errors — white noise, AR(1) noise on every channel (sensor drift,
``tests/time_series.py``), or a dead band on both angle joints (``time_series.dead_band``, not
the fit's ``selfcal.play``).
Calibration terms must stand out against their block-jackknife SD: slow sensor drift must not
switch them on, real joint play must. Over 300 trials the trial covariance's reference band
(``tests/calibration.py``) holds a right covariance with probability 0.999 and rejects one 0.7×
or 1.4× the right one (checked on the same trials); the coverage band [0.89, 0.985] (200
trials) holds a right covariance with probability > 0.999.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from calibration import CHI2, COVERAGE_BAND, assert_calibrated
from time_series import ar1, dead_band

from exodesign.cor import fit_trial
from exodesign.cor.quality import ACTIONABLE_SHIFT
from exodesign.cor.sensor_ml import fit_ml
from exodesign.exceptions import FitError
from exodesign.trial import Trial

BAND = COVERAGE_BAND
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


def readings(rng: np.random.Generator, n: int, errors: str, rho: float = 0.9
             ) -> tuple[np.ndarray, np.ndarray]:
    """(readings (n, 3), true centre (3,)) with the named errors (``rho``: the drift's lag-1)."""
    centre = rng.uniform(-0.02, 0.02, 3)
    phi, theta = spiral_angles(rng, n)
    dl = slide(phi, theta, centre, 0.175)
    white = np.array([math.radians(0.1), math.radians(0.1), 1e-4])
    if errors == "play":  # dead bands of 0.6° on both angle joints, the sensors behind them
        half = math.radians(0.6)
        phi, theta = dead_band(phi, half), dead_band(theta, half)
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


def delayed_slide_readings(rng: np.random.Generator, n: int, delay_s: float, back: bool
                           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(readings (n, 3), times (n,) s, centre): the slide reads the contact ``delay_s`` late.

    A spiral (out, and with ``back`` out and back along it, turning the other way) at 100 Hz;
    the slide reading at ``t`` is the exact slide of the pose at ``t − delay_s``.
    """
    centre = rng.uniform(-0.02, 0.02, 3)
    t = np.arange(n) * 0.01
    w0 = rng.uniform(0, 2 * np.pi)

    def angles(time: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        s = np.clip(time / t[-1], 0.0, 1.0)
        u = 1.0 - np.abs(2.0 * s - 1.0) if back else s
        a = np.radians(5.0 + 40.0 * u)
        w = 2 * np.pi * (2.5 if back else 4.0) * u + w0
        return a * np.sin(w), np.radians(20.0) + a * np.cos(w)

    phi, theta = angles(t)
    dl = slide(*angles(t - delay_s), centre, 0.175)
    white = np.array([math.radians(0.1), math.radians(0.1), 1e-4])
    return np.stack([phi, theta, dl], axis=1) + white * rng.standard_normal((n, 3)), t, centre


def test_slide_lag_is_measured_where_the_motion_turns_back(device):
    rng = np.random.default_rng(9)
    no_lag = (*OLD_DEFAULTS, "backlash_phi", "backlash_theta")
    for _ in range(5):
        r, t, centre = delayed_slide_readings(rng, 2000, 0.06, back=True)
        fit = fit_ml(device, "right", r, l_init=L_INIT, time=t)
        plain = fit_ml(device, "right", r, l_init=L_INIT, time=t, calibrate=no_lag)
        assert fit.calibration["lag_dl"] == pytest.approx(0.06, abs=0.005)
        # Out and back, the lag's rotations of the COR cancel, but the plain fit's residuals
        # follow the motion (correlation time ~50 samples) and its SDs are ~1 mm; modelled,
        # the residuals are nearly white again and the SDs a few tenths of a millimetre.
        assert fit.error(centre) < 2e-4
        assert plain.quality.correlation_time > 5.0 * fit.quality.correlation_time
        assert np.sqrt(np.trace(fit.covariance)) < 0.2 * np.sqrt(np.trace(plain.covariance))
        assert fit.to_json()["calibration"]["lag_dl_ms"] == pytest.approx(60.0, abs=5.0)


def rc_lagged(time: np.ndarray, x: np.ndarray, tau_s: float) -> np.ndarray:
    """``x`` through ``tau ẏ + y = x`` (a first-order lag), exact for ``x`` linear per step."""
    y = np.empty_like(x)
    y[0] = x[0]
    for k in range(1, x.size):
        dt = time[k] - time[k - 1]
        slope = (x[k] - x[k - 1]) / dt
        y[k] = x[k] - tau_s * slope + (y[k - 1] - x[k - 1] + tau_s * slope) * math.exp(-dt / tau_s)
    return y


def test_the_lag_form_decides_what_an_estimated_lag_leaves_of_the_cor(device):
    # Out and back the lag is estimated (about 50 ms either way); the lag term is exact for a
    # first-order lag and the first-order part of a delay. Taken as the wrong form, the COR
    # is biased well outside its ellipsoid; taken as its own form or as "either" (the
    # default), it is inside on average (bands: the mean of 5 chi2(3) exceeds 7 with
    # probability 0.002 for a right covariance).
    mean_q: dict[tuple[str, str], float] = {}
    for truth in ("delay", "first-order"):
        qs: dict[str, list[float]] = {"first-order": [], "delay": [], "either": []}
        for seed in range(20, 25):
            rng = np.random.default_rng(seed)
            if truth == "delay":
                r, t, centre = delayed_slide_readings(rng, 2000, 0.05, back=True)
            else:
                r, t, centre = delayed_slide_readings(rng, 2000, 0.0, back=True)
                r[:, 2] = rc_lagged(t, r[:, 2], 0.05)
            for form in qs:
                fit = fit_ml(device, "right", r, l_init=L_INIT, time=t, lag_form=form)
                lag = fit.calibration["lag_dl"]
                assert lag == pytest.approx(0.05, abs=0.006)
                share = {"first-order": 0.0, "delay": 1.0, "either": 0.5}[form]
                assert fit.quality.lag_form == form
                assert fit.quality.lag_curvature == pytest.approx(share * lag**2, rel=1e-3)
                e = fit.centre - centre
                qs[form].append(float(e @ np.linalg.solve(fit.covariance, e)))
        mean_q.update({(truth, form): float(np.mean(q)) for form, q in qs.items()})
    assert mean_q["delay", "first-order"] > 8.0 and mean_q["first-order", "delay"] > 8.0, mean_q
    for truth in ("delay", "first-order"):
        assert mean_q[truth, truth] < 7.0 and mean_q[truth, "either"] < 7.0, mean_q
    with pytest.raises(FitError, match="lag_form"):
        fit_ml(device, "right", r, l_init=L_INIT, time=t, lag_form="skew")


def test_slide_lag_on_a_one_way_spiral_is_not_told_from_the_cor(device):
    # Circling one way, a lag is (to first order) a rotation of the COR about the motion's
    # axis: the fit cannot see it and says why; the COR is off by about a millimetre.
    rng = np.random.default_rng(10)
    r, t, centre = delayed_slide_readings(rng, 2000, 0.06, back=False)
    fit = fit_ml(device, "right", r, l_init=L_INIT, time=t)
    assert "lag_dl" not in fit.calibration
    assert fit.calibration_dropped["lag_dl"].startswith(("confounded", "too uncertain",
                                                          "not significant"))
    e = fit.centre - centre
    assert e @ np.linalg.solve(fit.covariance, e) > 50.0  # far outside its ellipsoid
    # A declared timing tolerance puts the lag's effect in the covariance.
    declared = fit_ml(device, "right", r, l_init=L_INIT, time=t, lag_sd=0.06)
    e = declared.centre - centre
    assert e @ np.linalg.solve(declared.covariance, e) < CHI2
    without_times = fit_ml(device, "right", r, l_init=L_INIT)
    assert without_times.calibration_dropped["lag_dl"] == "no sample times"


def test_a_lag_the_motion_cannot_show_is_kept_with_its_effect_and_not_warned_of(device):
    # No lag at all: on a one-way spiral the fit keeps in quality what 10 ms of lag would do
    # to the COR, unseen (a few tenths of a mm here), and warns of nothing: whether it matters
    # is the plan's question (exodesign.adjust.unseen_lag; issue 20: a warning a clean fit
    # carries is never read). Out and back the legs cancel it (by a factor of over 100); with
    # a stated timing tolerance it is in the covariance instead and not assessed.
    rng = np.random.default_rng(15)

    def fit(back: bool, lag_sd: float = 0.0):  # type: ignore[no-untyped-def]
        r, t, _ = delayed_slide_readings(rng, 2000, 0.0, back=back)
        return fit_ml(device, "right", r, l_init=L_INIT, time=t, lag_sd=lag_sd)

    one_way, back, declared = fit(False), fit(True), fit(False, 0.01)
    assert 0.1e-3 < one_way.quality.unseen_lag_shift < ACTIONABLE_SHIFT
    assert one_way.to_json()["quality"]["unseen_lag_shift_mm"] > 0
    assert back.quality.unseen_lag_shift < one_way.quality.unseen_lag_shift / 100
    assert declared.quality.unseen_lag_shift == 0 and declared.quality.lag_sd == 0.01
    for f in (one_way, back, declared):
        assert not any("lag" in w for w in f.warnings)


def _squared_distances(device, errors: str, calibrate: str, seed: int
                       ) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    q, blocks = [], []
    for _ in range(300):
        r, centre = readings(rng, 600, errors)
        fit = fit_ml(device, "right", r, l_init=L_INIT, calibrate=calibrate)
        e = fit.centre - centre
        q.append(float(e @ np.linalg.solve(fit.covariance, e)))
        blocks.append(fit.quality.pivot_quantiles)
    return np.asarray(q), np.asarray(blocks)


@pytest.mark.parametrize("errors", ["white", "drift"])
def test_trial_covariance_is_calibrated(device, errors):
    # Seed 111: not one any constant of the estimator was chosen on (issue 20).
    assert_calibrated(*_squared_distances(device, errors, "auto", 111), 0.7, 1.4)


def test_play_left_out_of_the_model_widens_the_ellipsoid(device):
    # The dead band biases the centre alike in every time block; with the play terms kept out
    # of the model, only the discrepancy test can see it. One-sided: the widening is
    # conservative here (the ellipsoid halved still holds 95 % of these trials).
    q, _ = _squared_distances(device, "play", "none", 11)
    assert np.mean(q <= CHI2) >= BAND[0]


def _trial(r: np.ndarray, t: np.ndarray) -> Trial:
    return Trial("right", t, r[:, 0], r[:, 1], r[:, 2], l_init=L_INIT, shoulder="rigid")


def test_a_slipped_cuff_is_left_out_and_white_noise_is_not_cut(device):
    rng = np.random.default_rng(12)
    err, err_kept, cut, found = [], [], 0, 0
    for _ in range(12):
        r, centre = readings(rng, 2000, "white")
        t = np.arange(2000) * 0.01
        start = rng.uniform(3.0, 15.0)
        slipped = r.copy()
        slipped[(t >= start) & (t < start + 2.0), 2] += 3e-3  # the slide reads 3 mm long
        fit = fit_trial(_trial(slipped, t), device)
        kept = fit_trial(_trial(slipped, t), device, reject_blocks=False)
        err.append(fit.error(centre))
        err_kept.append(kept.error(centre))
        spans = fit.quality.rejected_spans
        # Blocks are coarse (the slip makes the residuals correlated: 8 blocks of 2.5 s), so
        # what goes is the slip and its neighbourhood, at most a quarter of the trial.
        assert all(start - 3.0 < a and b < start + 5.0 for a, b in spans), spans
        assert fit.n_points >= 1500
        if spans:
            found += 1
            assert "left out" in fit.warnings[-1]
        cut += bool(fit_trial(_trial(r, t), device).quality.rejected_spans)
    assert found >= 7  # a slip across two blocks can hide (0.1 % per trial)
    assert np.median(err) < 0.2 * np.median(err_kept)
    assert cut <= 1, f"{cut} of 12 clean trials lost a block"


def test_stated_zero_tolerance_covers_zero_offsets_and_catches_half_and_double(device):
    # Zero offsets drawn with a 1° SD on both angle sensors, over sensor drift: no trial can
    # see a theta offset (it rotates the points, and the COR with them); a trial that states
    # the tolerance gets the offsets into its covariance, one that does not is too sure.
    # Over white noise alone, on these short spirals, the stated tolerance over-covers: a phi
    # offset partly shows in the residuals, and both the discrepancy widening and the tolerance
    # count it (docs/cor.md).
    rng = np.random.default_rng(13)
    q, q_trusted = [], []
    for _ in range(200):
        r, centre = readings(rng, 600, "drift")
        r[:, :2] += np.radians(1.0) * rng.standard_normal(2)
        t = np.arange(600) * 0.01
        trial = Trial("right", t, r[:, 0], r[:, 1], r[:, 2], l_init=L_INIT, shoulder="rigid",
                      zero_sd=math.radians(1.0))
        for out, fit in ((q, fit_trial(trial, device)),
                         (q_trusted, fit_trial(trial, device, zero_sd_deg=0.0))):
            e = fit.centre - centre
            out.append(float(e @ np.linalg.solve(fit.covariance, e)))
    qa = np.asarray(q)
    assert_calibrated(qa)
    assert np.mean(np.asarray(q_trusted) <= CHI2) < BAND[0]


def test_repeated_trials_share_their_zero_offsets_and_the_combined_ellipsoid_knows(device):
    # Two trials on one device: the same zero offsets, independent drift. The combined fit
    # keeps the shared zeros' part whole; averaging it down as if each trial had its own
    # offsets would claim what a repeat cannot show.
    from exodesign.cor.combine import combine_fits

    rng = np.random.default_rng(14)
    q, q_averaged = [], []
    for _ in range(200):
        offsets = np.radians(1.0) * rng.standard_normal(2)
        centre = rng.uniform(-0.02, 0.02, 3)
        fits = []
        for _ in range(2):
            phi, theta = spiral_angles(rng, 600)
            r = np.stack([phi, theta, slide(phi, theta, centre, 0.175)], axis=1)
            r += np.array([math.radians(0.1), math.radians(0.1), 1e-4]) \
                * rng.standard_normal((600, 3))
            r += np.stack([ar1(rng, 600, 0.9, sd) for sd in
                           (math.radians(0.3), math.radians(0.3), 3e-4)], axis=1)
            r[:, :2] += offsets
            t = np.arange(600) * 0.01
            fits.append(fit_trial(Trial("right", t, r[:, 0], r[:, 1], r[:, 2], l_init=L_INIT,
                                        shoulder="rigid", zero_sd=math.radians(1.0)), device))
        both = combine_fits(fits)
        averaged = combine_fits([dataclasses.replace(f, systematic={}) for f in fits])
        for out, fit in ((q, both), (q_averaged, averaged)):
            e = fit.centre - centre
            out.append(float(e @ np.linalg.solve(fit.covariance, e)))
    qa = np.asarray(q)
    assert_calibrated(qa)
    assert np.mean(np.asarray(q_averaged) <= CHI2) < np.mean(qa <= CHI2)


def test_clean_fits_carry_no_alarm_and_the_discrepancy_test_has_its_size(device):
    # The fit's own noise model (white, 0.2° / 0.2 mm) on this file's spirals, stated rigid:
    # the verdict should be good, with no warning (issue 20: 11 of 30 such fits were doubtful
    # and every one carried a warning), and the discrepancy test, at 90 %, fire at most at
    # its nominal rate: 60 trials, 10 % nominal, at most 15 firings (binomial 0.999 point).
    rng = np.random.default_rng(116)
    words, warned, fired, ratio = [], 0, 0, []
    for _ in range(60):
        r, _ = readings(rng, 1500, "white")
        t = np.arange(r.shape[0]) * 0.01
        fit = fit_trial(_trial(r, t), device)
        words.append(fit.quality.verdict()[0])
        warned += bool(fit.warnings)
        fired += fit.quality.discrepancy_detected
        ratio.append(math.sqrt(np.trace(fit.covariance) / np.trace(fit.covariance_fisher)))
    assert words.count("good") >= 57, words          # doubtful at most 5 %
    assert warned <= 3
    assert fired <= 15
    assert np.median(ratio) <= 1.3 and max(ratio) <= 5.0   # SDs near the white-noise ones
