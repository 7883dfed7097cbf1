"""recommend(): plans, active bounds, instructions, inputs that must be refused or held."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from exodesign import Device
from exodesign.adjust import Cor, as_cors, recommend
from exodesign.adjust.instructions import move_line, negative_direction
from exodesign.exceptions import AdjustmentError

COR = np.array([0.010, -0.025, 0.043])  # 43 mm lateral: beyond the +20 mm width range


def test_active_bound_reports_the_travel_it_would_need(device: Device) -> None:
    adj = recommend(device, {"right": COR})
    assert adj.plan.at_limit == ("width_right",)
    (lim,) = adj.plan.limits
    assert lim.text(device.axis("width_right")) == "width_right: needs 23 mm beyond +20 mm"
    assert lim.end == "upper" and lim.needs == pytest.approx(0.023, abs=1e-12)
    assert adj.to_json()["limits"] == ["width_right: needs 23 mm beyond +20 mm"]


def test_lower_bound_and_continuous_needs(device: Device) -> None:
    adj = recommend(device, {"left": np.array([-0.0312, 0.0, 0.0])}, stepped=False)
    (lim,) = adj.plan.limits
    assert (lim.axis, lim.end) == ("depth_left", "lower")
    assert lim.needs == pytest.approx(0.0112, abs=1e-8)
    assert lim.text(device.axis("depth_left")) == "depth_left: needs 11.2 mm beyond -20 mm"


def test_no_limit_when_the_bound_is_not_what_stops_it(device: Device) -> None:
    # The stepped optimum sits on the +20 mm notch but the continuous optimum (+19 mm) is inside.
    adj = recommend(device, {"right": np.array([0.0, 0.0, 0.019])})
    assert adj.full.setting["width_right"] == pytest.approx(0.020)
    assert adj.full.at_limit == ()


def test_on_body_plan_first_and_the_doffing_gain(device: Device) -> None:
    adj = recommend(device, {"right": COR})
    assert adj.on_body.setting["height"] == 0.0
    assert "height" not in adj.on_body.movable
    assert adj.full.setting["height"] == pytest.approx(-0.020)
    assert adj.doffing_gain == pytest.approx(adj.on_body.objective - adj.full.objective)
    assert adj.doffing_gain > 0.001 and adj.recommended == "full"
    lines = adj.instructions
    assert lines[0].startswith("take the device off to adjust back height (gains 10.4 mm")
    assert lines[1] == "back height: move from notch 3 (0 mm) to notch 1 (-20 mm), down"
    assert lines[2] == "put the device back on, then:"
    assert lines[3] == "right width: move from notch 4 (0 mm) to notch 8 (+20 mm), outward"
    # a higher threshold keeps the on-body plan
    kept = recommend(device, {"right": COR}, min_doff_gain=0.02)
    assert kept.recommended == "on_body" and kept.setting["height"] == 0.0
    assert kept.instructions[-1].startswith("(taking the device off to adjust back height "
                                            "would gain only 10.43 mm")


def test_instruction_text_follows_the_scales(device: Device) -> None:
    a = device.axis("width_right")
    assert move_line(a, 0.0, 0.015, True) == ("right width: move from notch 4 (0 mm) to notch 7 "
                                              "(+15 mm), outward")
    assert move_line(a, 0.015, -0.005, True).endswith("to notch 3 (-5 mm), inward")
    assert move_line(a, 0.0, 0.01234, False) == "right width: move from 0 mm to +12.3 mm, outward"
    assert negative_direction("up") == "down" and negative_direction("sideways") == (
        "opposite to sideways")


def test_current_setting_and_change(device: Device) -> None:
    current = {"width_right": 0.015, "depth_right": -0.010}
    adj = recommend(device, {"right": np.array([0.0, 0.0, -0.010])}, current)
    assert adj.plan.setting["width_right"] == pytest.approx(0.005)
    assert adj.plan.change["width_right"] == pytest.approx(-0.010)
    assert adj.plan.change["depth_right"] == pytest.approx(0.0)
    assert adj.residual_before["right"] == pytest.approx(0.010)
    assert adj.residual["right"] == pytest.approx(0.0, abs=1e-12)
    d = adj.to_json()
    assert d["notch_before"]["width_right"] == 7 and d["notch"]["width_right"] == 5


def test_locked_axes_do_not_move(device: Device) -> None:
    adj = recommend(device, {"right": COR}, lock=["depth_right"], stepped=False)
    assert adj.full.change["depth_right"] == 0.0
    assert "depth_right" not in adj.full.movable


@pytest.mark.parametrize(("cors", "setting", "options", "match"), [
    ({"right": [0.0, np.nan, 0.0]}, None, {}, "component.s. y are not finite"),
    ({"right": [0.0, 0.0]}, None, {}, "3 components"),
    ({"middle": [0.0, 0.0, 0.0]}, None, {}, "unknown side 'middle'"),
    ({}, None, {}, "no COR given"),
    ({"right": []}, None, {}, "empty list"),
    ({"right": [0.0, 0.0, 0.0]}, {"widht_right": 0.0}, {}, "unknown adjustment axis 'widht_right'"),
    ({"right": [0.0, 0.0, 0.0]}, {"height": 0.05}, {}, "outside its range"),
    ({"right": [0.0, 0.0, 0.0]}, {"height": float("inf")}, {}, "not a finite number"),
    ({"right": [0.0, 0.0, 0.0]}, {"height": 0.004}, {}, "between notches"),
    ({"right": [0.0, 0.0, 0.0]}, None, {"objective": "median"}, "mean or worst"),
    ({"right": [0.0, 0.0, 0.0]}, None, {"uncertainty": "fuzzy"}, "nominal, expected"),
    ({"right": [0.0, 0.0, 0.0]}, None, {"lock": ["knee"]}, "lock: unknown adjustment axis"),
    ({"right": [0.0, 0.0, 0.0]}, None, {"min_doff_gain": -1.0}, "min_doff_gain"),
    ({"right": [0.0, 0.0, 0.0]}, None, {"unobservable": "guess"}, "'error' or 'hold'"),
])
def test_bad_inputs_are_refused(device: Device, cors: dict, setting: dict | None,
                                options: dict, match: str) -> None:
    with pytest.raises(AdjustmentError, match=match):
        recommend(device, cors, setting, **options)


def test_unobservable_component_is_refused_or_held(device: Device) -> None:
    cor = Cor(np.array([0.010, 0.030, np.nan]), observable=np.eye(3)[:, :2])
    with pytest.raises(AdjustmentError, match="not observable along z"):
        recommend(device, {"right": [cor]})
    adj = recommend(device, {"right": [cor]}, unobservable="hold", stepped=False)
    assert adj.full.change["width_right"] == 0.0  # z is unknown: width does not move
    assert adj.full.setting["height"] == pytest.approx(0.030)
    assert adj.full.setting["depth_right"] == pytest.approx(0.010)
    assert adj.full.residual["right"] == pytest.approx(0.0, abs=1e-9)
    assert any("not observable along z" in w for w in adj.warnings)
    stepped = recommend(device, {"right": [cor]}, unobservable="hold")
    assert stepped.full.change["width_right"] == 0.0 and stepped.full.objective < 1e-12


def test_cor_from_a_fit_result() -> None:
    fit = SimpleNamespace(
        centre=np.array([0.01, np.nan, 0.02]),
        covariance=np.array([[1e-6, np.nan, 0.0], [np.nan, np.nan, np.nan], [0.0, np.nan, 4e-6]]),
        observable=np.array([True, False, True]),
        observable_basis=np.eye(3)[:, [0, 2]])
    cor = Cor.from_fit(fit)
    assert not cor.fully_observable and cor.describe_unobservable() == "y"
    np.testing.assert_allclose(cor.position, [0.01, 0.0, 0.02])
    np.testing.assert_allclose(np.diag(cor.covariance), [1e-6, 0.0, 4e-6])
    # an oblique observable direction that needs an undetermined component: only the axes
    oblique = SimpleNamespace(centre=np.array([0.01, np.nan, np.nan]), covariance=None,
                              observable=np.array([True, False, False]),
                              observable_basis=np.array([[1.0, 0.0], [0.0, 0.6], [0.0, 0.8]]))
    cor = Cor.from_fit(oblique)
    assert cor.observable.shape == (3, 1)
    no_cov = SimpleNamespace(centre=np.array([0.01, 0.0, 0.02]), covariance=np.full((3, 3), np.nan),
                             observable=np.array([True, True, True]), observable_basis=np.eye(3))
    assert Cor.from_fit(no_cov).covariance is None
    assert as_cors({"left": [oblique, oblique]})["left"][1].label == "left COR #2"


def test_covariance_is_checked() -> None:
    with pytest.raises(AdjustmentError, match="positive semidefinite"):
        Cor(np.zeros(3), covariance=np.diag([1e-6, -1e-6, 1e-6]))
    with pytest.raises(AdjustmentError, match="symmetric"):
        Cor(np.zeros(3), covariance=np.array([[1e-6, 1e-7, 0], [0, 1e-6, 0], [0, 0, 1e-6]]))


def test_json_has_the_contract_keys_and_no_nan(device: Device) -> None:
    import json

    adj = recommend(device, {"right": COR, "left": np.array([0.0, 0.01, -0.004])})
    d = adj.to_json()
    for key in ("setting_mm", "change_mm", "residual_mm", "at_limit", "instructions"):
        assert key in d
    assert set(d["residual_mm"]) == {"right", "left"}
    json.dumps(d, allow_nan=False)
