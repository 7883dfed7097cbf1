"""The reported COR covariance: coverage in both directions, on data no simulator shaped.

The points are made here, independently of ``exodesign.simulate``: a spiral over a spherical
cap (the arm circling while it rises, as a trial does), with white noise or with
time-correlated (AR(1)) errors added by this file's own code. Calibration is tested on the
error/SD scale (:func:`reference_pit`: each ``eᵀ C⁻¹ e`` against the distribution a right
covariance gives it), with a band a right covariance passes with probability 0.999 that
rejects a covariance 0.7 or 1.4 times the right one on the same trials, and the coverage of
the 95 % ellipsoid within [0.89, 0.985] (binomial: 200 trials; looser for more).
"""

from __future__ import annotations

import dataclasses
import math
from itertools import pairwise

import numpy as np
import pytest
from calibration import assert_calibrated
from scipy.signal import lfilter
from time_series import ar1

from exodesign.cor import covariance, fit_points, fit_trial
from exodesign.cor.covariance import (
    block_bias_factor,
    block_jackknife,
    choose_blocks,
    correlation_time,
    hotelling_scale,
    loewner_max,
    right_mean_statistic,
)
from exodesign.exceptions import FitError
from exodesign.simulate import simulate_trial

CHI2 = 7.815  # chi-squared, 3 degrees of freedom, 95 %
N_TRIALS = 400


def spiral_points(rng: np.random.Generator, n: int, centre: np.ndarray, radius: float,
                  half_angle_deg: float) -> np.ndarray:
    """Points on a spiral over a cap about +z: polar angle rises, azimuth turns 4 times."""
    s = np.linspace(0.0, 1.0, n)
    polar = np.radians(half_angle_deg) * np.sqrt(0.05 + 0.95 * s)
    azimuth = 2 * np.pi * 4 * s + rng.uniform(0, 2 * np.pi)
    u = np.stack([np.sin(polar) * np.cos(azimuth), np.sin(polar) * np.sin(azimuth),
                  np.cos(polar)], axis=1)
    return centre + radius * u, u


def squared_distances(correlated: bool, seed: int, n_samples: int
                      ) -> tuple[np.ndarray, np.ndarray]:
    """``eᵀ C⁻¹ e`` of :data:`N_TRIALS` fits and each fit's block count ``K``."""
    rng = np.random.default_rng(seed)
    q, blocks = [], []
    for _ in range(N_TRIALS):
        centre = rng.uniform(-0.02, 0.02, 3)
        P, u = spiral_points(rng, n_samples, centre, 0.18, 50.0)
        P = P + 2e-4 * rng.standard_normal(P.shape)
        if correlated:
            # a cuff rocking on soft tissue: radial error, 0.5 mm SD, lag-1 0.97
            P = P + ar1(rng, P.shape[0], 0.97, 5e-4)[:, None] * u
        fit = fit_points(P)
        e = fit.centre - centre
        q.append(float(e @ np.linalg.solve(fit.covariance, e)))
        blocks.append(fit.quality.pivot_quantiles)
    return np.asarray(q), np.asarray(blocks)


@pytest.mark.parametrize(("correlated", "n_samples"), [(False, 600), (True, 4000)],
                         ids=["white", "ar1"])
def test_covariance_is_calibrated_and_catches_a_wrong_scale(correlated, n_samples):
    # Seeds 107/108 were not used to choose any constant of the estimator (issue 20).
    q, blocks = squared_distances(correlated, 107 + correlated, n_samples)
    # The scale in its band, and the covariance 0.7x and 1.4x rejected. The correlated trials
    # are 4000 samples long (14 blocks at the median): with 600 (8 blocks) the heavy Hotelling
    # tails leave the per-fit reference the power for 0.5x and 2x only.
    assert_calibrated(q, blocks, 0.7, 1.4)


def test_white_noise_covariance_is_near_the_fisher_one():
    rng = np.random.default_rng(3)
    P, _ = spiral_points(rng, 2000, np.zeros(3), 0.18, 50.0)
    fit = fit_points(P + 2e-4 * rng.standard_normal(P.shape))
    assert fit.covariance_fisher is not None and fit.quality is not None
    ratio = math.sqrt(np.trace(fit.covariance) / np.trace(fit.covariance_fisher))
    assert 0.9 < ratio < 1.6  # the Hotelling factor for 24 blocks is 1.26 (SD 1.12)
    assert fit.quality.verdict()[0] == "good"


def test_correlated_errors_inflate_and_are_reported():
    rng = np.random.default_rng(4)
    P, u = spiral_points(rng, 2000, np.zeros(3), 0.18, 50.0)
    P = P + 2e-4 * rng.standard_normal(P.shape) + ar1(rng, 2000, 0.98, 5e-4)[:, None] * u
    fit = fit_points(P)
    assert fit.quality is not None
    assert fit.quality.lag1 > 0.8
    assert fit.quality.effective_samples < 200
    assert fit.quality.sd_inflation > 3
    # the covariance holds the correlation (not a doubt, issue 20): the reason names it
    word, reason = fit.quality.verdict()
    assert word == "good" and "the SDs hold what the residuals show" in reason
    assert "structured residuals" in reason or "time-correlated" in reason
    out = fit.to_json()
    assert out["quality"]["verdict"] == "good" and out["quality"]["reason"] == reason
    assert out["cor_cov_fisher_mm2"][0][0] < out["cor_cov_mm2"][0][0]


def test_correlation_time_of_ar1_and_white():
    rng = np.random.default_rng(5)
    tau_white, lag_white = correlation_time(rng.standard_normal(20000))
    assert tau_white < 1.2 and abs(lag_white) < 0.03
    rho = 0.9
    tau, lag1 = correlation_time(ar1(rng, 20000, rho, 1.0))
    assert abs(lag1 - rho) < 0.02
    assert abs(tau - (1 + rho) / (1 - rho)) < 0.15 * (1 + rho) / (1 - rho)


def test_block_choice_bias_correction_and_hotelling():
    assert choose_blocks(2000, 1.0) == 100
    assert choose_blocks(2000, 25.0) == 13     # blocks of 6 correlation times
    assert choose_blocks(2000, 150.0) == 8
    assert choose_blocks(10, 1.0) == 5
    # The batch-means bias of blocks b long under exponential correlation is tau / (2 b).
    assert block_bias_factor(2000, 20, 25.0) == pytest.approx(1 / (1 - 24.0 / 200.0))
    assert block_bias_factor(2000, 100, 1.0) == 1.0
    assert block_bias_factor(100, 50, 40.0) == 2.0   # capped
    # T²(3, 23) / chi²(3) at 95 %: 23·3/21·F(3, 21) = 3.2857 · 3.0725 = 10.095 -> 1.292
    assert hotelling_scale(3, 23) == pytest.approx(10.095 / 7.8147, rel=2e-3)
    assert hotelling_scale(3, 2) == math.inf


def test_a_right_few_block_covariance_shows_a_scale_below_one():
    # K independent block shifts of a right covariance, C = the Hotelling-scaled jackknife:
    # the mean of e'C^-1 e is right_mean_statistic's (not chi-squared's 3), within 4 of its
    # Monte-Carlo SEs, at 10 and 30 blocks; chi-squared's 3 is rejected at 10 blocks.
    rng = np.random.default_rng(7)
    m = 40_000
    for K in (10, 30):
        d = rng.standard_normal((m, K, 3)) / math.sqrt(K)  # the blocks' parts of the error
        e = d.sum(axis=1)                                     # N(0, I)
        dev = d - d.mean(axis=1, keepdims=True)
        V = K / (K - 1) * np.einsum("mki,mkj->mij", dev, dev)  # Wishart(K - 1, I / (K - 1))
        C = hotelling_scale(3, K - 1) * V
        q = np.einsum("mi,mi->m", e, np.linalg.solve(C, e[:, :, None])[:, :, 0])
        se = q.std() / math.sqrt(m)
        assert abs(q.mean() - right_mean_statistic(3, K)) < 4 * se, K
        if K == 10:
            assert abs(q.mean() - 3.0) > 4 * se
    assert math.sqrt(right_mean_statistic(3, 8) / 3) == pytest.approx(0.896, abs=1e-3)
    assert right_mean_statistic(3, 5) == math.inf


def test_block_jackknife_of_a_linear_model_matches_the_exact_one():
    rng = np.random.default_rng(6)
    n, p = 400, 3
    X = rng.standard_normal((n, p))
    y = X @ np.array([1.0, -2.0, 0.5]) + rng.standard_normal(n)
    beta = np.linalg.lstsq(X, y, rcond=None)[0]
    e = y - X @ beta
    out = block_jackknife(-X, e, None, 3, n_blocks=10)
    # exact leave-one-block-out refits
    edges = np.linspace(0, n, 11).round().astype(int)
    betas = []
    for b in range(10):
        keep = np.ones(n, dtype=bool)
        keep[edges[b]:edges[b + 1]] = False
        betas.append(np.linalg.lstsq(X[keep], y[keep], rcond=None)[0])
    d = np.asarray(betas) - np.mean(betas, axis=0)
    np.testing.assert_allclose(out.parameters, 0.9 * d.T @ d, rtol=1e-9)


def test_loewner_max_holds_both():
    A = np.diag([4.0, 1.0, 1.0])
    B = np.diag([1.0, 9.0, 1.0])
    C = loewner_max(A, B)
    np.testing.assert_allclose(C, np.diag([4.0, 9.0, 1.0]), atol=1e-12)
    assert np.all(np.linalg.eigvalsh(C - A) > -1e-12)
    assert np.all(np.linalg.eigvalsh(C - B) > -1e-12)


@pytest.mark.parametrize("method", ["kasa", "hyper", "geometric", "ml"])
def test_four_non_coplanar_points_give_their_sphere(method):
    P = np.array([[0.1, 0, 0], [-0.1, 0, 0], [0, 0.1, 0], [0, 0, 0.1]])
    fit = fit_points(P, method=method)
    np.testing.assert_allclose(fit.centre, 0.0, atol=1e-12)
    assert fit.radius == pytest.approx(0.1, abs=1e-12)
    assert fit.fully_observable
    assert any("zero residual degrees of freedom" in w for w in fit.warnings)
    assert fit.quality is not None and fit.quality.residual_dof == 0
    assert np.all(np.isfinite(fit.covariance))


def test_four_coplanar_points_are_not_a_sphere():
    P = np.array([[0.1, 0, 0], [-0.1, 0, 0], [0, 0.1, 0], [0, -0.1, 0]])
    fit = fit_points(P)
    assert not fit.fully_observable


def test_kasa_reports_its_own_covariance(device):
    # the jackknife of the Kasa estimator itself, not the geometric model's at the Kasa point
    cor = np.array([0.008, -0.006, 0.012])
    trial = simulate_trial(device, "right", cor, protocol="cap", errors="noise", seed=1,
                           n_samples=500, half_angle_deg=15.0)
    fit = fit_trial(trial, device, method="kasa")
    assert fit.covariance_fisher is not None
    assert not np.allclose(fit.covariance, fit.covariance_fisher, rtol=0.02)
    assert not any("no covariance of its own" in w for w in fit.warnings)
    planar = fit_points(np.array([[0.1, 0, 0], [-0.1, 0, 0], [0, 0.1, 0], [0, -0.1, 0],
                                  [0.0707, 0.0707, 0]]), method="kasa")
    assert any("no covariance of its own" in w for w in planar.warnings)


@pytest.mark.parametrize("key", ["sigma_deg", "sigma_mm", "sigma_theta_deg"])
@pytest.mark.parametrize("value", [0.0, -0.1, math.nan, math.inf])
def test_fit_trial_refuses_non_positive_sigma(device, key, value):
    trial = simulate_trial(device, "right", np.zeros(3), seed=0, n_samples=50)
    with pytest.raises(FitError, match=key):
        fit_trial(trial, device, **{key: value})


def test_field_trial_names_the_migration_and_its_ellipsoid_is_honest(device):
    trial = simulate_trial(device, "right", np.array([0.01, 0.005, -0.008]), errors="field",
                           seed=3, n_samples=2000, half_angle_deg=50)
    fit = fit_trial(trial, device)
    truth = trial.truth["cor_path_m"].mean(axis=0)
    assert fit.quality is not None
    word, reason = fit.quality.verdict()
    assert word != "unusable" and "the shoulder's migration cannot be told" in reason
    assert fit.covariance_fisher is not None
    # the white-noise ellipsoid misses the truth by far; the reported one does not
    e = fit.centre - truth
    assert float(e @ np.linalg.solve(fit.covariance_fisher, e)) > 50 * CHI2
    assert float(e @ np.linalg.solve(fit.covariance, e)) <= CHI2


def test_segment_covariance_carries_the_shared_radius(device):
    from exodesign.cor.segments import fit_segments
    from exodesign.trial import Trial

    trial = simulate_trial(device, "right", np.array([0.008, -0.006, 0.012]), seed=2,
                           n_samples=600, half_angle_deg=50)
    seg = fit_segments(trial, device, window_deg=60.0)
    assert seg.n_segments >= 2
    fit, (a, b) = seg.fits[0], seg.windows[0]
    extra = seg.covariances[0] - fit.covariance
    assert np.all(np.linalg.eigvalsh(extra) > -1e-18) and np.trace(extra) > 0
    # first order against a refit with the radius moved by one SD
    part = Trial(side=trial.side, time=trial.time[a:b], phi=trial.phi[a:b],
                 theta=trial.theta[a:b], d_l=trial.d_l[a:b], l_init=trial.l_init)
    sd = seg.overall.radius_sd
    kw = {"calibrate": "none", "start_centre": fit.centre}
    plus = fit_trial(part, device, fixed_radius=seg.overall.radius + sd, **kw)
    minus = fit_trial(part, device, fixed_radius=seg.overall.radius - sd, **kw)
    shift = 0.5 * (plus.centre - minus.centre)
    assert not seg.overall.calibration  # white noise: the radius is all that is shared
    np.testing.assert_allclose(np.sqrt(np.diag(extra)), np.abs(shift), rtol=0.25, atol=1e-7)


def test_combined_trials_agree_and_disagreement_is_flagged(device):
    from exodesign.cor.combine import combine_fits

    cor = np.array([0.008, -0.006, 0.012])
    fits = [fit_trial(simulate_trial(device, "right", cor, seed=s, n_samples=400), device)
            for s in (1, 2, 3)]
    both = combine_fits(fits)
    assert both.method == "combined" and both.n_points == 1200
    assert np.trace(both.covariance) < min(np.trace(f.covariance) for f in fits)
    assert not any("disagree" in w for w in both.warnings)
    # a trial at another setting (its COR 5 mm away) cannot be combined quietly
    moved = fit_trial(simulate_trial(device, "right", cor + np.array([0.005, 0, 0]), seed=4,
                                     n_samples=400), device)
    odd = combine_fits([*fits, moved])
    assert any("disagree" in w for w in odd.warnings)
    assert np.trace(odd.covariance) > np.trace(both.covariance)
    with pytest.raises(FitError, match="at least two"):
        combine_fits(fits[:1])
    assert both.to_json()["method"] == "combined"


def test_fit_quality_figure(device, tmp_path):
    from exodesign.exceptions import VisualisationError
    from exodesign.viz.figures.fit_quality import cap_map, fit_quality_figure
    from exodesign.viz.figures.paper import save_figure

    trial = simulate_trial(device, "right", np.array([0.01, 0.005, -0.008]), errors="field",
                           seed=3, n_samples=800, half_angle_deg=50)
    fit = fit_trial(trial, device)
    fig = fit_quality_figure(fit)
    assert fit.quality is not None
    assert fit.quality.verdict()[0] in fig.axes[0].get_title()
    path = save_figure(fig, tmp_path / "q.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    x, y, half = cap_map(fit.points, fit.centre)
    assert 40 < half < 60  # the spiral's 50° half-angle, seen from the fitted centre
    assert float(np.max(np.hypot(x, y))) == pytest.approx(2 * np.sin(np.radians(half) / 2))
    planar = fit_points(np.array([[0.1, 0, 0], [-0.1, 0, 0], [0, 0.1, 0], [0, -0.1, 0],
                                  [0.0707, 0.0707, 0]]))
    with pytest.raises(VisualisationError, match="three COR components"):
        fit_quality_figure(planar)


def test_the_verdict_doubts_what_a_repeat_checks_not_what_the_covariance_holds():
    from exodesign.adjust.recommend import MIN_GAIN
    from exodesign.cor.quality import REPEAT_GAIN, FitQuality

    assert REPEAT_GAIN == MIN_GAIN  # a repeat is asked for when it buys adjust's least gain

    good = dict(lag1=0.1, correlation_time=1.2, effective_samples=1500.0, n_blocks=24,
                hotelling_scale=1.29, block_scatter=1e-5, sd_inflation=1.2,
                discrepancy_shift=0.0, discrepancy_significant=False, noise_scale=1.0,
                max_sd=5e-4, fully_observable=True, converged=True)
    word, reason = FitQuality(**good).verdict()
    assert word == "good" and "well determined" in reason
    # structured residuals, residuals above the assumed noise and a model discrepancy (whose
    # shift the covariance includes) are held, and named
    word, reason = FitQuality(**{**good, "sd_inflation": 8.0, "noise_scale": 4.0,
                                 "discrepancy_significant": True,
                                 "discrepancy_shift": 0.002}).verdict()
    assert word == "good" and "8.0x the white-noise" in reason and "4.0x the assumed" in reason
    assert "COR moves 2.00 mm with more error terms" in reason
    # an SD above the notch pitch that is the migration's: named, not doubted
    moving = {**good, "max_sd": 0.012, "random_max_sd": 0.003, "migration_sd": 0.011}
    word, reason = FitQuality(**moving).verdict()
    assert word == "good" and "± 11.0 mm" in reason and "well determined" not in reason
    # the part a repeat averages down above the pitch, and a repeat would narrow the SD by
    # at least adjust's least gain: doubtful, with the remedy
    noisy = FitQuality(**{**moving, "random_max_sd": 0.008})
    word, reason = noisy.verdict()
    assert noisy.repeat_gain > 1e-3
    assert word == "doubtful" and "SD up to 8.0 mm in the part a repeat averages" in reason
    assert "repeat the trial" in reason and "which a repeat shares" in reason
    # above the pitch, but a repeat would narrow the largest SD by less than 1 mm (12 mm, most
    # of it the migration a repeat shares): not worth asking for
    assert FitQuality(**{**moving, "random_max_sd": 0.006}).repeat_gain < 1e-3
    assert FitQuality(**{**moving, "random_max_sd": 0.006}).verdict()[0] == "good"
    # without the split (a point fit) the whole SD counts
    word, reason = FitQuality(**{**good, "max_sd": 0.006}).verdict()
    assert word == "doubtful" and "SD up to 6.0 mm:" in reason
    # an SD above the pitch that is mostly a stated tolerance repeats share: named, not doubted
    word, reason = FitQuality(**{**good, "max_sd": 0.006, "random_max_sd": 0.002}).verdict()
    assert word == "good" and "SD up to 6.0 mm, which one repeat would narrow by 0.2" in reason
    for event in ({"outlying_block": 3}, {"rejected_spans": ((1.0, 2.0),)},
                  {"effective_samples": 12.0, "correlation_time": 1.0}, {"noise_scale": 0.0}):
        assert FitQuality(**{**good, **event}).verdict()[0] == "doubtful", event


def test_outlying_block_test_is_calibrated_and_finds_a_bad_block():
    from exodesign.cor.covariance import OUTLIER_LEVEL, outlying_block

    rng = np.random.default_rng(21)
    for K in (8, 24):
        for scale in (1.0, 20.0):  # white noise, and correlated errors (all blocks alike)
            alarms = sum(outlying_block(scale * rng.chisquare(3, K), 3) is not None
                         for _ in range(3000))
            assert alarms / 3000 < 2 * OUTLIER_LEVEL
        s = rng.chisquare(3, K)
        s[3] = s[3] + 150.0  # one block far out
        out = outlying_block(s, 3)
        assert out is not None and out.block == 3 and out.statistic > out.threshold
        s[4] = s[3]  # two neighbours spoiled alike: still found (neighbours are not the reference)
        assert outlying_block(s, 3) is not None
    assert outlying_block(1e-6 * rng.chisquare(3, 24), 3) is None  # nearly exact data
    assert outlying_block(np.array([1.0, 50.0, 1.0, 1.0]), 3) is None  # too few blocks


def test_combined_trials_keep_their_shared_zero_tolerance_whole(device):
    from exodesign.cor.combine import combine_fits

    cor = np.array([0.008, -0.006, 0.012])
    trials = [simulate_trial(device, "right", cor, seed=s, n_samples=400) for s in (1, 2)]
    stated = [fit_trial(dataclasses.replace(t, zero_sd=math.radians(1.0)), device)
              for t in trials]
    trusted = [fit_trial(t, device) for t in trials]
    for f in stated:
        shared = sum(np.outer(g, g) for g in f.systematic.values())
        assert set(f.systematic) == {"phi_offset", "theta_offset"}
        assert np.trace(shared) > 4 * np.trace(f.covariance - shared)  # the zeros dominate
    both, both_trusted = combine_fits(stated), combine_fits(trusted)
    # A repeat averages the noise down, not the zeros both trials share.
    np.testing.assert_allclose(both.centre, both_trusted.centre, atol=1e-9)
    single = min(np.trace(f.covariance) for f in stated)
    assert np.trace(both.covariance) > 0.9 * single
    shared = sum(np.outer(g, g) for g in both.systematic.values())
    np.testing.assert_allclose(both.covariance - shared, both_trusted.covariance, rtol=0.05,
                               atol=1e-12)


def test_the_jackknife_adds_back_what_random_errors_put_along_a_removed_footprint():
    # Residuals of random errors with the part along a few smooth directions Z (a considered
    # term's footprint) taken out: the jackknife of what is left alone reads a fifth to a
    # quarter less than the residuals whole (smooth directions carry much of the blocks'
    # spread), and with Z given it adds that part back in expectation: exactly for white
    # noise, most of it for errors correlated over 10 samples, whose autocovariance the
    # residuals left under-read a little (means over 150 draws).
    from exodesign.cor.covariance import block_jackknife

    rng = np.random.default_rng(12)
    n = 1200
    t = np.linspace(0.0, 1.0, n)
    jac = np.stack([np.sin(2 * np.pi * t), np.cos(2 * np.pi * t), t - 0.5,
                    np.sin(6 * np.pi * t)], axis=1)
    Q, _ = np.linalg.qr(jac)
    smooth = np.stack([np.cos(np.pi * t * m) for m in (1, 2, 3, 5)], axis=1)
    Z = smooth - Q @ (Q.T @ smooth)

    def means(draw):
        whole, left, added = [], [], []
        for _ in range(150):
            x = draw()
            e = x - Q @ (Q.T @ x)
            ep = e - Z @ np.linalg.lstsq(Z, e, rcond=None)[0]
            whole.append(np.trace(block_jackknife(jac, e, None, 3, n_blocks=20).centre))
            left.append(np.trace(block_jackknife(jac, ep, None, 3, n_blocks=20).centre))
            added.append(np.trace(block_jackknife(jac, ep, None, 3, n_blocks=20,
                                                  footprint=Z).centre))
        return np.mean(whole), np.mean(left), np.mean(added)

    whole, left, added = means(lambda: rng.normal(size=n))
    assert left < 0.85 * whole and added == pytest.approx(whole, rel=0.05)
    whole, left, added = means(lambda: ar1(rng, n, 0.9, 1.0))
    assert left < 0.85 * whole and 0.85 * whole < added < 1.05 * whole
    # nothing is added where no footprint was taken out
    e = rng.normal(size=n)
    np.testing.assert_allclose(block_jackknife(jac, e, None, 3, n_blocks=20,
                                               footprint=np.zeros((n, 0))).centre,
                               block_jackknife(jac, e, None, 3, n_blocks=20).centre)


def block_score_covariance(Jw: np.ndarray, edges: np.ndarray, a: float, r: float) -> np.ndarray:
    """Covariance (K, p, K, p) of the blocks' scores ``Jw_kᵀ ε_k``, exactly and in O(n p²):
    the reference :func:`~exodesign.cor.covariance.block_score_draws` is checked against.

    The errors ``ε`` have unit variance and autocorrelation ``a r^l``
    (:func:`~exodesign.cor.covariance.working_model`).
    Within a block the Markov part is ``Σ_i (Jw_i s_iᵀ + s_i Jw_iᵀ) − Jw_kᵀ Jw_k`` with ``s``
    the block's forward recursion ``s_i = r s_{i−1} + Jw_i``; across blocks ``k < l`` it is
    ``r^{start_l − end_k} s_end(k) b_lᵀ``, ``b_l`` the backward recursion's value at block
    ``l``'s start.
    """
    K = edges.size - 1
    p = Jw.shape[1]
    out = np.zeros((K, p, K, p))
    ends, starts = [], []
    for j, (lo, hi) in enumerate(pairwise(edges)):
        X = Jw[lo:hi]
        white = X.T @ X
        out[j, :, j, :] = (1.0 - a) * white
        if a > 0.0:
            f = covariance.markov_recursion(X, r)
            markov = X.T @ f
            out[j, :, j, :] += a * (markov + markov.T - white)
            ends.append(f[-1])
            starts.append(covariance.markov_recursion(X[::-1], r)[-1])
    if a > 0.0 and K > 1:
        gap = edges[None, :-1] - edges[1:, None] + 1              # start_l − end_k, (k, l)
        upper = np.triu(np.ones((K, K), dtype=bool), 1)
        power = np.where(upper, r ** np.where(upper, gap, 0).astype(float), 0.0)
        cross = a * np.einsum("kl,ki,lj->kilj", power, np.asarray(ends), np.asarray(starts))
        out += cross + cross.transpose(2, 3, 0, 1)
    return out


def test_block_score_covariance_is_the_dense_one():
    """The O(n p²) recursion equals ``Jw_kᵀ Ω_kl Jw_l`` with the dense white + Markov ``Ω``."""
    rng = np.random.default_rng(1)
    n, p = 60, 3
    Jw = rng.normal(size=(n, p))
    edges = covariance.block_edges(n, 5)
    a, r = 0.6, 0.8
    got = block_score_covariance(Jw, edges, a, r)
    i = np.arange(n)
    omega = (1 - a) * np.eye(n) + a * r ** np.abs(i[:, None] - i[None, :])
    for k, (lo, hi) in enumerate(pairwise(edges)):
        for m, (lo2, hi2) in enumerate(pairwise(edges)):
            want = Jw[lo:hi].T @ omega[lo:hi, lo2:hi2] @ Jw[lo2:hi2]
            np.testing.assert_allclose(got[k, :, m, :], want, atol=1e-12)


def test_simulated_scale_matches_a_brute_force_simulation():
    """The factor from the blocks' score covariance is the one from simulating every sample."""
    rng = np.random.default_rng(2)
    n, p, k, K = 800, 4, 3, 8
    t = np.linspace(0.0, 1.0, n)
    J = rng.normal(size=(n, p)) * (0.2 + t)[:, None]          # information growing in time
    w = np.ones(n)
    tau, lag1 = 21.0, 0.45
    a, r = covariance.working_model(tau, lag1)
    assert a * r == pytest.approx(lag1) and 1 + 2 * a * r / (1 - r) == pytest.approx(tau)
    edges = covariance.block_edges(n, K)
    Hk = np.stack([J[lo:hi].T @ J[lo:hi] for lo, hi in pairwise(edges)])
    A = np.linalg.inv(Hk.sum(axis=0) - Hk)
    bias = covariance.block_bias_factor(n, K, tau)
    got, pivot = covariance.simulated_scale(J * w[:, None], Hk, k, edges, A, bias, tau, lag1,
                                            draws=20_000)
    draws = 4000
    eps = (math.sqrt(1 - a) * rng.standard_normal((n, draws))
           + math.sqrt(a) * lfilter([math.sqrt(1 - r * r)], [1.0, -r],
                                    rng.standard_normal((n, draws)), axis=0))
    H = J.T @ J
    delta = np.linalg.solve(H, J.T @ eps)
    res = eps - J @ delta
    D = np.stack([A[j, :k] @ (J[lo:hi].T @ res[lo:hi])
                  for j, (lo, hi) in enumerate(pairwise(edges))])
    D -= D.mean(axis=0)
    V = (K - 1) / K * np.einsum("kim,kjm->mij", D, D) * bias
    q = np.einsum("mi,mi->m", delta[:k].T, np.linalg.solve(V, delta[:k].T[:, :, None])[:, :, 0])
    want = float(np.quantile(q, 0.95)) / 7.815
    assert got == pytest.approx(want, rel=0.06)
    # the reference percentiles are of e'C^-1 e: the 95th is the chi-squared quantile
    assert np.all(np.diff(pivot) >= 0) and pivot[94] == pytest.approx(7.815, rel=1e-3)
    assert abs(got - covariance.hotelling_scale(k, K - 1)) > 0.1 * got   # not Hotelling's


@pytest.mark.parametrize("r", [0.0, 0.5, 0.999])
def test_markov_recursion_is_the_filter(r):
    X = np.random.default_rng(4).normal(size=(3000, 2))
    np.testing.assert_allclose(covariance.markov_recursion(X, r),
                               lfilter([1.0], [1.0, -r], X, axis=0), rtol=1e-9, atol=1e-9)


def test_blocking_lengthens_blocks_only_for_a_slow_error():
    """White influence keeps its blocks; a slow part of a tenth of the variance halves them."""
    rng = np.random.default_rng(3)
    n = 2000
    white = rng.normal(size=(n, 3))
    assert covariance.lengthen_blocks(white, 100, 3, z=2.0) == 100
    slow = lfilter([math.sqrt(1 - 0.99**2)], [1.0, -0.99], rng.normal(size=(n, 3)), axis=0)
    assert covariance.lengthen_blocks(white + slow, 100, 3) < 50


def test_right_mean_statistic_reads_a_fits_own_reference():
    """With a fit's simulated percentiles, the right mean is theirs: Hotelling's where blocks
    carry equal information under white noise (to the trimming of its tail), not elsewhere."""
    rng = np.random.default_rng(4)
    n, p, k, K = 3000, 4, 3, 30
    J = rng.normal(size=(n, p))
    edges = covariance.block_edges(n, K)
    Hk = np.stack([J[lo:hi].T @ J[lo:hi] for lo, hi in pairwise(edges)])
    A = np.linalg.inv(Hk.sum(axis=0) - Hk)
    _, pivot = covariance.simulated_scale(J, Hk, k, edges, A, 1.0, 1.0, 0.0, draws=20_000)
    hotelling = right_mean_statistic(3, K)
    assert right_mean_statistic(3, K, pivot) == pytest.approx(hotelling, rel=0.04)
    # information growing in time, 8 blocks: the fit's reference is not Hotelling's
    n, K = 800, 8
    t = np.linspace(0.0, 1.0, n)
    J = rng.normal(size=(n, p)) * (0.2 + 3 * t)[:, None]
    edges = covariance.block_edges(n, K)
    Hk = np.stack([J[lo:hi].T @ J[lo:hi] for lo, hi in pairwise(edges)])
    A = np.linalg.inv(Hk.sum(axis=0) - Hk)
    _, pivot = covariance.simulated_scale(J, Hk, k, edges, A, 1.0, 1.0, 0.0, draws=20_000)
    assert abs(right_mean_statistic(3, K, pivot) / right_mean_statistic(3, K) - 1) > 0.1


def test_block_score_draws_have_the_exact_block_score_covariance():
    rng = np.random.default_rng(1)
    n, p, K = 300, 3, 6
    Jw = rng.normal(size=(n, p))
    edges = covariance.block_edges(n, K)
    a, r = 0.6, 0.93
    exact = block_score_covariance(Jw, edges, a, r).reshape(K * p, K * p)
    g = covariance.block_score_draws(Jw, edges, a, r, 100_000)
    g = g.reshape(K * p, -1)
    emp = g @ g.T / g.shape[1]
    se = np.sqrt((np.outer(np.diag(exact), np.diag(exact)) + exact**2) / g.shape[1])
    assert np.max(np.abs(emp - exact) / se) < 4.5


def test_seeded_normals_are_the_generators_own_whatever_the_order_of_shapes():
    for shape in [(8, 5, 100), (30, 4, 200), (3, 2, 7), (40, 4, 200)]:
        got = covariance.seeded_normals(shape)
        np.testing.assert_array_equal(got, np.random.default_rng(0).standard_normal(shape))
        assert not got.flags.writeable
