"""The mock-up's moving shoulder: ShoulderRhythm (non-linear in elevation and plane, per person)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from exodesign import SimulationError
from exodesign.simulate import ERROR_PRESETS, ShoulderRhythm, simulate_trial
from exodesign.simulate.rhythm import SPREAD, plane_of_elevation_deg, rhythm_shape
from exodesign.simulate.sources import ErrorModel


def test_shape_slopes_grow_by_exp_steepening_per_100_degrees():
    e = np.array([39.999, 40.001, 139.999, 140.001, 89.999, 90.001])
    s = rhythm_shape(e, 0.5)
    slope = (s[1::2] - s[::2]) / 0.002
    assert slope[1] / slope[0] == pytest.approx(math.exp(0.5), rel=1e-5)
    assert slope[2] == pytest.approx(1.0, rel=1e-5)   # slope 1 at 90°: the rates are there
    assert rhythm_shape(np.array([0.0]), 0.5)[0] == 0.0
    np.testing.assert_allclose(rhythm_shape(e, 0.0), e)


def test_plane_of_elevation():
    up, ant = np.array([0.0, 1.0, 0.0]), np.array([1.0, 0.0, 0.0])
    d = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [math.sqrt(0.5), 0.0, math.sqrt(0.5)]])
    np.testing.assert_allclose(plane_of_elevation_deg(d, up, ant), [0.0, 90.0, 45.0],
                               atol=1e-12)


def _trial(device, source, seed=3, **kw):
    model = ErrorModel("rhythm-only", (source,), "")
    return simulate_trial(device, "right", [0.01, -0.005, 0.01], errors=model, seed=seed,
                          n_samples=600, half_angle_deg=50.0, **kw)


def test_rise_follows_the_rhythm_and_the_plane_moves_the_centre(device):
    rh = ShoulderRhythm(superior_mm_per_deg=0.6, medial_mm_per_deg=0.0,
                        posterior_frontal_mm_per_deg=0.2, posterior_sagittal_mm_per_deg=-0.2,
                        steepening=0.0)
    t = _trial(device, rh)
    c = t.truth["cor_path_m"] * 1e3
    start = np.asarray(t.truth["cor_kcf_mm"])
    d = t.truth["contact_true_m"] - t.truth["cor_path_m"]
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    e = np.degrees(np.arccos(np.clip(-d[:, 1], -1, 1)))
    # Without steepening the rise is linear: 0.6 mm per degree from the start pose.
    e0 = np.degrees(np.arccos(-(t.truth["contact_true_m"][0] - t.truth["cor_path_m"][0])[1]
                              / np.linalg.norm(t.truth["contact_true_m"][0]
                                               - t.truth["cor_path_m"][0])))
    np.testing.assert_allclose(c[:, 1] - start[1], 0.6 * (e - e0), atol=0.05)
    # The anterior–posterior part changes with the plane at a given elevation: not a function
    # of the elevation alone (the fit's linear model cannot be the truth here).
    assert np.ptp(c[:, 0]) > 5.0
    assert t.shoulder == "human"
    assert t.truth["migration_max_mm"] > 20.0


def test_random_people_are_drawn_within_the_spread_and_repeat_with_the_seed(device):
    people = [_trial(device, ShoulderRhythm(random=True), seed=s).truth["rhythm"]
              for s in range(6)]
    for who in people:
        for name, (lo, hi) in SPREAD.items():
            assert lo <= who[name] <= hi
    assert len({round(p["superior_mm_per_deg"], 9) for p in people}) == 6
    again = _trial(device, ShoulderRhythm(random=True), seed=2).truth["rhythm"]
    assert again == people[2]


def test_presets_and_rigid_statement(device):
    assert any(isinstance(s, ShoulderRhythm) for s in ERROR_PRESETS["migration-real"].sources)
    assert any(isinstance(s, ShoulderRhythm) for s in ERROR_PRESETS["field-real"].sources)
    noise = simulate_trial(device, "right", [0.01, 0, 0], errors="noise", seed=1,
                           n_samples=200)
    assert noise.shoulder == "rigid"


@pytest.mark.parametrize("bad", [{"steepening": 4.0}, {"superior_mm_per_deg": math.nan},
                                 {"random": 1}])
def test_bad_magnitudes_are_refused(bad):
    with pytest.raises(SimulationError):
        ShoulderRhythm(**bad)
