"""Stepped optimum against exhaustive enumeration over the full notch product."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from exodesign import Device
from exodesign.adjust import recommend
from exodesign.adjust.discrete import lexargmin, notch_values
from exodesign.exceptions import AdjustmentError


def _all_settings(device: Device, names: list[str]) -> np.ndarray:
    """Every notch combination of the named axes (others centred), as setting vectors."""
    q0 = device.setting_vector()
    idx = [device.axis_names.index(n) for n in names]
    grids = [notch_values(device.axes[i].lower, device.axes[i].upper, device.axes[i].step)
             for i in idx]
    Q = np.tile(q0, (int(np.prod([g.size for g in grids])), 1))
    Q[:, idx] = np.array(list(itertools.product(*grids)))
    return Q


def _origins_fk(device: Device, Q: np.ndarray, side: str) -> np.ndarray:
    """KCF origins by Pinocchio forward kinematics, one setting at a time (independent path)."""
    return np.array([device.kcf_origin(device.setting_from_vector(q))[side] for q in Q])


def _agg(d: np.ndarray, agg: str, axis: int) -> np.ndarray:
    if agg == "rms":
        return np.sqrt(np.mean(d ** 2, axis=axis))
    return d.mean(axis=axis) if agg == "mean" else d.max(axis=axis)


def _values(origins: np.ndarray, cors: np.ndarray, agg: str) -> np.ndarray:
    return _agg(np.linalg.norm(origins[:, None, :] - cors[None, :, :], axis=2), agg, 1)


@pytest.mark.parametrize("agg", ["rms", "mean", "worst"])
def test_unilateral_stepped_equals_exhaustive_fk(device: Device, agg: str) -> None:
    rng = np.random.default_rng(21)
    Q = _all_settings(device, ["height", "width_right", "depth_right"])
    origins = _origins_fk(device, Q, "right")
    o0 = device.kcf_origin()["right"]
    q0 = device.setting_vector()
    steps = np.array([a.step for a in device.axes])
    for _ in range(6):
        cors = rng.normal(size=(int(rng.integers(1, 4)), 3)) * 0.025
        adj = recommend(device, {"right": cors}, objective=agg)
        v = _values(origins, o0 + cors, agg)
        assert adj.full.objective == pytest.approx(v.min(), abs=1e-12)
        clicks = np.abs(Q - q0) @ (1.0 / steps)
        best = Q[lexargmin([v, clicks], [1e-9, 1e-9])]
        assert np.allclose([adj.full.setting[n] for n in device.axis_names], best, atol=1e-12)


@pytest.mark.parametrize("agg", ["rms", "mean", "worst"])
def test_bilateral_stepped_equals_full_product(device: Device, agg: str) -> None:
    """The decomposition over the shared axis loses nothing: 7 x 81 x 81 combinations."""
    Q = _all_settings(device, list(device.axis_names))
    q0 = device.setting_vector()
    J = device.kcf_jacobian()
    o0 = device.kcf_origin()
    origins = {s: o0[s] + (Q - q0) @ J[s].T for s in ("right", "left")}
    # the affine origins used here are themselves checked against FK on a sample
    sample = Q[:: 997]
    for s in ("right", "left"):
        np.testing.assert_allclose(origins[s][:: 997], _origins_fk(device, sample, s), atol=1e-12)
    rng = np.random.default_rng(4)
    for _ in range(4):
        cors = {s: rng.normal(size=(2, 3)) * 0.03 for s in ("right", "left")}
        adj = recommend(device, cors, objective=agg)
        sides = np.stack([_values(origins[s], o0[s] + cors[s], agg) for s in ("right", "left")])
        total = _agg(sides, agg, 0)
        assert adj.full.objective == pytest.approx(total.min(), abs=1e-12)
        k = np.flatnonzero(total <= total.min() + 1e-12)
        got = np.array([adj.full.setting[n] for n in device.axis_names])
        assert np.any(np.all(np.abs(Q[k] - got) < 1e-12, axis=1))


def test_on_body_plan_is_exhaustive_without_height(device: Device) -> None:
    cors = {"right": np.array([0.01, -0.03, 0.02]), "left": np.array([-0.01, 0.02, -0.004])}
    adj = recommend(device, cors)
    Q = _all_settings(device, ["width_right", "depth_right", "width_left", "depth_left"])
    q0 = device.setting_vector()
    J, o0 = device.kcf_jacobian(), device.kcf_origin()
    d = np.stack([np.linalg.norm(o0[s] + (Q - q0) @ J[s].T - (o0[s] + cors[s]), axis=1)
                  for s in ("right", "left")])
    v = _agg(d, "rms", 0)                   # rms is the default objective
    assert adj.on_body.setting["height"] == device.axis("height").centre
    assert adj.on_body.objective == pytest.approx(v.min(), abs=1e-12)
    assert adj.doffing_gain == pytest.approx(adj.on_body.objective - adj.full.objective)
    assert adj.full.objective <= adj.on_body.objective


def test_tie_break_prefers_fewer_clicks(device: Device) -> None:
    # A COR exactly halfway between two width notches: both tie, the nearer (no move) wins.
    cors = {"right": np.array([0.0, 0.0, 0.0025])}
    adj = recommend(device, cors)
    assert adj.full.change["width_right"] == 0.0
    assert adj.instructions[0].startswith("leave every scale")


def test_notches_are_absolute_and_on_grid(device: Device) -> None:
    adj = recommend(device, {"left": np.array([0.013, 0.021, -0.008])}, {"width_left": 0.005})
    for a in device.axes:
        k = (adj.full.setting[a.name] - a.lower) / a.step
        assert abs(k - round(k)) < 1e-9
    assert adj.full.change["width_left"] == pytest.approx(adj.full.setting["width_left"] - 0.005)


def test_off_notch_current_setting_is_rejected(device: Device) -> None:
    with pytest.raises(AdjustmentError, match="between notches"):
        recommend(device, {"right": np.zeros(3)}, {"width_right": 0.003})
    adj = recommend(device, {"right": np.zeros(3)}, {"width_right": 0.003}, stepped=False)
    assert adj.full.residual["right"] == pytest.approx(0.0, abs=1e-9)


def test_mixed_stepped_and_continuous_axes(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """A continuous width slider among stepped axes: enumeration over the stepped ones, the
    convex solver for the continuous one, equal to brute force with the closed-form slider."""
    from exodesign._resources import urdf_dir

    spec = (urdf_dir() / "lucy_like.toml").read_text()
    spec = spec.replace('urdf = "lucy_like.urdf"', f'urdf = "{urdf_dir() / "lucy_like.urdf"}"')
    head, tail = spec.split('name = "width_right"', 1)
    tail = tail.replace("step_mm = 5.0", "step_mm = 0.0", 1)
    path = tmp_path / "mixed.toml"
    path.write_text(head + 'name = "width_right"' + tail)
    device = Device.load(path)
    assert device.axis("width_right").step == 0.0
    cor = np.array([0.012, -0.013, 0.0123])
    adj = recommend(device, {"right": cor})
    assert adj.full.method == "enumeration + convex"
    best = np.inf
    for h in np.arange(-0.03, 0.0301, 0.01):
        for d in np.arange(-0.02, 0.0201, 0.005):
            w = np.clip(cor[2], -0.02, 0.02)
            best = min(best, float(np.linalg.norm([d - cor[0], h - cor[1], w - cor[2]])))
    assert adj.full.objective == pytest.approx(best, abs=1e-9)
    assert adj.full.setting["width_right"] == pytest.approx(0.0123, abs=1e-7)
