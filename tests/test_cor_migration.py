import math
from typing import NamedTuple

import numpy as np
import pytest
from finite_differences import central_difference as _fd

from exodesign.cor import fit_trial
from exodesign.cor.migration import elevation, migration_regressor
from exodesign.cor.problem import Layout, evaluate
from exodesign.cor.selfcal import MIGRATION, candidates
from exodesign.cor.sensor_ml import ReadingModel, fit_ml, sensor_sigma
from exodesign.simulate import ERROR_PRESETS, ErrorModel, simulate_trial
from exodesign.simulate.shoulder import Migration

COR = np.array([-0.006, 0.010, 0.003])
# The linear model the fit assumes, unclamped: a test that it is recovered when it is the truth
# (the mock-up's realistic shoulder, ShoulderRhythm, is not linear: benchmarks/cor_coverage).
LINEAR = Migration(elevation_max_deg=180.0)
MIGRATION_ONLY = ErrorModel("migration", (LINEAR,), "COR migration only")
RATE = Migration().superior_mm_per_deg  # mm/deg, superior (+Y in the KCF)


def _mean_path(trial):
    return np.asarray(trial.truth["cor_path_m"]).mean(axis=0)


def test_elevation_is_the_angle_from_the_downward_vertical():
    pts = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, 3.0]])
    np.testing.assert_allclose(np.degrees(elevation(pts)), [0.0, 90.0, 180.0, 90.0],
                               atol=1e-12)
    np.testing.assert_allclose(np.degrees(elevation(pts + 5.0, np.full(3, 5.0))),
                               [0.0, 90.0, 180.0, 90.0], atol=1e-9)
    g = migration_regressor(pts)
    assert abs(g.mean()) < 1e-15
    assert math.degrees(g.max() - g.min()) == pytest.approx(180.0)  # not clamped (issue 20)


@pytest.mark.parametrize("side", ["right", "left"])
def test_reading_model_jacobian_with_migration(device, side):
    rng = np.random.default_rng(3)
    n = 40
    t = np.linspace(0, 1, n)
    r = np.stack([0.4 * np.sin(6 * t), 0.5 * np.cos(5 * t), 0.01 * np.sin(9 * t)], axis=1)
    params = candidates(("backlash_dl", "phi_offset", *MIGRATION))
    model = ReadingModel(device, side, r, None, sensor_sigma(), params,
                         migration_centre=np.array([0.004, -0.01, 0.002]))
    lay = Layout(np.zeros(3), np.eye(3), len(params))
    x = np.concatenate([[0.01, -0.004, 0.003, 0.17], rng.normal(0, 1e-3, len(params))])
    ev = evaluate(model, lay, x, exact=True)
    num = _fd(lambda y: evaluate(model, lay, y, exact=True, sigma=ev.sigma).e, x)
    np.testing.assert_allclose(ev.jac(lay), num, rtol=1e-5, atol=1e-4 * np.abs(num).max())
    kappa = x[4:]
    for exact in (True, False):
        _, dP = model.points(kappa, exact=exact)
        dnum = _fd(lambda k, ex=exact: model.points(k, exact=ex)[0], kappa)
        # the inexact derivative reuses the angle columns at κ = 0; migration's is exact
        cols = slice(None) if exact else slice(2, None)
        np.testing.assert_allclose(dP[:, :, cols], dnum[:, :, cols], atol=1e-8)
    # the slide-and-migration-only model moves the points exactly linearly
    lin = ReadingModel(device, side, r, None, sensor_sigma(), candidates(MIGRATION))
    k = np.array([0.01, -0.02, 0.005])
    p, dP = lin.points(k)
    np.testing.assert_allclose(p, lin.p0 + dP @ k, atol=1e-15)


@pytest.mark.parametrize("side", ["right", "left"])
@pytest.mark.parametrize("protocol", ["spiral", "paper-circle"])
def test_migration_alone_is_recovered(device, side, protocol):
    trial = simulate_trial(device, side, COR, protocol=protocol, errors=MIGRATION_ONLY, seed=2)
    fit = fit_trial(trial, device, migration="fit")
    plain = fit_trial(trial, device, calibrate="none")
    truth = _mean_path(trial)
    assert plain.error(truth) > 5e-3          # the sphere model is wrong by several mm
    assert fit.error(truth) < 0.3e-3          # the migration-aware one: well under 1 mm
    js = fit.to_json()["calibration"]
    rate = js["migration_mm_per_deg"]
    assert rate[1] == pytest.approx(RATE, rel=0.1)
    for v in (rate[0], rate[2]):  # no lateral/forward migration: off (null) or tiny
        assert v is None or abs(v) < 0.03
    assert js["migration_sd_mm_per_deg"][1] < 0.02


def test_pure_noise_rarely_switches_migration_on_and_keeps_accuracy(device):
    n_on = 0
    n = 0
    for protocol, opts in (("spiral", {}), ("paper-circle", {}),
                           ("paper-circle", {"half_angle_deg": 25.0})):
        for seed in range(12):
            trial = simulate_trial(device, "right", COR, protocol=protocol, errors="noise",
                                   seed=seed, n_samples=400, **opts)
            fit = fit_trial(trial, device)
            n += 1
            if any(name in fit.calibration for name in MIGRATION):
                n_on += 1
                continue
            assert set(MIGRATION) <= set(fit.calibration_dropped)
            # off: the same estimate as a fit that never tried it
            ref = fit_trial(trial, device, calibrate=("backlash_dl", "l_init_error"))
            np.testing.assert_allclose(fit.centre, ref.centre, atol=1e-9)
    assert n_on <= 1, f"migration switched on in {n_on} of {n} pure-noise trials"


def test_field_errors_ml_beats_kasa_against_the_mean_path(device):
    ml, kasa = [], []
    for seed in range(5):
        for protocol in ("spiral", "paper-circle"):
            trial = simulate_trial(device, "right", COR, protocol=protocol,
                                   errors=ERROR_PRESETS["field"], seed=seed)
            truth = _mean_path(trial)
            ml.append(fit_trial(trial, device).error(truth))
            kasa.append(fit_trial(trial, device, method="kasa").error(truth))
    assert np.median(ml) < 0.6 * np.median(kasa)


def _sphere_readings(phi, theta, centre, radius, l_init=0.18):
    u = np.stack([np.cos(phi) * np.sin(theta), np.sin(phi), np.cos(phi) * np.cos(theta)], 1)
    uc = u @ centre
    s = uc + np.sqrt(uc**2 - centre @ centre + radius**2)
    return np.stack([phi, theta, s - l_init], axis=1)


def test_migration_is_off_when_elevation_does_not_vary(device):
    rng = np.random.default_rng(5)
    n = 600
    theta = np.radians(60.0 * np.sin(np.linspace(0.0, 4 * np.pi, n)) + 30.0)
    phi = np.full(n, np.radians(-10.0))
    r = _sphere_readings(phi, theta, COR, 0.175)
    r = r + rng.normal(0.0, 1.0, r.shape) * sensor_sigma()
    fit = fit_ml(device, "right", r, calibrate=MIGRATION)
    assert not any(name in fit.calibration for name in MIGRATION)
    assert "not fully observable" in fit.calibration_dropped["migration_y"]
    assert "migration_mm_per_deg" not in fit.to_json()["calibration"]


def test_migration_rate_sd_grows_as_the_elevation_range_shrinks(device):
    errors = ErrorModel("noisy-migration", (*ERROR_PRESETS["noise"].sources, LINEAR), "")
    sds = []
    for half in (6.0, 25.0, 55.0):
        trial = simulate_trial(device, "left", COR, protocol="paper-circle", errors=errors,
                               seed=1, half_angle_deg=half)
        fit = fit_trial(trial, device, migration="fit")
        if half == 6.0:  # a 12° cone: too little elevation range (or COR) to try it on
            assert not set(MIGRATION) & set(fit.calibration)
            assert set(MIGRATION) <= set(fit.calibration_dropped)
            continue
        assert fit.error(_mean_path(trial)) < 1e-3
        assert fit.calibration["migration_y"] == pytest.approx(RATE * 180e-3 / math.pi,
                                                               rel=0.1)
        # The measurement's own SD (no shoulder's prior considered: the rate the cone cannot
        # determine, migration_z, moves migration_y too, and the human fit's SD holds that).
        measured = fit_trial(trial, device, migration="fit", shoulder="rigid")
        assert measured.calibration["migration_y"] == pytest.approx(
            fit.calibration["migration_y"], rel=1e-6)
        assert fit.calibration_sd["migration_y"] > measured.calibration_sd["migration_y"]
        sds.append(measured.calibration_sd["migration_y"])
    assert sds[0] > 1.5 * sds[1]


def test_migration_unsupported_reasons():
    from exodesign.cor.migration import migration_unsupported
    wide = np.radians(np.linspace(-30.0, 30.0, 200))
    assert migration_unsupported(wide, True) == ""
    assert "not fully observable" in migration_unsupported(wide, False)
    assert "varies by only 5.4 deg" in migration_unsupported(wide / 10.0, True)


def test_segments_share_the_sensor_calibration_but_not_the_migration(device):
    from exodesign.cor.segments import fit_segments
    trial = simulate_trial(device, "right", COR, protocol="spiral", errors=MIGRATION_ONLY,
                           seed=4)
    segs = fit_segments(trial, device, window_deg=60.0, migration="fit")
    assert "migration_y" in segs.overall.calibration
    assert segs.fits
    for fit in segs.fits:
        assert not set(MIGRATION) & set(fit.calibration)
    # the first windows' local CORs follow the migrating COR (the window's mean path)
    path = np.asarray(trial.truth["cor_path_m"])
    for (a, b), c in list(zip(segs.windows, segs.centres, strict=True))[:2]:
        assert np.linalg.norm(c - path[a:b].mean(axis=0)) < 1e-3


def test_a_migration_cannot_be_held_fixed(device):
    from exodesign.exceptions import FitError
    trial = simulate_trial(device, "right", COR, protocol="spiral", errors="noise", seed=0,
                           n_samples=200)
    with pytest.raises(FitError, match="migration cannot be held fixed"):
        fit_trial(trial, device, fixed_calibration={"migration_y": 0.01})


def test_an_unobservable_l_init_error_does_not_push_out_the_migration(device):
    # The demo's wearer_b, right arm, 40° paper circle under field errors: the slide's l_init
    # error is too uncertain on its own, but jointly with the slide backlash it used to make
    # the migration look confounded, which switched it off (COR error 29.7 mm, Kasa 17.9).
    # The linear migration the fit's "fit" mode models, on the worn device of field.
    from exodesign.demo import example_wearers

    wearers = example_wearers().subjects
    trial = simulate_trial(device, "right", cor_torso=wearers.cor[1, 0],
                           protocol="paper-circle", errors="field-linear", seed=2035,
                           setting=device.centred_setting(), half_angle_deg=40.0)
    truth = _mean_path(trial)
    fit = fit_trial(trial, device, migration="fit")
    kasa = fit_trial(trial, device, method="kasa")
    assert fit.calibration_dropped["l_init_error"].startswith("too uncertain")
    assert "migration_y" in fit.calibration
    assert fit.error(truth) < 10e-3
    assert fit.error(truth) < 0.5 * kasa.error(truth)


def test_a_human_shoulders_unknown_migration_form_enters_the_covariance(device):
    # The same readings, stated human (the default) and rigid: the human fit's covariance
    # holds the migration's unknown form (docs/cor.md), the rigid one does not.
    trial = simulate_trial(device, "right", COR, errors="migration-real", seed=5,
                           n_samples=1500, half_angle_deg=50.0)
    assert trial.shoulder == "human"
    human = fit_trial(trial, device)
    rigid = fit_trial(trial, device, shoulder="rigid")
    assert human.quality.migration_sd > 1e-3 and rigid.quality.migration_sd == 0.0
    extra = human.quality.migration_sd ** 2 / 2
    assert np.trace(human.covariance) > np.trace(rigid.covariance) + extra
    assert {"migration_amplitude_x", "migration2_y"} <= set(human.systematic)
    assert human.to_json()["quality"]["migration_sd_mm"] > 1.0
    word, why = human.quality.verdict()
    assert word != "unusable" and "the shoulder's migration cannot be told" in why
    assert "a repeat shares" in why and "adjust --prior-sd-mm" in why
    # the part a repeat averages down (white noise and the residual structure the migration's
    # form leaves) is well below the migration's: no SD warning (the reason names the
    # migration), no doubt about the SD
    q = human.quality
    assert q.random_max_sd < 0.5 * q.max_sd and q.max_sd > 5e-3
    assert q.to_json()["random_max_sd_mm"] == pytest.approx(q.random_max_sd * 1e3, abs=1e-6)
    assert not any(w.startswith("COR SD") for w in human.warnings)
    assert "sd" not in {key for key, _ in q.findings()}


def test_a_migration_the_motion_cannot_show_is_considered_at_its_literature_spread():
    from exodesign.cor.migration import (
        RATE_PRIOR_MM_PER_DEG,
        RATE_RMS_MM_PER_DEG,
        migration_considered,
    )

    dropped = {"migration_x": "not significant (|estimate| < 5 SD)",
               "migration_z": "confounded with the COR or other parameters"}
    terms = dict(migration_considered(np.array([0.0, 0.02, 0.0]), dropped, True))
    assert "migration_x" not in terms   # measured to be small
    assert terms["migration_z"] == pytest.approx(RATE_PRIOR_MM_PER_DEG[2] * 1e-3 * 180 / math.pi)
    assert {f"migration2_{a}" for a in "xyz"} <= set(terms)
    assert migration_considered(np.zeros(3), dropped, False) == []
    # a fitted linear migration (migration="fit") considers the rates it could not determine,
    # at their RMS about zero, and no form: its model states the migration is linear
    fitted = dict(migration_considered(np.array([0.0, 0.02, 0.0]), dropped, True,
                                       about_nominal=False))
    assert fitted == {"migration_z": pytest.approx(RATE_RMS_MM_PER_DEG[2] * 1e-3 * 180 / math.pi)}


class Judged(NamedTuple):
    """What :func:`_judged` found over a set of seeds."""

    q: np.ndarray          # e'C^-1 e of the fits not refused
    blocks: np.ndarray     # their references (percentiles of e'C^-1 e, FitQuality.pivot_quantiles)
    refused: int           # fits judged unusable
    unlike: int            # fits the prior check found unlike the literature's shoulders
    widened: int           # fits whose migration covariance the check widened at all
    reasons: list          # (verdict reason, JSON quality) of the unlike ones


def _judged(device, errors, seeds, migration="nominal"):
    """:class:`Judged` of the fits of 50° spirals, 800 samples, a misalignment within ±20 mm
    per axis per seed."""
    from exodesign.exceptions import SimulationError

    q, blocks, reasons = [], [], []
    refused = unlike = widened = 0
    for seed in seeds:
        cor = np.random.default_rng(seed).uniform(-0.02, 0.02, 3)
        try:
            trial = simulate_trial(device, "right", cor, protocol="spiral", errors=errors,
                                   seed=seed, n_samples=800, half_angle_deg=50.0)
        except SimulationError:
            continue
        fit = fit_trial(trial, device, migration=migration)
        unlike += fit.quality.migration_unlike
        widened += fit.quality.migration_scale > 1.0
        if fit.quality.migration_unlike:
            reasons.append((fit.quality.verdict()[1], fit.to_json()["quality"]))
        if fit.quality.verdict()[0] == "unusable":
            refused += 1
            continue
        e = fit.centre - _mean_path(trial)
        q.append(float(e @ np.linalg.solve(fit.covariance, e)))
        blocks.append(fit.quality.pivot_quantiles)
    return Judged(np.array(q), np.array(blocks), refused, unlike, widened, reasons)


def _assert_calibrated(q, blocks, wrong=(0.7, 1.4), pit_rejects=True):
    # Each fit's e'C^-1 e against the reference a right covariance gives it
    # (tests/calibration.py), in a band a right covariance passes with probability 0.999,
    # which the covariance scaled by each of ``wrong`` fails (where the fits have enough
    # blocks for it to tell: not with 8 blocks each); and the mean of e'C^-1 e / 3 (the
    # squared error/SD scale) within the chi-squared 99.9 % band for that many trials, which
    # the covariance scaled by each of ``wrong`` fails.
    from calibration import PIT_Z, pit_band, reference_pit

    lo, hi = pit_band(q.size)
    assert lo <= reference_pit(q, blocks) <= hi
    for factor in wrong if pit_rejects else ():
        assert not lo <= reference_pit(q / factor, blocks) <= hi, factor
    half = PIT_Z * math.sqrt(2.0 / 3.0 / q.size)      # SD of mean(chi2_3 / 3)
    for factor in (1.0, *wrong):
        assert (abs(np.mean(q / factor) / 3.0 - 1.0) <= half) == (factor == 1.0), factor


def test_a_moving_shoulder_is_calibrated_on_the_error_sd_scale(device):
    # The mock-up's realistic shoulder (a new person per trial), on seeds 5001-5300: neither
    # the tuning seeds nor the report seeds of benchmarks/bench_cor_coverage.py. Fits the tool
    # refuses are not judged (as in the benchmark). 300 seeds: with 100 (mean e'C^-1 e / 3 of
    # 0.80 on 5001-5100, a draw at the low end) a covariance 0.7 times this one could not be
    # told from it.
    q, blocks, refused, unlike, _, _ = _judged(device, "migration-real", range(5001, 5301))
    assert q.size >= 200 and refused <= 8
    _assert_calibrated(q, blocks)
    # people drawn from the literature's ranges are (nearly) never unlike its shoulders:
    # under the check's 5 % level
    assert unlike <= 0.05 * q.size


def test_a_fitted_linear_migration_is_calibrated_where_the_migration_is_linear(device):
    # --migration fit on the worn device with the earlier mock-up's linear shoulder, unclamped
    # (field-linear), seeds 6001-6060 (neither tuning nor report seeds): the linear model is
    # right there, and with no form considered its covariance is neither too small nor too
    # large (with the human form priors it was 3x too wide: benchmarks/results/cor_coverage.md).
    # The soft tissue's 1 s correlation leaves 8 blocks per fit: the mean of e'C^-1 e tells
    # half the covariance from a right one, the per-fit distribution cannot.
    q, blocks, refused, *_ = _judged(device, "field-linear", range(6001, 6061), migration="fit")
    assert q.size >= 40 and refused <= 6
    _assert_calibrated(q, blocks, wrong=(0.5, 2.0), pit_rejects=False)


def test_the_jackknife_leaves_the_considered_terms_footprint_to_them(device):
    # The default, and the ablation of benchmarks/bench_cor_ablations.py §3: the part of the
    # residuals the considered migration terms would explain is taken out of the jackknife's
    # residuals (the consider covariance counts it); with it left in, the centre and the
    # considered shifts are the same and the part the jackknife reads (the covariance less the
    # shared part) is several times larger: the person's departure from the nominal counted
    # twice.
    from exodesign.cor import sensor_ml

    trial = simulate_trial(device, "right", COR, errors="migration-real", seed=5,
                           n_samples=1500, half_angle_deg=50.0)
    assert not sensor_ml.JACKKNIFE_SEES_CONSIDERED
    default = fit_trial(trial, device)
    try:
        sensor_ml.JACKKNIFE_SEES_CONSIDERED = True
        double = fit_trial(trial, device)
    finally:
        sensor_ml.JACKKNIFE_SEES_CONSIDERED = False
    assert np.array_equal(double.centre, default.centre)
    assert double.systematic.keys() == default.systematic.keys()
    assert "migration_amplitude_x" in default.systematic
    for name, g in default.systematic.items():
        np.testing.assert_allclose(double.systematic[name], g, rtol=1e-12, atol=1e-15)
    shared = sum(np.outer(g, g) for g in default.systematic.values())
    assert np.trace(default.covariance - shared) < 0.5 * np.trace(double.covariance - shared)
    assert np.trace(default.covariance - shared) > 0


@pytest.mark.parametrize("side", ["right", "left"])
def test_the_plane_amplitude_term_is_the_nominals_own_plane_form(side):
    # The considered migration_amplitude_x multiplies the nominal's plane-dependent
    # anterior-posterior form: per unit of its amplitude, the x part of the nominal path
    # (whose rate along x is 0), about its mean.
    from exodesign.cor.migration import (
        NOMINAL_POSTERIOR_MM_PER_DEG,
        form_regressor,
        nominal_path,
        nominal_shift,
    )

    rng = np.random.default_rng(4)
    centre = np.array([0.004, -0.01, 0.02])
    dirs = rng.normal(size=(300, 3))
    dirs[:, 1] = -np.abs(dirs[:, 1])
    points = centre + 0.18 * dirs / np.linalg.norm(dirs, axis=1, keepdims=True)
    x = -nominal_path(points, centre, side)[:, 0] / (NOMINAL_POSTERIOR_MM_PER_DEG * 0.18 / math.pi)
    # The fit computes it on the points with the nominal taken out (the arm from where the
    # centre is at each sample, as the path is).
    shifted = points + nominal_shift(points, centre, side)
    np.testing.assert_allclose(form_regressor(shifted, centre, "amplitude", side), x - x.mean(),
                               atol=1e-5)
    assert np.ptp(x) > 0.1   # the form varies over these directions


def _nominal_shoulder(side, directions):
    """The nominal migration (n, 3) m of a shoulder whose arm points along ``directions``:
    written from the formula (elevation and plane of the arm itself), not from nominal_path."""
    from exodesign.cor.migration import (
        NOMINAL_POSTERIOR_MM_PER_DEG,
        nominal_rate,
        nominal_shape,
    )

    e = np.arccos(-directions[:, 1])
    lateral = directions[:, 2] if side == "right" else -directions[:, 2]
    p = np.arctan2(directions[:, 0], lateral)
    s = nominal_shape(e)
    posterior = math.radians(1.0) ** -1 * 1e-3 * NOMINAL_POSTERIOR_MM_PER_DEG * np.cos(2 * p)
    return np.outer(s, nominal_rate(side)) - np.outer(posterior * s, [1.0, 0.0, 0.0])


@pytest.mark.parametrize("side", ["right", "left"])
def test_the_nominal_path_is_measured_from_the_moving_centre(side):
    # The humerus's elevation is from where the centre is at that sample: points of an arm
    # of 180 mm on a centre that moves by the nominal give back that path (measured from the
    # time-averaged centre, the elevation is off by up to 6 degrees: millimetres of path).
    from exodesign.cor.migration import nominal_path

    rng = np.random.default_rng(8)
    dirs = rng.normal(size=(400, 3))
    dirs[:, 1] = -np.abs(dirs[:, 1])
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    path = _nominal_shoulder(side, dirs)
    mean_centre = np.array([0.01, -0.005, 0.012])
    points = mean_centre + path - path.mean(axis=0) + 0.18 * dirs
    np.testing.assert_allclose(nominal_path(points, mean_centre, side), path, atol=1e-7)
    assert np.ptp(path[:, 1]) > 0.03   # tens of millimetres: the test could fail


def test_a_shoulder_that_moves_as_the_nominal_is_fitted_to_its_noise(device):
    # A human shoulder whose migration is exactly the nominal (a 40 degree Lissajous about the
    # horizontal, readings of a sphere whose centre moves): the COR is its time average to
    # within the noise (the elevation read from the time-averaged centre left 3 mm along x and
    # 8 mm along z).
    n = 2000
    t = np.linspace(0.0, 1.0, n)
    e = np.radians(90.0 + 40.0 * np.sin(2 * np.pi * 3 * t))
    p = np.radians(30.0 + 40.0 * np.sin(2 * np.pi * 2 * t + 0.7))
    dirs = np.stack([np.sin(e) * np.sin(p), -np.cos(e), np.sin(e) * np.cos(p)], axis=1)
    path = _nominal_shoulder("right", dirs)
    centres = COR + path - path.mean(axis=0)
    P = centres + 0.18 * dirs
    dist = np.linalg.norm(P, axis=1)
    u = P / dist[:, None]
    r = np.stack([np.arcsin(u[:, 1]), np.arctan2(u[:, 0], u[:, 2]), dist - 0.18], axis=1)
    r = r + np.random.default_rng(3).normal(0.0, 1.0, r.shape) * sensor_sigma() * 0.1
    fit = fit_ml(device, "right", r, human=True)
    assert np.linalg.norm(fit.centre - COR) < 1e-4


def _lag_estimates(device, errors, protocol, seeds):
    """Fits that kept a slide lag (its estimate and SD, ms) and how many trials there were."""
    from exodesign.exceptions import SimulationError

    est, n = [], 0
    for seed in seeds:
        cor = np.random.default_rng(seed).uniform(-0.02, 0.02, 3)
        try:
            trial = simulate_trial(device, "right", cor, protocol=protocol, errors=errors,
                                   seed=seed, n_samples=800, half_angle_deg=50.0)
        except SimulationError:
            continue
        n += 1
        fit = fit_trial(trial, device)
        if "lag_dl" in fit.calibration:
            est.append((fit.calibration["lag_dl"] * 1e3, fit.calibration_sd["lag_dl"] * 1e3))
    return np.array(est).reshape(-1, 2), n


def test_a_moving_shoulder_is_not_taken_for_a_slide_lag(device):
    # migration-real has no lag. Tested against its jackknife SD alone, a lag stood in for the
    # person's departure from the nominal migration in 8 of these 29 spirals (estimates of
    # -30 to 71 ms, and fits refused on a 100 mm SD); the SD now holds what the considered
    # departure could move it by.
    est, n = _lag_estimates(device, "migration-real", "spiral", range(7001, 7031))
    assert n >= 25 and len(est) <= 1, est


def test_a_slide_lag_on_a_moving_shoulder_is_still_found(device):
    # The same shoulders with a 50 ms slide lag, out and back (the motion that shows a lag):
    # where it is kept, it is the lag (the fits that do not keep it are calibrated without it:
    # out and back cancels it to first order).
    from exodesign.simulate.errors import AngleNoise, SlideLag, SlideNoise
    from exodesign.simulate.rhythm import ShoulderRhythm

    lagged = ErrorModel("rhythm-lag", (AngleNoise(phi_deg=0.2, theta_deg=0.2),
                                       SlideNoise(sd_mm=0.2), ShoulderRhythm(random=True),
                                       SlideLag(tau_ms=50.0)), "a moving shoulder, 50 ms lag")
    est, n = _lag_estimates(device, lagged, "spiral-return", range(7001, 7031))
    assert n >= 25 and len(est) >= n // 3, (est, n)
    assert abs(np.median(est[:, 0]) - 50.0) < 5.0, est
    assert np.all(np.abs(est[:, 0] - 50.0) < 4.0 * est[:, 1]), est


def test_a_shoulder_outside_the_literature_is_widened_or_refused(device):
    # The earlier mock-up's linear shoulder (0.28 mm/deg superior, no medial part) on the worn
    # device, seeds 6101-6160 (neither tuning nor report seeds): the default fit's priors do
    # not hold it, and without the prior check 2-5 % of its fits were covered (errors of 30 mm
    # against SDs of 12). The trial shows its rates are off: the migration's covariance widens
    # by the check's own scale, or the fit is refused. Not calibrated (scale 1.36 here: the
    # check sees the observable part of the departure only); covered in most fits.
    q, _, refused, unlike, widened, reasons = _judged(device, "field-linear", range(6101, 6161))
    n = q.size + refused
    assert n >= 50
    assert np.mean(q <= 7.815) >= 0.75
    # nearly every fit is widened; those beyond the check's 95 % level say why, in JSON too
    assert widened >= 0.9 * n and unlike >= 5
    for reason, quality in reasons:
        assert "migrates unlike the literature's shoulders" in reason
        assert quality["migration_unlike"] is True and quality["migration_scale"] > 2.6
