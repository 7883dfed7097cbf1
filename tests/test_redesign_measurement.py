"""Measurement error in the loop, against an independent brute force over the notch product."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from exodesign import Device
from exodesign.exceptions import PopulationError
from exodesign.population import ansur_population
from exodesign.redesign import Accommodator
from exodesign.redesign.measurement import measured_accommodation
from exodesign.redesign.onbody import on_body_ranges

TOL = 0.010
DEVICE = Device.default()
POP = ansur_population(n=30, seed=5, scatter_mm=4.0)


def brute_true_misalignment(estimated: np.ndarray, true: np.ndarray, hold_height: bool
                            ) -> np.ndarray:
    """Worse-shoulder misalignment at ``true`` CORs of the best notches for ``estimated``.

    Per notch of the shared height: each side's own width x depth notches that fit its
    estimated COR best; then the height whose worse estimated shoulder is best.
    """
    q0 = DEVICE.setting_vector()
    J, o0 = DEVICE.kcf_jacobian(), DEVICE.kcf_origin()
    g = [np.array([a.centre]) if hold_height and a.name == "height"
         else a.lower + a.step * np.arange(a.n_notches) for a in DEVICE.axes]
    est_side, true_side = [], []
    for k, s in enumerate(("right", "left")):
        own = [j for j, a in enumerate(DEVICE.axes) if a.scope == s]
        W = np.array(list(itertools.product(*(g[j] for j in own))))
        Q = np.tile(q0, (g[0].size, W.shape[0], 1))
        Q[:, :, 0] = g[0][:, None]
        Q[:, :, own] = W[None]
        o = o0[s] + (Q - q0) @ J[s].T                                   # (n_h, n_own, 3)
        d_est = np.linalg.norm(o[None] - estimated[:, k, None, None], axis=3)
        d_true = np.linalg.norm(o[None] - true[:, k, None, None], axis=3)
        j = d_est.argmin(axis=2)                                         # (m, n_h)
        est_side.append(np.take_along_axis(d_est, j[..., None], axis=2)[..., 0])
        true_side.append(np.take_along_axis(d_true, j[..., None], axis=2)[..., 0])
    i = np.maximum(*est_side).argmin(axis=1)
    rows = np.arange(estimated.shape[0])
    return np.maximum(true_side[0][rows, i], true_side[1][rows, i])


@pytest.mark.parametrize("hold_height", [False, True])
def test_measured_accommodation_against_brute_force(hold_height: bool) -> None:
    acc = Accommodator(DEVICE, POP, TOL)
    cov = np.diag([3.0, 2.0, 4.0]) ** 2 * 1e-6                        # m²
    ranges = on_body_ranges(acc) if hold_height else None
    got = measured_accommodation(acc, cov, ranges=ranges, draws=5, seed=7)
    rng = np.random.default_rng(7)                                     # the same draws
    root = np.diag([3.0, 2.0, 4.0]) * 1e-3                            # Σ^½
    true = POP.subjects.cor
    inside = np.zeros(acc.n)
    for k in range(5):
        est = true + rng.standard_normal((acc.n, 2, 3)) @ root.T
        mis = brute_true_misalignment(est, true, hold_height)
        np.testing.assert_allclose(got.misalignment[k], mis, atol=1e-12)
        inside += mis <= TOL + 1e-12
    w = POP.subjects.weight
    assert got.fraction == pytest.approx(float(np.sum(w * inside / 5) / w.sum()), abs=1e-15)


def test_no_error_is_plain_accommodation_and_error_costs() -> None:
    acc = Accommodator(DEVICE, POP, TOL)
    exact = measured_accommodation(acc, np.zeros((3, 3)), draws=2)
    np.testing.assert_allclose(exact.misalignment[0], acc.evaluate().misalignment, atol=1e-15)
    assert exact.fraction == acc.fraction()
    noisy = measured_accommodation(acc, np.eye(3) * 25e-6, draws=8, seed=1)
    assert noisy.fraction < exact.fraction
    again = measured_accommodation(acc, np.eye(3) * 25e-6, draws=8, seed=1)
    assert np.array_equal(noisy.misalignment, again.misalignment)


def test_bad_covariance_is_refused() -> None:
    acc = Accommodator(DEVICE, POP, TOL)
    with pytest.raises(PopulationError, match="positive semidefinite"):
        measured_accommodation(acc, -np.eye(3) * 1e-6)
    with pytest.raises(PopulationError, match="symmetric"):
        measured_accommodation(acc, np.array([[1, 1, 0], [0, 1, 0], [0, 0, 1]]) * 1e-6)
    with pytest.raises(PopulationError, match=r"\(3, 3\)"):
        measured_accommodation(acc, np.eye(2))
