"""A slide lag the motion cannot show: kept by the fit, warned of by the plan it would change."""

from __future__ import annotations

import json

import numpy as np
import pytest

from exodesign.adjust import Cor, recommend
from exodesign.adjust.cors import beyond_sd
from exodesign.adjust.fit_json import parse_fit_json
from exodesign.cor import fit_trial
from exodesign.exceptions import AdjustmentError
from exodesign.simulate import simulate_trial

LAG = np.array([2.0e-3, 0.0, 0.0])   # the COR's shift for 10 ms of lag, m (along depth)


def _warned(adj) -> bool:
    return any(w.startswith("a slide lag the trials' motion cannot show") for w in adj.warnings)


def _misalignment(device, p_kcf, setting, side="right") -> float:
    """The nominal misalignment (m) of a COR given in the centred KCF, at ``setting``."""
    pose = device.kcf_pose(device.centred_setting())[side]
    c = np.asarray(pose.translation) + np.asarray(pose.rotation) @ p_kcf
    return float(np.linalg.norm(c - device.kcf_origin(setting)[side]))


def test_the_plan_warns_when_the_lag_would_cost_it_a_moves_worth(device):
    # CORs along the depth direction, each with an unseen-lag shift of 2 mm that way: the plan
    # made for the measured COR, judged at the COR moved by the shift against the plan made
    # for that COR (the regret, computed here by hand: the plan of the same kind, on-body or
    # full), costs at least the 1 mm worth a move exactly when the warning is given; with
    # min_gain 0, whenever it costs anything. Both outcomes happen along the line.
    cov = np.eye(3) * 1e-8
    seen = set()
    for x_mm in np.arange(0.0, 10.0, 0.5):
        p = np.array([x_mm, -4.0, 6.0]) * 1e-3
        adj = recommend(device, {"right": Cor(p, covariance=cov, unseen_lag=LAG)})
        plain = recommend(device, {"right": Cor(p, covariance=cov)})
        assert adj.setting == plain.setting and not _warned(plain)
        cost = 0.0
        kind = adj.recommended   # like for like: on-body against on-body, full against full
        assert kind in ("on_body", "full")
        for s in (1.0, -1.0):
            alt = recommend(device, {"right": Cor(p + s * LAG, covariance=cov)})
            cost = max(cost, _misalignment(device, p + s * LAG, getattr(adj, kind).setting)
                       - _misalignment(device, p + s * LAG, getattr(alt, kind).setting))
        assert _warned(adj) == (cost >= 1e-3 - 1e-9), x_mm
        any_gain = recommend(device, {"right": Cor(p, covariance=cov, unseen_lag=LAG)},
                             min_gain=0.0)
        assert _warned(any_gain) == (cost > 1e-9), x_mm
        seen.add(_warned(adj))
        if _warned(adj):
            note = next(w for w in adj.warnings if "slide lag" in w)
            assert f"{cost * 1e3:.1f} mm" in note and "2.00 mm" in note
            assert "depth_right" in note and "spiral-return" in note
    assert seen == {True, False}


def test_with_both_shoulders_the_cost_is_each_shoulders_own(device):
    # Planned for both shoulders (the shared height serves both), the lag's cost is judged
    # per shoulder, not in the plan's average over them: the warning is there exactly when
    # one shoulder, by hand, would lose at least the 1 mm worth a move; it names that side.
    cov = np.eye(3) * 1e-8
    left = np.array([3.0, 5.0, -4.0]) * 1e-3
    seen = set()
    for x_mm in np.arange(0.0, 10.0, 0.5):
        p = np.array([x_mm, -4.0, 6.0]) * 1e-3
        adj = recommend(device, {"right": Cor(p, covariance=cov, unseen_lag=LAG),
                                 "left": Cor(left, covariance=cov)})
        kind = adj.recommended
        cost = {"right": 0.0, "left": 0.0}
        for s in (1.0, -1.0):
            alt = recommend(device, {"right": Cor(p + s * LAG, covariance=cov),
                                     "left": Cor(left, covariance=cov)})
            for side, c in (("right", p + s * LAG), ("left", left)):
                cost[side] = max(cost[side], _misalignment(
                    device, c, getattr(adj, kind).setting, side) - _misalignment(
                    device, c, getattr(alt, kind).setting, side))
        worst = max(cost, key=cost.get)
        assert _warned(adj) == (cost[worst] >= 1e-3 - 1e-9), x_mm
        if _warned(adj):
            assert f"the {worst} shoulder {cost[worst] * 1e3:.1f} mm" in adj.warnings[-1]
        seen.add(_warned(adj))
    assert seen == {True, False}


def test_a_lag_within_the_cors_sd_is_not_carried():
    assert beyond_sd(LAG, np.eye(3) * (3e-3) ** 2) is None          # 2 mm < 3 mm SD
    assert beyond_sd(LAG, np.diag([3e-3, 0.1e-3, 0.1e-3]) ** 2) is None  # the SD along it
    assert np.array_equal(beyond_sd(LAG, np.diag([1e-3, 9e-3, 9e-3]) ** 2), LAG)
    assert np.array_equal(beyond_sd(LAG, None), LAG)                # an exact COR
    assert beyond_sd(np.zeros(3), None) is None                     # not assessed
    with pytest.raises(AdjustmentError, match="unseen_lag must be 3 finite numbers"):
        Cor(np.zeros(3), unseen_lag=np.array([np.nan, 0.0, 0.0]))


def test_a_clean_one_way_spiral_carries_no_warning_and_hands_its_lag_to_adjust(device):
    # White noise on the recommended one-way spiral: the fit warns of nothing; its quality
    # keeps the shift 10 ms of lag would make (norm = unseen_lag_shift); the COR adjust plans
    # with carries it (above the fit's SD along it), from the fit and from its JSON alike.
    trial = simulate_trial(device, "right", np.array([0.01, -0.005, 0.02]), protocol="spiral",
                           errors="noise", seed=11, n_samples=1500)
    fit = fit_trial(trial, device)
    assert fit.warnings == ()
    q = fit.quality
    g = np.array(q.unseen_lag_vector)
    assert np.linalg.norm(g) == pytest.approx(q.unseen_lag_shift, rel=1e-12)
    assert q.unseen_lag_shift > np.sqrt(g @ fit.covariance @ g) / q.unseen_lag_shift  # > SD
    cor = Cor.from_fit(fit)
    np.testing.assert_allclose(cor.unseen_lag, g)
    data = fit.to_json()
    np.testing.assert_allclose(np.array(data["quality"]["unseen_lag_shift_vector_mm"]) * 1e-3,
                               g, atol=1e-9)
    saved = parse_fit_json(json.dumps(data))
    np.testing.assert_allclose(saved.cor.unseen_lag, g, atol=1e-9)
    # Out and back the lag is measured: nothing to hand on.
    back = fit_trial(simulate_trial(device, "right", np.array([0.01, -0.005, 0.02]),
                                    protocol="spiral-return", errors="noise", seed=11,
                                    n_samples=1500), device)
    assert Cor.from_fit(back).unseen_lag is None


def test_a_fit_file_with_a_bad_lag_shift_is_refused_naming_the_field(device):
    trial = simulate_trial(device, "right", np.array([0.01, -0.005, 0.02]), protocol="spiral",
                           errors="noise", seed=11, n_samples=600)
    data = fit_trial(trial, device).to_json()
    for bad, words in ((["a", 0, 0], "expected a number"), ([1, 2], "a list of 3 numbers"),
                       ([1e9, 0, 0], "beyond")):
        data["quality"]["unseen_lag_shift_vector_mm"] = bad
        with pytest.raises(AdjustmentError, match=r"quality\.unseen_lag_shift_vector_mm") as exc:
            parse_fit_json(json.dumps(data), source="fit.json")
        assert words in str(exc.value) and "fit.json" in str(exc.value)


def test_adjust_fit_prints_the_lag_warning_from_a_saved_fit(device, tmp_path, capsys):
    # The CLI path: a saved one-way-spiral fit whose lag shift (edited to 2 mm along depth)
    # would cost its plan a move's worth warns on stderr, and the JSON carries the warning;
    # the same file with the fit's own few-tenths-of-a-mm shift says nothing of a lag.
    from exodesign.cli import main

    trial = simulate_trial(device, "right", np.array([0.01, -0.005, 0.02]), protocol="spiral",
                           errors="noise", seed=11, n_samples=600)
    data = fit_trial(trial, device).to_json()
    data.pop("setting_mm", None)
    data["cor_cov_mm2"] = (np.eye(3) * 1e-2).tolist()   # 0.1 mm SD: the shift is beyond it
    path = tmp_path / "fit.json"
    warned_at = []
    for x_mm in np.arange(0.0, 10.0, 0.5):
        data["cor_mm"] = [float(x_mm), -4.0, 6.0]
        data["quality"]["unseen_lag_shift_vector_mm"] = [2.0, 0.0, 0.0]
        path.write_text(json.dumps(data))
        assert main(["adjust", "--fit", str(path), "--side", "right", "--json"]) == 0
        out = json.loads(capsys.readouterr().out)
        if any("could cost the right shoulder" in w for w in out["warnings"]):
            warned_at.append(float(x_mm))
    assert 0 < len(warned_at) < 20
    data["cor_mm"] = [warned_at[0], -4.0, 6.0]
    path.write_text(json.dumps(data))
    assert main(["adjust", "--fit", str(path), "--side", "right"]) == 0
    assert "a slide lag the trials' motion cannot show could cost" in capsys.readouterr().err
    data["quality"]["unseen_lag_shift_vector_mm"] = [0.3, 0.0, 0.0]
    path.write_text(json.dumps(data))
    assert main(["adjust", "--fit", str(path), "--side", "right"]) == 0
    assert "slide lag" not in capsys.readouterr().err
