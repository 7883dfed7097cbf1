"""The adjustment's input CORs: every COR is in its KCF at one setting."""

from __future__ import annotations

import numpy as np
import pytest

from exodesign import Device
from exodesign.adjust import Cor, recommend
from exodesign.adjust.cors import as_cors, measured_setting
from exodesign.exceptions import AdjustmentError

AT = {"width_right": 0.01, "depth_left": -0.02}


def test_recorded_setting_is_the_current_one(device: Device) -> None:
    cor = Cor(np.array([0.012, -0.02, 0.03]), setting=AT)
    implicit = recommend(device, {"right": cor})
    explicit = recommend(device, {"right": np.array([0.012, -0.02, 0.03])}, AT)
    centred = recommend(device, {"right": np.array([0.012, -0.02, 0.03])})
    assert implicit.setting == explicit.setting
    assert implicit.setting != centred.setting  # the recorded setting mattered


def test_different_recorded_settings_are_refused(device: Device) -> None:
    right = Cor(np.zeros(3), setting=AT, label="right COR (a.csv)")
    left = Cor(np.zeros(3), setting={"width_right": 0.0}, label="left COR (b.csv)")
    with pytest.raises(AdjustmentError, match=r"left COR \(b.csv\) was measured at another "
                                              r"setting than right COR \(a.csv\)"):
        recommend(device, {"right": right, "left": left})


def test_a_given_setting_must_be_the_recorded_one(device: Device) -> None:
    cor = Cor(np.zeros(3), setting=AT)
    with pytest.raises(AdjustmentError, match="differs from the one"):
        recommend(device, {"right": cor}, {"width_right": 0.0})
    # The same setting spelt out in full (centred axes included) is the same setting.
    full = device.check_setting(AT)
    assert measured_setting(device, as_cors({"right": cor}), full) == full


def test_without_recorded_settings_nothing_changes(device: Device) -> None:
    cors = as_cors({"right": np.zeros(3)})
    assert measured_setting(device, cors, None) is None
    assert measured_setting(device, cors, AT) == AT


def test_a_recorded_setting_the_device_lacks(device: Device) -> None:
    cor = Cor(np.zeros(3), setting={"nope": 0.0}, label="right COR")
    with pytest.raises(AdjustmentError, match="right COR: recorded setting"):
        recommend(device, {"right": cor})
