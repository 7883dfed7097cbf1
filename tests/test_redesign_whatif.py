"""On-body accommodation, doffing and the scale what-ifs, against independent brute-force counts.

The brute force enumerates the whole notch product of the (modified) device, KCF origins by
Pinocchio forward kinematics through the device's own Jacobian at the centre (exact for
sliders; checked against FK on a sample), and takes each person's worse shoulder.
"""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest

from exodesign import Device
from exodesign.cli import main
from exodesign.exceptions import DeviceError
from exodesign.population import ansur_population
from exodesign.redesign import Accommodator
from exodesign.redesign.onbody import misalignment_stats, on_body_accommodation, weighted_quantile
from exodesign.redesign.whatif import what_if

TOL = 0.010
POP = ansur_population(n=40, seed=11, scatter_mm=6.0, female_share=0.5)


def grids(device: Device, hold_off_body: bool) -> list[np.ndarray]:
    """Every notch of every axis (SI); an off-body axis only at its centre when held."""
    return [np.array([a.centre]) if hold_off_body and not a.on_body
            else a.lower + a.step * np.arange(a.n_notches) for a in device.axes]


def brute(device: Device, hold_off_body: bool) -> tuple[np.ndarray, np.ndarray]:
    """Per-subject best worse-shoulder misalignment (m) and the weights, by enumeration.

    For each notch of the shared axis every notch combination of each side's own axes is
    tried (``max`` is increasing in each side, so the worse shoulder's best for that shared
    notch is the larger of the sides' bests); then the best shared notch.
    """
    g = grids(device, hold_off_body)
    q0 = device.setting_vector()
    J, o0 = device.kcf_jacobian(), device.kcf_origin()
    shared = [j for j, a in enumerate(device.axes) if a.scope == "shared"]
    subj = POP.subjects
    worst = np.zeros((subj.n, int(np.prod([g[j].size for j in shared]))))
    for k, s in enumerate(("right", "left")):
        own = [j for j, a in enumerate(device.axes) if a.scope == s]
        S = np.array(list(itertools.product(*(g[j] for j in shared))))
        W = np.array(list(itertools.product(*(g[j] for j in own))))
        Q = np.tile(q0, (S.shape[0], W.shape[0], 1))
        Q[:, :, shared] = S[:, None, :]
        Q[:, :, own] = W[None, :, :]
        o = o0[s] + (Q - q0) @ J[s].T                           # (n_shared, n_own, 3)
        for q in Q.reshape(-1, q0.size)[:: max(1, Q.shape[0] * Q.shape[1] // 5)]:
            fk = device.kcf_origin(device.setting_from_vector(q))[s]
            np.testing.assert_allclose(o0[s] + J[s] @ (q - q0), fk, atol=1e-12)
        d = np.linalg.norm(o[None] - subj.cor[:, k][:, None, None, :], axis=3).min(axis=2)
        worst = np.maximum(worst, np.where(subj.present[:, k][:, None], d, 0.0))
    return worst.min(axis=1), subj.weight


def frac(mis: np.ndarray, w: np.ndarray) -> float:
    return float(w[mis <= TOL + 1e-12].sum() / w.sum())


@pytest.fixture(scope="module")
def device() -> Device:
    return Device.default()


def test_on_body_and_doffing_against_brute_force(device: Device) -> None:
    acc = Accommodator(device, POP, TOL)
    full_b, w = brute(device, hold_off_body=False)
    body_b, _ = brute(device, hold_off_body=True)
    full, body = acc.evaluate(), on_body_accommodation(acc)
    np.testing.assert_allclose(full.misalignment, full_b, atol=1e-12)
    np.testing.assert_allclose(body.misalignment, body_b, atol=1e-12)
    assert full.fraction == pytest.approx(frac(full_b, w), abs=1e-15)
    assert body.fraction == pytest.approx(frac(body_b, w), abs=1e-15)
    assert body.fraction < full.fraction                   # the height needs doffing here
    stats = misalignment_stats(body)
    mm = body_b * 1e3
    assert stats["mean"] == pytest.approx(float(np.sum(w * mm) / w.sum()), abs=1e-9)
    order = np.argsort(mm)
    cdf = np.cumsum(w[order]) / w.sum()
    assert stats["p95"] == pytest.approx(mm[order][np.argmax(cdf >= 0.95 - 1e-12)], abs=1e-9)
    assert stats["p50"] == pytest.approx(mm[order][np.argmax(cdf >= 0.5 - 1e-12)], abs=1e-9)


@pytest.mark.parametrize("changes", [
    {"step": {"height": 0.005}},
    {"on_body": ["height"]},
    {"ranges": {"height": (-0.04, 0.05)}, "step": {"width_right": 0.0025}},
    {"ranges": {"width_left": (-0.03, 0.02)}},
])
def test_what_ifs_against_brute_force(device: Device, changes: dict) -> None:  # type: ignore[type-arg]
    dev = what_if(device, **changes)
    acc = Accommodator(dev, POP, TOL)
    for hold in (False, True):
        mis_b, w = brute(dev, hold_off_body=hold)
        got = on_body_accommodation(acc) if hold else acc.evaluate()
        np.testing.assert_allclose(got.misalignment, mis_b, atol=1e-12)
        assert got.fraction == pytest.approx(frac(mis_b, w), abs=1e-15)
    assert device.axis("height").step == 0.010 and not device.axis("height").on_body


def test_on_body_height_removes_doffing(device: Device) -> None:
    acc = Accommodator(what_if(device, on_body=["height"]), POP, TOL)
    assert on_body_accommodation(acc).fraction == acc.fraction()
    base = Accommodator(device, POP, TOL)
    assert acc.fraction() == base.fraction()               # the same ranges and notches


def test_what_if_rejects_bad_changes(device: Device) -> None:
    with pytest.raises(DeviceError, match="does not divide the range"):
        what_if(device, step={"height": 0.007})
    with pytest.raises(DeviceError, match="does not divide the range"):
        what_if(device, ranges={"height": (-0.035, 0.03)})
    with pytest.raises(DeviceError, match="unknown axis 'tilt'"):
        what_if(device, on_body=["tilt"])
    with pytest.raises(DeviceError, match="must be > 0"):
        what_if(device, step={"height": 0.0})


def test_weighted_quantile_is_the_inverse_cdf() -> None:
    v = np.array([3.0, 1.0, 2.0, 4.0])
    w = np.array([1.0, 1.0, 1.0, 1.0])
    assert weighted_quantile(v, w, 0.5) == 2.0
    assert weighted_quantile(v, w, 0.51) == 3.0
    assert weighted_quantile(v, np.array([0.0, 0.0, 0.0, 1.0]), 0.5) == 4.0


def test_study_cli_answers_and_what_ifs(capsys: pytest.CaptureFixture[str]) -> None:
    base = ["study", "--ansur", "--n", "40", "--seed", "11", "--scatter-mm", "6",
            "--female-share", "0.5", "--json", "--target", "0.9"]
    assert main(base) == 0
    out = json.loads(capsys.readouterr().out)
    full_b, w = brute(Device.default(), hold_off_body=False)
    body_b, _ = brute(Device.default(), hold_off_body=True)
    assert out["accommodated_fraction"] == pytest.approx(frac(full_b, w), abs=1e-12)
    assert out["accommodated_fraction_on_body"] == pytest.approx(frac(body_b, w), abs=1e-12)
    assert out["needs_doffing_fraction"] == pytest.approx(frac(full_b, w) - frac(body_b, w),
                                                          abs=1e-12)
    assert out["held_on_body_mm"] == {"height": 0.0}
    assert set(out["misalignment_after_mm"]["on_body"]) == {"mean", "p50", "p95"}
    assert main([*base, "--step-mm", "height=5", "--on-body", "height", "--range-mm",
                 "height=-40:40"]) == 0
    out = json.loads(capsys.readouterr().out)
    dev = what_if(Device.default(), step={"height": 0.005}, on_body=["height"],
                  ranges={"height": (-0.04, 0.04)})
    mis_b, w = brute(dev, hold_off_body=False)
    assert out["accommodated_fraction"] == pytest.approx(frac(mis_b, w), abs=1e-12)
    assert out["needs_doffing_fraction"] == 0.0
    assert out["current_ranges_mm"]["height"] == [-40.0, 40.0]
    assert out["what_if"]["on_body"] == ["height"]
    assert main([*base, "--step-mm", "height=7"]) == 2
    assert "does not divide the range" in capsys.readouterr().err
    assert main([*base, "--on-body", "nope"]) == 2


def test_what_if_device_exports_its_scales(device: Device, tmp_path) -> None:  # type: ignore[no-untyped-def]
    from exodesign.redesign import Ranges, export_device

    dev = what_if(device, step={"height": 0.005}, on_body=["height"],
                  ranges={"height": (-0.04, 0.04)})
    files = export_device(dev, Ranges.of(Accommodator(dev, POP, TOL).kcf), tmp_path)
    back = Device.load(files.spec)
    assert back.axis("height").step == pytest.approx(0.005)
    assert back.axis("height").on_body
    assert (back.axis("height").lower, back.axis("height").upper) == pytest.approx((-0.04, 0.04))
    acc_a, acc_b = Accommodator(dev, POP, TOL), Accommodator(back, POP, TOL)
    np.testing.assert_allclose(acc_a.evaluate().misalignment, acc_b.evaluate().misalignment,
                               atol=1e-12)


def test_on_body_held_at_a_given_setting(device: Device) -> None:
    """Off-body axes at the current setting (height +10 mm) instead of centred."""
    acc = Accommodator(device, POP, TOL)
    got = on_body_accommodation(acc, setting={"height": 0.010})
    raised = what_if(device, ranges={"height": (0.0, 0.020)})    # centre +10 mm, same notches
    mis_b, _ = brute(raised, hold_off_body=True)
    np.testing.assert_allclose(got.misalignment, mis_b, atol=1e-12)
    with pytest.raises(DeviceError, match="between notches"):
        on_body_accommodation(acc, setting={"height": 0.005})
    with pytest.raises(DeviceError, match="outside its range"):
        on_body_accommodation(acc, setting={"height": 0.05})
