"""A rotary adjustment axis: sequential convex steps converge to the brute-force optimum."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import lsq_linear, minimize_scalar

from exodesign import Device
from exodesign.adjust import recommend
from exodesign.adjust.discrete import notch_values
from exodesign.adjust.sequential import TOL
from exodesign.device.kinematics import kinematics

TILT = Path(__file__).parent / "data" / "lucy_tilt.toml"
RIGHT_SLIDERS = [0, 2, 3]  # height, width_right, depth_right


@pytest.fixture(scope="module")
def tilt() -> Device:
    d = Device.load(TILT)
    assert not d.is_affine and d.axis("tilt_right").kind == "revolute"
    return d


def test_variant_loads_and_rotates_its_kcf(tilt: Device) -> None:
    s = tilt.centred_setting()
    np.testing.assert_allclose(tilt.kcf_origin(s)["right"], Device.default().kcf_origin()["right"],
                               atol=1e-12)
    s["tilt_right"] = np.radians(10.0)
    R = tilt.kcf_pose(s)["right"].rotation
    assert np.degrees(np.arccos((np.trace(R) - 1) / 2)) == pytest.approx(10.0)
    assert tilt.axis("tilt_right").step == pytest.approx(np.radians(2.5))


def test_kcf_jacobian_matches_finite_differences(tilt: Device) -> None:
    kin = kinematics(tilt)
    rng = np.random.default_rng(0)
    for _ in range(5):
        q = rng.uniform(tilt.lower, tilt.upper)
        lin = kin.linearise(q)
        for side in ("right", "left"):
            fd = np.empty((3, q.size))
            for i in range(q.size):
                dq = np.zeros(q.size)
                dq[i] = 1e-6
                fd[:, i] = (kin.origins(q + dq)[side] - kin.origins(q - dq)[side]) / 2e-6
            np.testing.assert_allclose(lin.jacobian[side], fd, atol=1e-9)
        # and it is the Device's own Jacobian
        np.testing.assert_allclose(lin.jacobian["right"],
                                   tilt.kcf_jacobian(tilt.setting_from_vector(q))["right"],
                                   atol=1e-12)


def _brute_force(tilt: Device, h: np.ndarray) -> tuple[float, np.ndarray]:
    """min over the tilt angle (grid, then bounded scalar search) of the exact slider optimum."""
    q0 = tilt.setting_vector()
    a = tilt.axis("tilt_right")
    lo, hi = tilt.lower[RIGHT_SLIDERS] - q0[RIGHT_SLIDERS], tilt.upper[RIGHT_SLIDERS] - q0[
        RIGHT_SLIDERS]

    def solve(th: float) -> tuple[float, np.ndarray]:
        s = tilt.centred_setting()
        s["tilt_right"] = th
        o = tilt.kcf_origin(s)["right"]
        J = tilt.kcf_jacobian(s)["right"][:, RIGHT_SLIDERS]
        x = lsq_linear(J, h - o, bounds=(lo, hi), method="bvls", tol=1e-15).x
        return float(np.linalg.norm(o + J @ x - h)), o + J @ x

    grid = np.linspace(a.lower, a.upper, 81)
    k = int(np.argmin([solve(t)[0] for t in grid]))
    res = minimize_scalar(lambda t: solve(t)[0], bounds=(grid[max(k - 1, 0)],
                                                         grid[min(k + 1, 80)]),
                          method="bounded", options={"xatol": 1e-13})
    return min((solve(res.x), solve(grid[k])), key=lambda r: r[0])


def test_sequential_converges_to_brute_force(tilt: Device) -> None:
    rng = np.random.default_rng(4)
    o0 = tilt.kcf_origin()["right"]
    for scale in (0.01, 0.03, 0.06):
        c = rng.normal(size=3) * scale
        adj = recommend(tilt, {"right": c}, stepped=False)
        assert adj.full.method == "sequential convex"
        best, origin = _brute_force(tilt, o0 + c)
        assert adj.full.objective == pytest.approx(best, abs=1e-9)  # 1e-6 mm
        got = kinematics(tilt).origins(np.array([adj.full.setting[n] for n in tilt.axis_names]))
        if best > 1e-6:  # the nearest reachable KCF origin is unique
            np.testing.assert_allclose(got["right"], origin, atol=1e-6)


def test_sequential_stops_on_a_small_step(tilt: Device) -> None:
    from exodesign.adjust.objective import Objective
    from exodesign.adjust.sequential import solve_sequential
    from exodesign.adjust.targets import SideTargets

    h = tilt.kcf_origin()["right"] + np.array([0.0, 0.04, 0.035])
    targets = {"right": SideTargets.from_torso("right", h[None])}
    q0 = tilt.setting_vector()
    res = solve_sequential(tilt, targets, Objective(), q0, tilt.lower, tilt.upper)
    assert res.converged and res.last_step < TOL and 1 < res.iterations < 60


def test_stepped_rotary_equals_exhaustive_fk(tilt: Device) -> None:
    names = ["height", "tilt_right", "width_right", "depth_right"]
    idx = [tilt.axis_names.index(n) for n in names]
    grids = [notch_values(tilt.axes[i].lower, tilt.axes[i].upper, tilt.axes[i].step)
             for i in idx]
    Q = np.tile(tilt.setting_vector(), (int(np.prod([g.size for g in grids])), 1))
    Q[:, idx] = np.array(list(itertools.product(*grids)))
    origins = np.array([tilt.kcf_origin(tilt.setting_from_vector(q))["right"] for q in Q])
    rng = np.random.default_rng(9)
    for _ in range(3):
        c = rng.normal(size=3) * 0.03
        h = tilt.kcf_origin()["right"] + c
        adj = recommend(tilt, {"right": c})
        assert adj.full.method == "enumeration"
        best = np.linalg.norm(origins - h, axis=1).min()
        assert adj.full.objective == pytest.approx(best, abs=1e-12)


def test_cor_in_a_tilted_kcf_is_rotated_into_the_torso(tilt: Device) -> None:
    """At a tilted current setting the COR (given in the tilted KCF) is turned by kcf_pose."""
    current = tilt.centred_setting()
    current["tilt_right"] = tilt.axis("tilt_right").lower + 2 * tilt.axis("tilt_right").step
    target = tilt.centred_setting()
    target["width_right"] = 0.010
    pose = tilt.kcf_pose(current)["right"]
    h = tilt.kcf_origin(target)["right"]
    c = pose.rotation.T @ (h - pose.translation)  # the misalignment as a fit would give it
    adj = recommend(tilt, {"right": c}, current, stepped=False)
    assert adj.residual_before["right"] == pytest.approx(np.linalg.norm(c))
    assert adj.full.residual["right"] == pytest.approx(0.0, abs=1e-9)
    # the same vector read in torso axes would be a different point: not reachable exactly
    wrong = recommend(tilt, {"right": pose.rotation @ c}, current, stepped=False)
    assert wrong.full.setting != pytest.approx(adj.full.setting)
