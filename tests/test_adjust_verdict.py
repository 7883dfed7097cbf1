"""Instructions follow the fit's verdict (issue 21): unusable refused, doubtful named, ranges."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy import stats

from exodesign.adjust import Cor, recommend
from exodesign.cli import main
from exodesign.exceptions import AdjustmentError
from exodesign.simulate import simulate_trial
from exodesign.trial import write_trial_csv


@pytest.fixture(scope="module")
def short_sweep(tmp_path_factory, device):
    """The issue's case: an 8° sweep with time-correlated errors (the fit says unusable)."""
    trial = simulate_trial(device, "right", np.array([10e-3, -5e-3, 12e-3]), protocol="spiral",
                           errors="correlated", seed=3, n_samples=1000, half_angle_deg=8.0)
    path = tmp_path_factory.mktemp("verdict") / "short.csv"
    write_trial_csv(trial, path)
    return path


def _json(capsys, argv):
    code = main([*argv, "--json"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    return json.loads(captured.out)


def test_unusable_trial_is_refused_with_its_reason(short_sweep, capsys):
    fit = _json(capsys, ["fit", str(short_sweep), "--side", "right"])
    assert fit["quality"]["verdict"] == "unusable"
    code = main(["adjust", "--trial", str(short_sweep), "--side", "right"])
    captured = capsys.readouterr()
    assert code == 2 and captured.out == ""
    err = captured.err.strip()
    assert err.count("\n") == 0, err
    assert "unusable" in err and fit["quality"]["reason"] in err and "--accept-unusable" in err


def test_unusable_saved_fit_is_refused_and_can_be_accepted(short_sweep, tmp_path, capsys):
    fit = _json(capsys, ["fit", str(short_sweep), "--side", "right"])
    saved = tmp_path / "fit.json"
    saved.write_text(json.dumps(fit))
    assert main(["adjust", "--fit", str(saved)]) == 2
    assert "fit verdict 'unusable'" in capsys.readouterr().err
    out = _json(capsys, ["adjust", "--fit", str(saved), "--accept-unusable"])
    (q,) = out["cor_quality"]["right"]
    assert q["verdict"] == "unusable" and q["reason"] == fit["quality"]["reason"]
    assert q["sd_mm"] == pytest.approx(fit["cor_sd_mm"], rel=1e-6)
    assert any("accepted on request" in w for w in out["warnings"])
    # the prediction carries the fit's huge uncertainty, not a single number
    p = out["prediction"]
    assert p["nominal_mm"] == pytest.approx(out["residual_mm"])
    assert p["low_95_mm"] < p["expected_mm"] < p["high_95_mm"]
    assert p["high_95_mm"] - p["low_95_mm"] > 100.0
    # text: the verdict, the SDs and the range
    assert main(["adjust", "--fit", str(saved), "--accept-unusable"]) == 0
    text = capsys.readouterr().out
    assert "unusable, SD x" in text and "95 % range" in text


def test_doubtful_fit_is_named_in_a_warning(device):
    cor = Cor(np.array([0.004, 0.0, 0.0]), np.eye(3) * 1e-6, verdict="doubtful",
              verdict_reason="only 12 samples", label="right COR (t.csv)")
    adj = recommend(device, {"right": cor})
    assert any("right COR (t.csv): fit verdict 'doubtful' (only 12 samples)" in w
               for w in adj.warnings)
    assert adj.to_json()["cor_quality"]["right"][0]["verdict"] == "doubtful"
    with pytest.raises(AdjustmentError, match="fit verdict 'unusable' \\(SD 30 mm\\)"):
        recommend(device, {"right": Cor(np.zeros(3), np.eye(3) * 1e-6, verdict="unusable",
                                        verdict_reason="SD 30 mm")})


def test_cor_flag_has_no_verdict_and_no_range(capsys):
    out = _json(capsys, ["adjust", "--cor-mm=12,-5,20", "--side", "right"])
    (q,) = out["cor_quality"]["right"]
    assert q["verdict"] is None and q["sd_mm"] == [None, None, None]
    assert out["prediction"]["expected_mm"] is None
    assert out["prediction"]["nominal_mm"] == pytest.approx(out["residual_mm"])


def test_prediction_is_the_chi_distribution_for_an_isotropic_cor(device):
    # COR exactly on the centred KCF: no move; the true misalignment is sigma * chi_3.
    sigma = 0.004
    adj = recommend(device, {"right": Cor(np.zeros(3), np.eye(3) * sigma**2)})
    assert adj.recommended == "on_body" and adj.plan.residual["right"] == 0.0
    p = adj.plan.prediction["right"]
    assert p.expected == pytest.approx(sigma * 2 * math.sqrt(2 / math.pi), rel=0.02)
    assert p.low == pytest.approx(sigma * math.sqrt(stats.chi2.ppf(0.025, 3)), rel=0.05)
    assert p.high == pytest.approx(sigma * math.sqrt(stats.chi2.ppf(0.975, 3)), rel=0.03)


def test_view_draws_no_recommendation_from_an_unusable_fit(short_sweep, tmp_path, capsys):
    out = _json(capsys, ["view", str(short_sweep), "--side", "right", "--html",
                         str(tmp_path / "v.html")])
    assert out["recommended_setting_mm"] is None
    assert any(n.startswith("no recommendation: ") and "unusable" in n for n in out["notes"])
