"""A device with a rotary adjustment axis (right shoulder tilt) studied and redesigned.

The brute force evaluates every notch combination by Pinocchio forward kinematics, one setting
at a time (independent of adjust's per-rotary-notch linearisation), per notch of the shared
height, and takes each person's worse shoulder.
"""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import numpy as np
import pytest

from exodesign import Device
from exodesign.cli import main
from exodesign.exceptions import DeviceError
from exodesign.population import ansur_population
from exodesign.redesign import Accommodator, Ranges, cover_all
from exodesign.redesign.measurement import measured_accommodation
from exodesign.redesign.onbody import on_body_accommodation
from exodesign.redesign.study import run_study
from exodesign.redesign.whatif import what_if

TILT = Path(__file__).parent / "data" / "lucy_tilt.toml"
TOL = 0.010
POP = ansur_population(n=24, seed=4, scatter_mm=5.0)


@pytest.fixture(scope="module")
def tilt() -> Device:
    return Device.load(TILT)


def brute(device: Device, lower: np.ndarray, upper: np.ndarray, hold_off_body: bool = False
          ) -> np.ndarray:
    """Per-person worse-shoulder best misalignment over every notch, by FK (m)."""
    grids = []
    for a, lo, hi in zip(device.axes, lower, upper, strict=True):
        if hold_off_body and not a.on_body:
            grids.append(np.array([a.centre]))
        else:
            grids.append(lo + a.step * np.arange(round((hi - lo) / a.step) + 1))
    shared = [j for j, a in enumerate(device.axes) if a.scope == "shared"]
    q0 = device.setting_vector()
    subj = POP.subjects
    worst = np.zeros((subj.n, int(np.prod([grids[j].size for j in shared]))))
    for k, s in enumerate(("right", "left")):
        own = [j for j, a in enumerate(device.axes) if a.scope == s]
        d = np.empty((subj.n, worst.shape[1]))
        for i, hv in enumerate(itertools.product(*(grids[j] for j in shared))):
            origins = []
            for ov in itertools.product(*(grids[j] for j in own)):
                q = q0.copy()
                q[shared], q[own] = hv, ov
                origins.append(device.kcf_origin_at(q)[s])
            o = np.array(origins)
            d[:, i] = np.linalg.norm(o[None] - subj.cor[:, k][:, None], axis=2).min(axis=1)
        worst = np.maximum(worst, np.where(subj.present[:, k][:, None], d, 0.0))
    return worst.min(axis=1)


def test_rotary_accommodation_equals_fk_brute_force(tilt: Device) -> None:
    acc = Accommodator(tilt, POP, TOL)
    assert acc.has_rotary
    np.testing.assert_allclose(acc.evaluate().misalignment, brute(tilt, tilt.lower, tilt.upper),
                               atol=1e-12)
    # grown ranges: a notch more height below, tilt above, right width below, right depth above
    grown = Ranges.of(acc.kcf).extended(np.array([0.01, 0.0, 0.005, 0.0, 0.0, 0.0]),
                                        np.array([0.0, np.radians(2.5), 0.0, 0.005, 0.0, 0.0]))
    mis, _ = acc.best(grown.lower, grown.upper)
    np.testing.assert_allclose(mis, brute(tilt, grown.lower, grown.upper), atol=1e-12)
    body = on_body_accommodation(acc)
    np.testing.assert_allclose(body.misalignment,
                               brute(tilt, tilt.lower, tilt.upper, hold_off_body=True),
                               atol=1e-12)
    # exact origins for the measurement loop: no error, no change
    exact = measured_accommodation(acc, np.zeros((3, 3)), draws=1)
    np.testing.assert_allclose(exact.misalignment[0], acc.evaluate().misalignment, atol=1e-12)


def test_rotary_redesign_reaches_its_target_by_brute_force(tilt: Device) -> None:
    study = run_study(tilt, POP, TOL, target=0.9)
    d = study.design
    assert d.method == "greedy notches" and not d.optimal
    assert study.current.fraction < 0.9 <= d.fraction
    w = POP.subjects.weight
    mis = brute(tilt, d.ranges.lower, d.ranges.upper)
    assert float(w[mis <= TOL + 1e-12].sum() / w.sum()) == pytest.approx(d.fraction)
    assert d.ranges.contains(Ranges.of(study.accommodator.kcf))
    summary = study.to_json()
    lo, hi = summary["current_ranges_mm"]["tilt_right"]
    assert (lo, hi) == pytest.approx((-15.0, 15.0))                  # degrees, not mrad
    with pytest.raises(DeviceError, match="prismatic"):
        cover_all(study.accommodator, np.ones(POP.subjects.n, dtype=bool))


def test_rotary_what_if_and_cli(tilt: Device, capsys: pytest.CaptureFixture[str]) -> None:
    dev = what_if(tilt, step={"tilt_right": np.radians(5.0)})
    acc = Accommodator(dev, POP, TOL)
    np.testing.assert_allclose(acc.evaluate().misalignment, brute(dev, dev.lower, dev.upper),
                               atol=1e-12)
    assert main(["study", "--ansur", "--n", "24", "--seed", "4", "--scatter-mm", "5",
                 "--device", str(TILT), "--target", "0.85", "--json",
                 "--step-mm", "tilt_right=5"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["accommodated_fraction"] == pytest.approx(acc.fraction())
    assert out["accommodated_fraction_redesign"] >= 0.85
    assert out["redesign"]["method"] == "greedy notches"


def test_rotary_grid_equals_adjusts_group_search(tilt: Device) -> None:
    """The vectorised rotary grid and adjust's per-group notch search: the same optimum, also
    for grown and per-person bounds (each person's own ranges)."""
    acc = Accommodator(tilt, POP, TOL)
    solver = acc._rotary
    assert solver is not None
    rng = np.random.default_rng(8)
    step = np.array([a.step for a in tilt.axes])
    base_lo, base_hi = acc.kcf.lower, acc.kcf.upper
    lo = base_lo - rng.integers(0, 3, (acc.n, step.size)) * step
    hi = base_hi + rng.integers(0, 3, (acc.n, step.size)) * step
    cor = acc.subjects.cor
    fast, q = solver(cor, acc.present, lo, hi)
    slow, _ = solver._by_groups(cor, acc.present, lo, hi)
    np.testing.assert_allclose(fast, slow, atol=1e-12)
    o = solver.origins(q)                         # the setting found achieves the value
    d = np.where(acc.present, np.linalg.norm(o - cor, axis=2), -np.inf).max(axis=1)
    np.testing.assert_allclose(d, fast, atol=1e-12)
    assert np.all(q >= lo - 1e-12) and np.all(q <= hi + 1e-12)


def test_rotary_within_is_exact_up_to_it(tilt: Device) -> None:
    """Searching only notches within the tolerance: the same answer wherever it is within."""
    acc = Accommodator(tilt, POP, TOL)
    grown = Ranges.of(acc.kcf).extended(np.array([0.01, 0.0, 0.005, 0.0, 0.0, 0.0]),
                                        np.array([0.0, np.radians(2.5), 0.0, 0.005, 0.0, 0.0]))
    truth = brute(tilt, grown.lower, grown.upper)
    mis, q = acc.best(grown.lower, grown.upper, within=acc.within)
    good = truth <= acc.within
    assert 0 < good.sum() < acc.n
    np.testing.assert_allclose(mis[good], truth[good], atol=1e-12)
    assert np.all(mis[~good] > TOL + 1e-12)
    o = acc.origins(q[good])
    d = np.where(acc.present[good], np.linalg.norm(o - acc.subjects.cor[good], axis=2),
                 -np.inf).max(axis=1)
    np.testing.assert_allclose(d, truth[good], atol=1e-12)
