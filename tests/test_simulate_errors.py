"""Error sources and presets: each does what it says, statistically (seeded)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from exodesign import SimulationError
from exodesign.simulate import (
    ERROR_PRESETS,
    AngleNoise,
    Backlash,
    ErrorModel,
    JointPlay,
    LInitError,
    Planar,
    Quantisation,
    SlideNoise,
    ZeroOffset,
    error_model,
    play_operator,
    simulate_trial,
)

# A planar sweep with a misalignment along the link: d_l and phi go up and down twice.
COR = np.array([0.02, 0.005, 0.0])
SWEEP = Planar(half_angle_deg=40, cycles=2)


def run(device, errors, *, seed=0, n=4000, protocol=SWEEP, cor=COR):
    return simulate_trial(device, "right", cor, protocol=protocol, errors=errors, seed=seed,
                          n_samples=n)


def err(trial, name):
    key = {"phi": "phi_true_rad", "theta": "theta_true_rad", "d_l": "dl_true_m"}[name]
    return getattr(trial, name) - trial.truth[key]


def test_angle_and_slide_noise_sds_match(device):
    t = run(device, ErrorModel("n", (AngleNoise(phi_deg=0.3, theta_deg=0.1),
                                     SlideNoise(sd_mm=0.25))), protocol="spiral")
    n = t.n_samples
    for name, sd in (("phi", math.radians(0.3)), ("theta", math.radians(0.1)),
                     ("d_l", 0.25e-3)):
        e = err(t, name)
        assert np.std(e) == pytest.approx(sd, rel=0.06)
        assert abs(np.mean(e)) < 4 * sd / math.sqrt(n)
    assert abs(np.corrcoef(err(t, "phi"), err(t, "theta"))[0, 1]) < 0.06  # independent


def test_quantisation_steps_are_the_set_size(device):
    step_deg, step_mm = 0.088, 0.01
    t = run(device, ErrorModel("q", (AngleNoise(), Quantisation(angle_step_deg=step_deg,
                                                                slide_step_mm=step_mm))),
            n=1000)
    for x, step in ((np.degrees(t.phi), step_deg), (np.degrees(t.theta), step_deg),
                    (t.d_l * 1e3, step_mm)):
        k = x / step
        np.testing.assert_allclose(k, np.round(k), atol=1e-6)
        diffs = np.unique(np.round(np.abs(np.diff(x)) / step)).astype(int)
        assert 1 in diffs  # neighbouring levels are one step apart
    # without noise, the quantisation error is within half a step
    q = run(device, Quantisation(slide_step_mm=step_mm), n=1000)
    assert np.abs(err(q, "d_l")).max() <= 0.5 * step_mm * 1e-3 + 1e-15
    assert np.abs(err(q, "d_l")).max() > 0.4 * step_mm * 1e-3


def _by_direction(true: np.ndarray, error: np.ndarray, width: float):
    """Errors of samples in steady motion (the input moved > width since the last reversal)."""
    v = np.diff(true, prepend=true[0])
    up, down, since, last = [], [], 0.0, 0.0
    for k in range(1, true.size):
        s = np.sign(v[k])
        if s != last:
            since, last = 0.0, s
        since += abs(v[k])
        if since > width:
            (up if s > 0 else down).append(error[k])
    return np.array(up), np.array(down)


def test_backlash_hysteresis_has_the_set_width(device):
    width = 0.8e-3
    t = run(device, Backlash(width_mm=0.8), n=2000)
    true = t.truth["dl_true_m"]
    assert np.ptp(true) > 10 * width  # the slide really goes up and down
    up, down = _by_direction(true, err(t, "d_l"), width)
    assert up.size > 200 and down.size > 200
    np.testing.assert_allclose(up, -width / 2, atol=1e-12)  # lags behind when rising
    np.testing.assert_allclose(down, width / 2, atol=1e-12)  # and when falling
    assert np.abs(err(t, "d_l")).max() <= width / 2 + 1e-15
    np.testing.assert_array_equal(t.phi, t.truth["phi_true_rad"])  # only d_l is affected


def test_joint_play_is_a_dead_band_on_the_angles(device):
    play = math.radians(0.5)
    t = run(device, JointPlay(phi_deg=0.5, theta_deg=0.0), n=2000)
    up, down = _by_direction(t.truth["phi_true_rad"], err(t, "phi"), play)
    np.testing.assert_allclose(up, -play / 2, atol=1e-12)
    np.testing.assert_allclose(down, play / 2, atol=1e-12)
    np.testing.assert_array_equal(t.d_l, t.truth["dl_true_m"])


def test_play_operator_starts_centred_and_follows():
    x = np.array([0.0, 0.2, 0.6, 1.0, 0.9, 0.5, 0.4])
    np.testing.assert_allclose(play_operator(x, 0.4), [0, 0, 0.4, 0.8, 0.8, 0.7, 0.6])
    np.testing.assert_array_equal(play_operator(x, 0.0), x)


def test_fixed_zero_offsets_shift_the_mean(device):
    t = run(device, ZeroOffset(phi_deg=1.5, theta_deg=-0.7, dl_mm=0.3), n=200)
    np.testing.assert_allclose(err(t, "phi"), math.radians(1.5), atol=1e-12)
    np.testing.assert_allclose(err(t, "theta"), math.radians(-0.7), atol=1e-12)
    np.testing.assert_allclose(err(t, "d_l"), 0.3e-3, atol=1e-12)
    assert t.truth["zero_offset_phi_deg"] == 1.5
    assert t.zero_sd is None   # an offset nobody knew of: the trial states no tolerance
    noisy = run(device, ErrorModel("o", (ZeroOffset(phi_deg=1.5), AngleNoise())), n=2000)
    assert np.mean(err(noisy, "phi")) == pytest.approx(math.radians(1.5),
                                                       abs=4 * math.radians(0.2) / math.sqrt(2000))


def test_random_zero_offsets_are_drawn_per_trial_and_recorded(device):
    drawn = []
    for seed in range(40):
        t = run(device, ZeroOffset(phi_deg=1.0, random=True), seed=seed, n=20)
        e = np.degrees(err(t, "phi"))
        np.testing.assert_allclose(e, t.truth["zero_offset_phi_deg"], atol=1e-9)
        drawn.append(e[0])
        # A zero calibration good to 1°: the trial states the tolerance, not the offset.
        assert t.zero_sd == pytest.approx(math.radians(1.0))
    assert 0.6 < np.std(drawn) < 1.4
    assert run(device, AngleNoise(), n=20).zero_sd is None
    both = ErrorModel("two", (ZeroOffset(phi_deg=0.3, random=True),
                              ZeroOffset(theta_deg=0.4, random=True)))
    assert run(device, both, n=20).zero_sd == pytest.approx(math.radians(0.5))
    with pytest.raises(SimulationError, match="up to 10°"):
        ZeroOffset(theta_deg=12.0, random=True)


def test_l_init_error_states_the_design_value_and_moves_the_truth(device):
    t = run(device, LInitError(error_mm=4.0), n=300, protocol="spiral", cor=np.zeros(3))
    assert t.l_init == device.l_init
    assert t.truth["l_init_true_mm"] == pytest.approx(device.l_init * 1e3 + 4.0)
    true_pts = device.contact_points("right", t.phi, t.theta, t.d_l,
                                     l_init=t.truth["l_init_true_mm"] * 1e-3)
    stated = device.contact_points("right", t.phi, t.theta, t.d_l, l_init=t.l_init)
    r = t.truth["radius_mm"] * 1e-3
    assert np.abs(np.linalg.norm(true_pts, axis=1) - r).max() < 1e-12
    np.testing.assert_allclose(np.linalg.norm(stated, axis=1), r - 4e-3, atol=1e-12)
    spread = [run(device, LInitError(sd_mm=3.0), seed=s, n=10).truth["l_init_true_mm"]
              for s in range(40)]
    assert 2.0 < np.std(spread) < 4.2


def test_adding_a_source_keeps_the_other_sources_realisation(device):
    a = run(device, "noise", seed=3, n=500)
    b = run(device, error_model("noise") + Backlash(width_mm=1.0), seed=3, n=500)
    np.testing.assert_array_equal(a.phi, b.phi)
    backlash_only = play_operator(b.truth["dl_true_m"], 1e-3)
    np.testing.assert_allclose(b.d_l - backlash_only, a.d_l - a.truth["dl_true_m"], atol=1e-15)
    assert b.truth["errors"] == "noise+backlash"


def test_sources_apply_in_stage_order_whatever_the_listing(device):
    listed = ErrorModel("x", (Quantisation(slide_step_mm=0.05), SlideNoise(sd_mm=0.2)))
    t = run(device, listed, n=300)
    k = t.d_l * 1e3 / 0.05
    np.testing.assert_allclose(k, np.round(k), atol=1e-6)  # quantised after the noise
    assert [p["kind"] for p in listed.params()] == ["slide-noise", "quantisation"]


def test_presets_table(device):
    assert list(ERROR_PRESETS) == ["none", "noise", "paper-2d", "paper-3d", "field",
                                   "field-real", "field-linear", "migration-real",
                                   "migration-linear", "correlated", "sensor-drift", "cuff-lag",
                                   "daq-skew", "cuff-slip"]
    # field is the moving shoulder (issue 20); field-real its earlier name, the same model
    assert ERROR_PRESETS["field"].sources == ERROR_PRESETS["field-real"].sources
    assert all(m.description for m in ERROR_PRESETS.values())
    assert ERROR_PRESETS["none"].sources == ()
    noise = ERROR_PRESETS["noise"]
    assert [s.params() for s in noise.sources] == [
        {"kind": "angle-noise", "phi_deg": 0.2, "theta_deg": 0.2},
        {"kind": "slide-noise", "sd_mm": 0.2}]
    for name in ERROR_PRESETS:  # every preset runs on the default protocol
        t = simulate_trial(device, "left", [0.01, -0.005, 0.01], errors=name, seed=1,
                           n_samples=300)
        assert t.truth["errors"] == name
    t = simulate_trial(device, "left", [0.01, -0.005, 0.01], errors="field", seed=1,
                       n_samples=300)
    assert {"zero_offset_theta_deg", "gamma_rms_deg", "migration_max_mm"} <= set(t.truth)
    assert t.truth["l_init_true_mm"] != device.l_init * 1e3


@pytest.mark.parametrize(("make", "message"), [
    (lambda: AngleNoise(phi_deg=-0.1), r"'angle-noise': phi_deg must be a finite number >= 0"),
    (lambda: Backlash(width_mm=float("nan")), r"'backlash': width_mm must be a finite number"),
    (lambda: Quantisation(slide_step_mm="1"), r"'quantisation': slide_step_mm must be"),
    (lambda: error_model("noisy"), r"unknown error model 'noisy'; presets are none, noise, "
                                   r"paper-2d, paper-3d, field"),
    (lambda: ErrorModel("bad", (1.0,)), r"error model 'bad': 1.0 is not an error source"),
])
def test_bad_error_parameters(make, message):
    with pytest.raises(SimulationError, match=message):
        make()


def test_correlated_noise_is_gauss_markov(device):
    from exodesign.simulate import CorrelatedNoise
    from exodesign.simulate.errors import gauss_markov

    rng = np.random.default_rng(0)
    t = np.arange(200000) / 100.0
    x = gauss_markov(t, 2.0, 0.5, rng.standard_normal(t.size))
    assert np.std(x) == pytest.approx(2.0, rel=0.03)
    lag1 = float(np.corrcoef(x[:-1], x[1:])[0, 1])
    assert lag1 == pytest.approx(np.exp(-0.01 / 0.5), abs=0.005)  # 0.980
    src = CorrelatedNoise(phi_deg=0.3, theta_deg=0.3, dl_mm=0.3, tau_s=0.5)
    clean = simulate_trial(device, "right", [0.01, 0, 0], errors="none", seed=3,
                           n_samples=2000)
    noisy = simulate_trial(device, "right", [0.01, 0, 0], errors=src, seed=3, n_samples=2000)
    e = (noisy.d_l - clean.d_l) * 1e3
    assert np.std(e) == pytest.approx(0.3, rel=0.3)
    assert float(np.corrcoef(e[:-1], e[1:])[0, 1]) > 0.9
    with pytest.raises(SimulationError, match="tau_s"):
        CorrelatedNoise(tau_s=0.0)


def test_slide_lag_is_a_first_order_lag(device):
    from exodesign.simulate import SlideLag
    from exodesign.simulate.errors import first_order_lag

    t = np.arange(1000) / 100.0
    y = first_order_lag(t, 3.0 * t, 0.05)  # a ramp: behind by tau once settled
    np.testing.assert_allclose(y[100:], 3.0 * (t[100:] - 0.05), atol=1e-9)
    assert y[0] == 0.0
    # A step (linear over its one sample interval) settles as exp(-t / tau) after it.
    step = first_order_lag(t, (t >= 0.5).astype(float), 0.05)
    after = t >= 0.5
    gap = 1.0 - step[after][:40]
    np.testing.assert_allclose(gap[1:] / gap[:-1], math.exp(-0.01 / 0.05), rtol=1e-6)
    clean = simulate_trial(device, "right", [0.01, 0, 0], errors="none", seed=3,
                           n_samples=2000)
    lagged = simulate_trial(device, "right", [0.01, 0, 0], errors=SlideLag(tau_ms=50.0),
                            seed=3, n_samples=2000)
    np.testing.assert_array_equal(lagged.phi, clean.phi)  # the angles are not touched
    np.testing.assert_allclose(lagged.d_l, first_order_lag(clean.time, clean.d_l, 0.05),
                               atol=1e-15)
    with pytest.raises(SimulationError, match="tau_ms"):
        SlideLag(tau_ms=0.0)


def test_slide_delay_reads_the_slide_late(device):
    from exodesign.simulate import SlideDelay, SlideLag

    clean = simulate_trial(device, "right", [0.01, 0, 0], errors="none", seed=3,
                           n_samples=2000)
    late = simulate_trial(device, "right", [0.01, 0, 0], errors=SlideDelay(delay_ms=50.0),
                          seed=3, n_samples=2000)
    np.testing.assert_array_equal(late.phi, clean.phi)  # the angles are not touched
    # 50 ms at 100 Hz: five samples late, the first value held before the start.
    np.testing.assert_allclose(late.d_l[5:], clean.d_l[:-5], atol=1e-15)
    np.testing.assert_allclose(late.d_l[:5], clean.d_l[0], atol=1e-15)
    half = simulate_trial(device, "right", [0.01, 0, 0], errors=SlideDelay(delay_ms=5.0),
                          seed=3, n_samples=2000)  # half a sample: between the two
    np.testing.assert_allclose(half.d_l[1:], 0.5 * (clean.d_l[1:] + clean.d_l[:-1]),
                               atol=1e-15)
    # Not the first-order lag of the same constant: they differ to second order.
    lagged = simulate_trial(device, "right", [0.01, 0, 0], errors=SlideLag(tau_ms=50.0),
                            seed=3, n_samples=2000)
    gap = np.abs(late.d_l - lagged.d_l)[200:]
    assert 1e-6 < float(np.max(gap)) < 0.1 * float(np.max(np.abs(late.d_l - clean.d_l)))
    with pytest.raises(SimulationError, match="delay_ms"):
        SlideDelay(delay_ms=-1.0)
