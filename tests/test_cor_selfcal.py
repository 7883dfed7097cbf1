import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from exodesign.cor.selfcal import (
    CATALOGUE,
    decide,
    play,
    slide_backlash_regressor,
    slide_velocity,
    smooth,
)
from exodesign.cor.sensor_ml import ReadingModel, sensor_sigma
from exodesign.simulate import simulate_trial


def _play_reference(x, width):
    h = 0.5 * width
    y = float(x[0])
    out = []
    for v in x:
        y = min(max(y, v - h), v + h)
        out.append(y)
    return np.array(out)


@settings(max_examples=150, deadline=None)
@given(st.lists(st.floats(-1.0, 1.0), min_size=1, max_size=200), st.floats(0.0, 0.8),
       st.booleans())
def test_vectorised_play_equals_the_recursion(values, width, rounded):
    x = np.round(np.array(values), 1) if rounded else np.array(values)  # plateaus too
    np.testing.assert_allclose(play(x, width), _play_reference(x, width), atol=1e-15)


def test_play_on_a_smooth_path_lags_by_half_the_band_and_sticks_at_reversals():
    t = np.linspace(0.0, 1.0, 2001)
    x = np.sin(2 * np.pi * 2 * t)
    y = play(x, 0.2)
    np.testing.assert_allclose(y, _play_reference(x, 0.2), atol=1e-15)
    lag = x - y
    assert np.all(np.abs(lag) <= 0.1 + 1e-12) and np.max(lag) == pytest.approx(0.1)
    # Inside the band (taking up the play after a reversal) the output stands still.
    inside = np.flatnonzero(np.abs(lag[1:]) < 0.1 - 1e-9) + 1
    np.testing.assert_array_equal(y[inside], y[inside - 1])


def test_slide_regressor_with_a_known_width_is_the_play_state():
    t = np.linspace(0.0, 1.0, 3000)
    x = 0.004 * np.sin(2 * np.pi * 3 * t)
    b = 4e-4
    measured = play(x, b)
    q = slide_backlash_regressor(x, measured, width=b)
    xs = smooth(x)
    np.testing.assert_allclose(q, np.clip((xs - play(xs, b)) / (b / 2), -1, 1), atol=1e-12)
    # Without the width, the fixed point finds it from the gap: true = reading + (b / 2) q.
    q_free = slide_backlash_regressor(x, measured)
    half = float(q_free @ (x - measured - np.mean(x - measured))) / float(q_free @ q_free)
    assert half == pytest.approx(b / 2, rel=0.05)


def test_slide_velocity_keeps_the_turns():
    # A slide swinging with a 4 s period, sampled at 100 Hz for 20 s: the velocity the lag
    # regresses on must keep its amplitude (a 41-sample moving average loses 1.7 % of it).
    t = np.arange(2000) * 0.01
    w = 2 * np.pi / 4.0
    v = slide_velocity(0.01 * np.sin(w * t), t)
    inner = slice(50, -50)
    np.testing.assert_allclose(v[inner], 0.01 * w * np.cos(w * t[inner]), atol=2e-4 * 0.01 * w)
    assert np.all(slide_velocity(np.full(4, 0.01), t[:4]) == 0.0)


def _information(n_cal, scale=1e10):
    rng = np.random.default_rng(0)
    J = rng.normal(size=(500, 4 + n_cal))
    return scale * (J.T @ J) / 500


def test_negative_backlash_is_dropped_before_significance():
    params = (CATALOGUE["backlash_dl"], CATALOGUE["l_init_error"])
    F = _information(2)
    sd = math.sqrt(float(np.linalg.inv(F)[4, 4]))
    verdict = decide(F, np.array([-20 * sd, 1e-4]), params, 1.0)
    assert verdict is not None
    j, why = verdict
    assert params[j].name == "backlash_dl" and why.reason.startswith("negative dead band")
    # An l_init error may have either sign: a large negative one is kept.
    assert decide(F, np.array([20 * sd, -1e-4]), params, 1.0) is None


def test_slide_parameters_move_the_points_exactly_linearly(device):
    """The slide is prismatic: the linear update equals the chain at the corrected readings."""
    trial = simulate_trial(device, "left", [0.01, -0.004, 0.008], protocol="spiral",
                           errors="noise", seed=2, n_samples=300)
    model = ReadingModel(device, "left", trial.readings, None, sensor_sigma())
    m = model.with_params((CATALOGUE["backlash_dl"], CATALOGUE["l_init_error"]),
                          model.predicted_slide(np.array([0.01, -0.004, 0.008]), 0.18))
    assert m.linear
    kappa = np.array([1.5e-3, -2.0e-3])
    p_lin, _ = m.points(kappa)
    r = m.corrected(kappa)
    p_chain = device.contact_points("left", r[:, 0], r[:, 1], r[:, 2])
    np.testing.assert_allclose(p_lin, p_chain, atol=1e-12)
    angle = model.with_params((CATALOGUE["phi_offset"],))
    assert not angle.linear
    p_ang, _ = angle.points(np.array([math.radians(1.0)]))
    ra = angle.corrected(np.array([math.radians(1.0)]))
    np.testing.assert_allclose(p_ang, device.contact_points("left", ra[:, 0], ra[:, 1],
                                                            ra[:, 2]), atol=1e-12)
