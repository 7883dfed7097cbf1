"""The bilateral objective: rms by default, the doffing gain in it, a worse shoulder said aloud."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.optimize import minimize

from exodesign import Device
from exodesign.adjust import recommend
from exodesign.cli import main

# The case: with the mean objective the full plan raises the shared height +20 mm and
# sacrifices the right shoulder (40.3 -> 46.1 mm) for the left (34.8 -> 8.0 mm).
RIGHT = np.array([0.030, -0.025, 0.010])
LEFT = np.array([-0.020, 0.028, 0.005])


def test_mean_objective_full_plan_that_harms_a_shoulder_is_declined(device: Device) -> None:
    # issue 21: a plan that leaves a shoulder worse than not moving is never recommended.
    adj = recommend(device, {"right": RIGHT, "left": LEFT}, objective="mean", min_doff_gain=0.0)
    assert adj.full.setting["height"] == pytest.approx(0.020)
    assert adj.residual_before["right"] == pytest.approx(0.0403113, abs=1e-6)
    assert adj.full.residual["right"] == pytest.approx(0.0460977, abs=1e-6)
    assert adj.recommended == "on_body"
    for s in ("right", "left"):
        assert adj.residual[s] <= adj.residual_before[s]
    text = ("the full plan is expected to leave the right shoulder worse than not moving: "
            "40.3 mm now, 46.1 mm after (at the estimated COR)")
    assert any(text in w for w in adj.warnings)
    assert adj.declined == (text,)
    assert any(text in line and "on-body plan is recommended instead" in line
               for line in adj.instructions)
    assert not any(line.startswith("(taking the device off") for line in adj.instructions)
    assert not any("left shoulder worse" in w for w in adj.warnings)
    # the JSON full plan carries the note even when it is not the recommended one
    low = recommend(device, {"right": RIGHT, "left": LEFT}, objective="mean")
    assert low.recommended == "on_body"
    assert any(text in line for line in low.to_json()["full"]["instructions"])
    assert not any("worse" in w for w in low.warnings)


def test_rms_default_does_not_sacrifice_a_shoulder(device: Device) -> None:
    adj = recommend(device, {"right": RIGHT, "left": LEFT}, min_doff_gain=0.0)
    assert adj.objective.aggregate == "rms"
    for s in ("right", "left"):
        assert adj.residual[s] <= adj.residual_before[s]
    assert not any("worse" in w for w in adj.warnings)
    r = adj.full.residual
    assert adj.full.objective == pytest.approx(np.sqrt((r["right"] ** 2 + r["left"] ** 2) / 2))
    # the doffing gain is measured in the declared objective
    assert adj.doffing_gain == pytest.approx(adj.on_body.objective - adj.full.objective)


@pytest.mark.parametrize("seed", [3, 8])
def test_rms_continuous_equals_independent_box_minimum(device: Device, seed: int) -> None:
    """The convex program's rms optimum against SciPy on the affine model (L-BFGS-B, box)."""
    rng = np.random.default_rng(seed)
    cors = {s: rng.normal(size=3) * 0.02 for s in ("right", "left")}
    adj = recommend(device, cors, stepped=False)
    q0 = device.setting_vector()
    J = device.kcf_jacobian()

    def f(q: np.ndarray) -> float:
        d2 = [float(np.sum((J[s] @ (q - q0) - cors[s]) ** 2)) for s in cors]
        return 0.5 * (d2[0] + d2[1])               # rms² (same minimiser)

    best = min((minimize(f, x0, method="L-BFGS-B", bounds=list(zip(device.lower, device.upper,
                                                                     strict=True)),
                         options={"ftol": 1e-15, "gtol": 1e-12}).fun
                for x0 in (q0, device.lower, device.upper)), default=np.inf)
    assert adj.full.objective == pytest.approx(np.sqrt(best), abs=1e-7)


def test_cli_objective_flag_and_json(capsys: pytest.CaptureFixture[str]) -> None:
    args = ["adjust", "--cor-right-mm=30,-25,10", "--cor-left-mm=-20,28,5", "--json",
            "--min-doff-gain-mm", "0"]
    assert main(args) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["objective"] == "rms"
    assert out["warnings"] == []
    assert main([*args, "--objective", "mean"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["objective"] == "mean"
    assert any("right shoulder worse than not moving: 40.3 mm now, 46.1 mm after" in w
               for w in out["warnings"])
    assert out["recommended"] == "on_body" and out["declined"]
