"""A `good` verdict states its condition when the motion cannot show a slide lag."""

from __future__ import annotations

import numpy as np
import pytest

from exodesign import Device
from exodesign.cor import fit_trial
from exodesign.simulate import simulate_trial


@pytest.mark.parametrize(("protocol", "qualified"), [("spiral", True), ("spiral-return", False)])
def test_good_fit_names_the_lag_it_cannot_see(protocol, qualified):
    dev = Device.default()
    trial = simulate_trial(dev, "right", np.array([0.01, -0.005, 0.02]), protocol=protocol,
                           errors="noise", seed=11, n_samples=1500)
    q = fit_trial(trial, dev).quality
    word, reason = q.verdict()
    assert word == "good"
    assert ("if the slide does not lag the arm" in reason) == qualified
    if qualified:
        assert f"10 ms would move the COR by {q.unseen_lag_shift * 1e3:.2f} mm" in reason
        assert q.unseen_lag_shift > 0
