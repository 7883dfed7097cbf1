"""The seed paper's pipeline (Kasa through the raw contact points), the benchmarks' baseline."""

from __future__ import annotations

import numpy as np

from exodesign.cor.algebraic import kasa
from exodesign.cor.paper_pipeline import paper_pipeline
from exodesign.simulate import simulate_trial
from exodesign.simulate.protocols import PAPER_MOCKUPS


def test_sphere_error_is_kasas_on_the_contact_points(device) -> None:
    truth = np.array([0.01, -0.02, 0.005])
    trial = simulate_trial(device, "right", truth, errors="noise", seed=4, n_samples=400)
    got = paper_pipeline(device, trial, truth, planar=False)
    P = device.contact_points("right", trial.phi, trial.theta, trial.d_l, trial.l_init)
    assert np.array_equal(got.centre, kasa(P).centre)
    assert got.error == np.linalg.norm(kasa(P).centre - truth)
    exact = simulate_trial(device, "right", truth, errors="none", seed=4, n_samples=400)
    assert paper_pipeline(device, exact, truth, planar=False).error < 1e-9


def test_a_planar_error_leaves_out_what_the_plane_cannot_see(device) -> None:
    truth = np.array([0.004, 0.003, -0.002])
    trial = simulate_trial(device, "right", truth, protocol=PAPER_MOCKUPS["paper-2d"],
                           errors="none", seed=1, n_samples=500)
    assert paper_pipeline(device, trial, truth, planar=True).error < 1e-8
    shifted = paper_pipeline(device, trial, truth + np.array([0.0, 0.0, 0.01]), planar=True)
    P = device.contact_points("right", trial.phi, trial.theta, trial.d_l)
    normal = np.linalg.svd(P - P.mean(axis=0), full_matrices=False)[2][-1]  # the motion's plane
    offset = np.array([0.0, 0.0, 0.01])
    in_plane = offset - (offset @ normal) * normal
    assert abs(shifted.error - np.linalg.norm(in_plane)) < 1e-6
