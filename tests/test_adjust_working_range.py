"""Aligning for a working range of elevation: the averaged centre, the floor, CLI and study."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from exodesign.adjust import Cor, recommend
from exodesign.adjust.working_range import WorkingRange, floor, prior_rate, retarget
from exodesign.cli import main
from exodesign.cor import fit_trial
from exodesign.cor.migration import NOMINAL_RATE_MM_PER_DEG, RATE_RMS_MM_PER_DEG
from exodesign.exceptions import AdjustmentError
from exodesign.population import Population
from exodesign.redesign.working_floor import (
    RATE_RANGES_MM_PER_DEG,
    draw_rates,
    population_floor,
)
from exodesign.simulate import simulate_trial
from exodesign.trial import write_trial_csv

PER_DEG = math.pi / 180.0


def _cor(rate_mm_per_deg=(0.1, 0.3, -0.2), elevation_deg=70.0, **kw) -> Cor:
    rate = np.array(rate_mm_per_deg) * 1e-3 / PER_DEG
    return Cor(np.array([4.0, -6.0, 9.0]) * 1e-3, covariance=np.eye(3) * 4e-6,
               label="right COR", elevation_mean=math.radians(elevation_deg),
               migration=rate, migration_sd=np.array([0.01, 0.02, 0.03]) * 1e-3 / PER_DEG,
               shoulder="human", **kw)


@pytest.mark.parametrize("lo_hi", [(90.0, 150.0), (0.0, 40.0), (30.0, 31.0)])
def test_floor_is_the_brute_force_average_over_the_range(lo_hi):
    cor = _cor()
    working = WorkingRange.from_deg(*lo_hi)
    moved, target, _ = retarget(cor, working)
    # the moving centre c(e) = c0 + m (e - e_trial), sampled densely and uniformly over the
    # range (cell midpoints)
    n = 200_000
    e = working.low + working.span * (np.arange(n) + 0.5) / n
    path = cor.position + np.outer(e - cor.elevation_mean, cor.migration)
    mean = path.mean(axis=0)
    np.testing.assert_allclose(moved.position, mean, atol=1e-12)
    # the best static origin is the mean: any other point does worse (RMS over the range)
    def rms(o):
        return math.sqrt(float(np.mean(np.sum((path - o) ** 2, axis=1))))
    assert target.floor_rms == pytest.approx(rms(mean), rel=1e-6)
    for step in (np.array([1e-3, 0, 0]), np.array([0, -2e-3, 1e-3])):
        assert rms(mean + step) > target.floor_rms
        assert rms(mean + step) == pytest.approx(math.hypot(target.floor_rms,
                                                            np.linalg.norm(step)), rel=1e-6)
    worst = float(np.max(np.linalg.norm(path - mean, axis=1)))
    assert target.floor_max == pytest.approx(worst, rel=2.0 / n)


def test_target_moves_with_the_range_by_rate_times_mean_shift():
    cor = _cor()
    a, ta, _ = retarget(cor, WorkingRange.from_deg(20, 60))
    b, tb, _ = retarget(cor, WorkingRange.from_deg(100, 140))
    np.testing.assert_allclose(b.position - a.position, cor.migration * math.radians(80.0),
                               atol=1e-12)
    # same span, same floor; the rate's SD enters the covariance as (SD x shift)^2
    assert ta.floor_rms == pytest.approx(tb.floor_rms, rel=1e-12)
    delta = math.radians(120.0 - 70.0)
    np.testing.assert_allclose(np.diag(b.covariance) - np.diag(cor.covariance),
                               (cor.migration_sd * delta) ** 2, rtol=1e-9)
    # the range centred on the trial's mean elevation leaves the COR where it was
    same, _, _ = retarget(cor, WorkingRange.from_deg(50, 90))
    np.testing.assert_allclose(same.position, cor.position, atol=1e-15)


def test_prior_rate_without_a_fitted_one_and_none_for_a_rigid_shoulder():
    bare = dataclasses.replace(_cor(), migration=None, migration_sd=None)
    moved, target, notes = retarget(bare, WorkingRange.from_deg(100, 140))
    assert target.rate_source == "prior" and len(notes) == 1
    assert "kept no migration rate" in notes[0] and f"{NOMINAL_RATE_MM_PER_DEG:.2f}" in notes[0]
    rate, sd = prior_rate()
    np.testing.assert_allclose(moved.position - bare.position, rate * math.radians(50.0))
    np.testing.assert_allclose(sd * 1e3 * PER_DEG, RATE_RMS_MM_PER_DEG)
    rigid = dataclasses.replace(bare, shoulder="rigid")
    moved, target, notes = retarget(rigid, WorkingRange.from_deg(100, 140))
    assert target.rate_source == "rigid" and target.floor_rms == 0.0 and not notes
    np.testing.assert_array_equal(moved.position, rigid.position)


def test_refusals():
    with pytest.raises(AdjustmentError, match="arm elevation"):
        retarget(Cor(np.zeros(3), label="right COR"), WorkingRange.from_deg(0, 90))
    for lo, hi in ((60, 20), (-5, 30), (10, 181), (40, 40)):
        with pytest.raises(AdjustmentError, match="0 <= LO < HI <= 180"):
            WorkingRange.from_deg(lo, hi)


def _trials(device, folder, errors):
    out = {}
    for side, cor, seed in (("right", (6, -4, 8), 3), ("left", (-5, 7, -9), 4)):
        trial = simulate_trial(device, side, np.array(cor) * 1e-3, errors=errors,
                               seed=seed, n_samples=600)
        path = folder / f"{side}.csv"
        write_trial_csv(trial, path)
        out[side] = (trial, path)
    return out


@pytest.fixture(scope="module")
def trials(tmp_path_factory, device):
    """Trials of the earlier mock-up's linear shoulder (what ``--migration fit`` measures)."""
    return _trials(device, tmp_path_factory.mktemp("wr"), "field-linear")


@pytest.fixture(scope="module")
def human_trials(tmp_path_factory, device):
    """Trials of the mock-up's realistic shoulder (what the default fit is built for: on the
    linear one it refuses, its migration unlike the literature's)."""
    return _trials(device, tmp_path_factory.mktemp("wr_human"), "field")


def _json(capsys, argv):
    code = main([*argv, "--json"])
    cap = capsys.readouterr()
    assert code == 0, cap.err
    return json.loads(cap.out)


def test_fit_carries_the_trial_elevation_and_recommend_uses_it(trials, device):
    trial, _ = trials["right"]
    fit = fit_trial(trial, device, migration="fit")
    cor = Cor.from_fit(fit)
    assert "migration_y" in fit.calibration  # the field trial's migration is measured
    assert 0.0 < cor.elevation_mean < math.pi and cor.migration[1] == fit.calibration[
        "migration_y"]
    adj = recommend(device, {"right": fit}, working_range=WorkingRange.from_deg(90, 150))
    out = adj.to_json()
    assert out["working_range_deg"] == [90.0, 150.0]
    expect, _ = floor(cor.migration, WorkingRange.from_deg(90, 150))
    assert out["misalignment_floor_mm"] == pytest.approx(expect * 1e3, abs=1e-5)
    shift = out["working_range"]["right"][0]["target_shift_mm"]
    np.testing.assert_allclose(
        shift, cor.migration * (math.radians(120.0) - cor.elevation_mean) * 1e3, atol=1e-5)


def test_cli_json_keys_one_side_bilateral_and_saved_fits(human_trials, capsys, tmp_path):
    right, left = str(human_trials["right"][1]), str(human_trials["left"][1])
    # What is checked is the working range's JSON and text, whatever the fits' verdicts (a
    # 600-sample trial's migration SD sits near the 20 mm the verdict refuses at).
    accept = ("--accept-unusable",)
    one = _json(capsys, ["adjust", "--trial", right, "--working-range-deg", "90:150", *accept])
    assert one["working_range_deg"] == [90.0, 150.0]
    assert isinstance(one["misalignment_floor_mm"], float)
    assert one["misalignment_floor_max_mm"] == pytest.approx(
        one["misalignment_floor_mm"] * math.sqrt(3.0), rel=1e-5)
    both = _json(capsys, ["adjust", "--trial-right", right, "--trial-left", left,
                          "--working-range-deg", "90:150", *accept])
    assert set(both["misalignment_floor_mm"]) == {"right", "left"}
    assert both["misalignment_floor_mm"]["right"] == pytest.approx(
        one["misalignment_floor_mm"], abs=1e-9)
    plain = _json(capsys, ["adjust", "--trial", right, *accept])
    assert "working_range_deg" not in plain and "misalignment_floor_mm" not in plain
    # a saved fit carries what the working range needs: same answer as from the trial
    fit = _json(capsys, ["fit", right])
    assert fit["shoulder"] == "human" and 0 < fit["trial_elevation_mean_deg"] < 180
    (tmp_path / "r.json").write_text(json.dumps(fit))
    saved = _json(capsys, ["adjust", "--fit", str(tmp_path / "r.json"),
                           "--working-range-deg", "90:150", *accept])
    for key in ("misalignment_floor_mm", "working_range", "setting_mm"):
        assert saved[key] == pytest.approx(one[key]) if key != "working_range" else \
            saved[key]["right"][0]["target_shift_mm"] == pytest.approx(
                one[key]["right"][0]["target_shift_mm"], abs=1e-5), key
    # text: the floor is printed beside the plan
    assert main(["adjust", "--trial", right, "--working-range-deg", "90:150", *accept]) == 0
    text = capsys.readouterr().out
    assert "aligned for 90–150° of elevation" in text and "mm RMS" in text


def test_cli_refuses_a_working_range_without_a_trial(capsys):
    assert main(["adjust", "--cor-mm", "1,2,3", "--side", "right",
                 "--working-range-deg", "20:60"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "needs the trial's arm elevation" in err
    assert main(["adjust", "--cor-mm", "1,2,3", "--side", "right",
                 "--working-range-deg", "60"]) == 2
    assert "LO:HI degrees" in capsys.readouterr().err


def test_rate_ranges_match_the_prior_sds():
    rms = [math.sqrt((hi ** 3 - lo ** 3) / (3 * (hi - lo))) for lo, hi in RATE_RANGES_MM_PER_DEG]
    np.testing.assert_allclose(rms[1:], RATE_RMS_MM_PER_DEG[1:], atol=0.01)
    assert rms[0] == pytest.approx(RATE_RMS_MM_PER_DEG[0], abs=0.03)
    rates = draw_rates(20_000, 1) * 1e3 * PER_DEG
    for k, (lo, hi) in enumerate(RATE_RANGES_MM_PER_DEG):
        assert lo <= rates[:, k].min() and rates[:, k].max() <= hi


def test_population_floor_worse_shoulder_and_share(tmp_path):
    n = 400
    cor = np.zeros((2 * n, 3))
    pop = Population(subject=np.repeat([f"s{i}" for i in range(n)], 2),
                     side=np.tile(["right", "left"], n), cor=cor)
    working = WorkingRange.from_deg(60, 120)
    result = population_floor(pop, working, tolerance=0.013, seed=5)
    rates = draw_rates(2 * n, 5).reshape(n, 2, 3)
    speed = np.linalg.norm(rates, axis=2).max(axis=1)
    np.testing.assert_allclose(result.floor_rms, speed * working.span / math.sqrt(12))
    assert result.exceeds == pytest.approx(np.mean(speed * working.span / math.sqrt(12) > 0.013))
    assert 0.0 < result.exceeds < 1.0 and result.exceeds_max >= result.exceeds
    assert result.nominal_rms == pytest.approx(
        NOMINAL_RATE_MM_PER_DEG * 1e-3 / PER_DEG * working.span / math.sqrt(12))
    # a range twice as wide doubles every floor
    wide = population_floor(pop, WorkingRange.from_deg(60, 180), tolerance=0.013, seed=5)
    np.testing.assert_allclose(wide.floor_rms, 2 * result.floor_rms)


def test_study_cli_reports_the_floor(capsys):
    out = _json(capsys, ["study", "--ansur", "--n", "300", "--working-range-deg", "90:150",
                         "--time-limit", "20"])
    w = out["working_range"]
    assert out["working_range_deg"] == [90.0, 150.0] == w["working_range_deg"]
    f = w["misalignment_floor_mm"]
    assert f["p5"] <= f["p50"] <= f["p95"] <= f["max"]
    assert 0.0 <= w["floor_exceeds_tolerance_fraction"] <= 1.0
    # worse shoulder of two draws, 60 deg span: at least the least rate's floor
    assert f["p5"] >= 0.3 * 60.0 / math.sqrt(12.0)


def test_saved_fit_fields_are_checked(trials, capsys):
    from exodesign.adjust.fit_json import parse_fit_json

    fit = _json(capsys, ["fit", str(trials["right"][1]), "--migration", "fit"])
    saved = parse_fit_json(json.dumps(fit), source="f.json").cor
    assert saved.elevation_mean == pytest.approx(math.radians(fit["trial_elevation_mean_deg"]))
    assert saved.shoulder == "human" and saved.migration is not None
    for key, value, words in (("trial_elevation_mean_deg", 200, "0-180 degrees"),
                              ("trial_elevation_mean_deg", "high", "expected a number"),
                              ("shoulder", "robot", "'human' or 'rigid'")):
        bad = {**fit, key: value}
        with pytest.raises(AdjustmentError, match=f"f.json: field '{key}'.*{words}"):
            parse_fit_json(json.dumps(bad), source="f.json")
    older = {k: v for k, v in fit.items() if k != "trial_elevation_mean_deg"}
    cor = parse_fit_json(json.dumps(older), source="old.json").cor
    with pytest.raises(AdjustmentError, match="trial_elevation_mean_deg"):
        retarget(cor, WorkingRange.from_deg(90, 150))
