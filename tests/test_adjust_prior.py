"""The sizing prior (exodesign.adjust.prior) and the least gain worth a move (recommend)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from exodesign import Device
from exodesign.adjust import Cor, recommend
from exodesign.adjust.prior import CorPrior, with_prior
from exodesign.cli import main
from exodesign.exceptions import AdjustmentError


@pytest.fixture(scope="module")
def device():
    return Device.default()


def test_posterior_is_the_gaussian_product():
    rng = np.random.default_rng(1)
    a = rng.normal(size=(3, 3))
    cov = a @ a.T * 1e-5 + np.eye(3) * 1e-6
    c = Cor(np.array([0.012, -0.004, 0.02]), covariance=cov, label="right COR")
    prior = CorPrior([0.004, 0.006, 0.005], {"right": np.array([0.001, 0.0, -0.002])})
    post = with_prior(c, prior, "right")
    p = np.diag(np.array([0.004, 0.006, 0.005]) ** -2.0)
    want_cov = np.linalg.inv(np.linalg.inv(cov) + p)
    want = want_cov @ (np.linalg.solve(cov, c.position) + p @ np.array([0.001, 0.0, -0.002]))
    np.testing.assert_allclose(post.covariance, want_cov, rtol=1e-9)
    np.testing.assert_allclose(post.position, want, rtol=1e-9, atol=1e-15)
    # the posterior lies between the fit and the prior, and is tighter than either
    assert np.all(np.linalg.eigvalsh(cov - post.covariance) > 0)
    assert post.label == c.label and post.verdict == c.verdict


def test_a_direction_the_trial_missed_is_known_as_well_as_the_prior_says():
    basis = np.eye(3)[:, :2]                       # z not determined by the trial
    cov = np.diag([1e-6, 1e-6, np.nan])
    c = Cor(np.array([0.01, -0.01, np.nan]), covariance=cov, observable=basis, label="COR")
    post = with_prior(c, CorPrior(0.005), "right")
    assert post.fully_observable
    assert post.position[2] == pytest.approx(0.0, abs=1e-15)   # the prior's mean
    assert np.sqrt(post.covariance[2, 2]) == pytest.approx(0.005, rel=1e-9)
    assert post.position[0] == pytest.approx(0.01 / (1 + 1e-6 / 0.005**2), rel=1e-9)


@pytest.mark.parametrize(("sd", "words"), [(0.0, "positive"), (-1e-3, "positive"),
                                           (0.5, "at most 200 mm"), (np.nan, "positive")])
def test_bad_priors_are_refused(sd, words):
    with pytest.raises(AdjustmentError, match=words):
        CorPrior(sd)
    with pytest.raises(AdjustmentError, match="covariance"):
        with_prior(Cor(np.zeros(3), label="COR"), CorPrior(0.005), "right")


def test_recommend_plans_on_the_posterior_and_says_so(device):
    cov = np.diag([4e-6, 4e-6, 1.2e-4])            # SD 2, 2, 11 mm (a moving shoulder's z)
    cor = Cor(np.array([0.004, -0.003, 0.018]), covariance=cov, label="right COR",
              verdict="doubtful", verdict_reason="test")
    plain = recommend(device, {"right": cor}, min_gain=0.0)
    sized = recommend(device, {"right": cor}, prior=CorPrior(0.005), min_gain=0.0)
    js = sized.to_json()
    assert js["prior"]["sd_mm"] == [5.0, 5.0, 5.0]
    used = js["cor_quality"]["right"][0]["cor_mm"]
    assert 0 < used[2] < 18.0 * 0.25            # z pulled most of the way to the prior
    assert js["cor_quality"]["right"][0]["sd_mm"][2] < 5.0
    # the plain plan chases the fitted 18 mm in z; the posterior one moves less
    assert abs(sized.setting["width_right"]) < abs(plain.setting["width_right"])
    assert "prior" not in plain.to_json()


def test_a_side_is_not_moved_for_less_than_the_least_gain(device):
    cov = np.eye(3) * 6.4e-5                        # SD 8 mm per axis
    cor = Cor(np.array([0.0, 0.0, 0.003]), covariance=cov, label="right COR",
              verdict="doubtful", verdict_reason="test")
    eager = recommend(device, {"right": cor}, min_gain=0.0, min_confidence=0.0)
    assert eager.recommended != "none"              # a notch towards the fitted 3 mm
    gain = (eager.prediction_before["right"].decisive
            - eager.plan.prediction["right"].decisive)
    assert 0 < gain < 1e-3
    careful = recommend(device, {"right": cor}, min_confidence=0.0)
    assert careful.setting == careful.current
    assert "less than the 1 mm worth a move" in careful.instructions[0]
    assert any("less than the 1 mm worth a move" in d for d in careful.declined)
    # an exact COR (no covariance) has no such rule: the notch is taken
    exact = recommend(device, {"right": np.array([0.0, 0.0, 0.003])})
    assert exact.recommended != "none"
    with pytest.raises(AdjustmentError, match="min_gain"):
        recommend(device, {"right": cor}, min_gain=-1.0)


def test_a_side_is_not_moved_on_poor_odds(device):
    # A move straight onto a COR 10 mm away, SD 8 mm per axis: it helps when the error's
    # component along the move exceeds -5 mm, P = Phi(10 / (2 * 8)) = 0.734, and it gains
    # millimetres in expectation. Below the default 75 % the side stays; at 70 % it moves.
    from scipy.stats import norm

    cor = Cor(np.array([0.0, 0.0, 0.010]), covariance=np.eye(3) * 6.4e-5, label="right COR",
              verdict="doubtful", verdict_reason="test")
    bold = recommend(device, {"right": cor}, min_confidence=0.70)
    after = bold.plan.prediction["right"]
    assert after.nominal < 1e-9                     # the move reaches the COR exactly
    assert after.better == pytest.approx(norm.cdf(10 / 16), abs=0.02)
    assert bold.prediction_before["right"].decisive - after.decisive > 2e-3
    assert bold.to_json()["prediction"]["p_better"] == pytest.approx(after.better, abs=1e-4)
    careful = recommend(device, {"right": cor})
    assert careful.setting == careful.current
    assert "chance of ending better than not moving" in careful.instructions[0]
    assert "below the 75 % worth a move" in careful.instructions[0]
    with pytest.raises(AdjustmentError, match="min_confidence"):
        recommend(device, {"right": cor}, min_confidence=1.0)


def test_cli_min_confidence_flag(tmp_path, capsys):
    f = tmp_path / "t.csv"
    assert main(["simulate", "--cor-mm=4,-3,5", "--side", "right", "--protocol", "spiral",
                 "--errors", "field", "--seed", "3", "--out", str(f)]) == 0
    capsys.readouterr()
    for bad in ("1", "-0.1", "x"):
        assert main(["adjust", "--trial", str(f), "--min-confidence", bad]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "--min-confidence" in err
    assert main(["adjust", "--trial", str(f), "--min-confidence", "0", "--min-gain-mm", "0",
                 "--json"]) == 0
    eager = json.loads(capsys.readouterr().out)
    assert main(["adjust", "--trial", str(f), "--min-confidence", "0.99", "--json"]) == 0
    careful = json.loads(capsys.readouterr().out)
    assert careful["setting_mm"] == careful["setting_before_mm"]
    p = eager["prediction"]["p_better"]
    assert eager["setting_mm"] != eager["setting_before_mm"] and 0.5 < p < 0.99
    assert main(["adjust", "--trial", str(f), "--min-confidence", "0"]) == 0
    assert f"{100 * p:.0f} % chance better than not moving" in capsys.readouterr().out


def test_cli_prior_flag(tmp_path, capsys):
    f = tmp_path / "t.csv"
    assert main(["simulate", "--cor-mm=4,-3,5", "--side", "right", "--protocol", "spiral",
                 "--errors", "field", "--seed", "3", "--out", str(f)]) == 0
    capsys.readouterr()
    assert main(["adjust", "--trial", str(f), "--prior-sd-mm", "5", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["prior"]["sd_mm"] == [5.0, 5.0, 5.0]
    assert main(["adjust", "--trial", str(f), "--prior-sd-mm", "4,6,5"]) == 0
    assert "combined with the prior (centre expected at the KCF origin ± 4/6/5 mm)" in \
        capsys.readouterr().out
    for bad in ("0", "1,2", "x", "300"):
        assert main(["adjust", "--trial", str(f), "--prior-sd-mm", bad]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "--prior-sd-mm" in err
    assert main(["adjust", "--cor-mm=1,2,3", "--side", "right", "--prior-sd-mm", "5"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "needs the COR's covariance" in err


def test_a_side_moved_only_by_a_shared_axis_is_named_not_held(device):
    # The right shoulder needs the shared height; the left, uncertain, is moved by it with a
    # coin toss's chance. Shared axes serve both sides: the move stays and the left is named.
    right = Cor(np.array([0.0, 0.020, 0.0]), covariance=np.eye(3) * 1e-6, label="right COR")
    left = Cor(np.array([0.0, 0.005, 0.0]), covariance=np.eye(3) * 3.6e-5, label="left COR")
    adj = recommend(device, {"right": right, "left": left})
    assert adj.setting["height"] != adj.current["height"]
    chance = adj.plan.prediction["left"].better
    assert chance is not None and chance < 0.75
    assert any(w.startswith("left: moved only by the shared height") and
               f"{100 * chance:.0f} % chance" in w for w in adj.warnings)
    out = adj.to_json()
    assert out["min_gain_mm"] == 1.0 and out["min_confidence"] == 0.75


def test_robust_that_gives_way_says_so_in_json(device):
    from exodesign.adjust.recommend import ROBUST_MARGIN
    for seed in (3, 4):  # 3 keeps the percentile's plan, 4 gives way
        rng = np.random.default_rng(seed)
        a = rng.normal(size=(3, 3))
        cov = a @ a.T * 4e-6
        cor = Cor(rng.normal(size=3) * 0.02 + np.array([0.0, 0.0, 0.03]), covariance=cov)
        got = recommend(device, {"right": [cor, cor]}, uncertainty="robust")
        out = got.to_json()
        assert out["uncertainty_requested"] == "robust"
        assert out["uncertainty"] == ("robust" if seed == 3 else "expected")
        notes = [w for w in got.warnings if "the expected plan is recommended" in w]
        assert len(notes) == (seed == 4)
        assert all(f"less than the {ROBUST_MARGIN * 1e3:g} mm worth its cost of" in n
                   for n in notes)


def test_the_prior_advice_is_dropped_when_a_prior_is_given(tmp_path, capsys):
    f = tmp_path / "t.csv"
    assert main(["simulate", "--cor-mm=4,-3,5", "--side", "right", "--protocol", "spiral",
                 "--errors", "field", "--seed", "3", "--out", str(f)]) == 0
    capsys.readouterr()
    assert main(["adjust", "--trial", str(f)]) == 0
    plain = capsys.readouterr()
    assert "adjust with the sizing as a prior (adjust --prior-sd-mm)" in plain.out + plain.err
    assert main(["adjust", "--trial", str(f), "--prior-sd-mm", "5"]) == 0
    sized = capsys.readouterr()
    assert "adjust with the sizing as a prior" not in sized.out + sized.err
    assert "the shoulder's migration cannot be told from its centre" in sized.out
