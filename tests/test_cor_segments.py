"""Windowed COR fits (exodesign.cor.segments) when a window's fit leaves samples out."""

from __future__ import annotations

import dataclasses

import numpy as np

from exodesign import Device
from exodesign.cor.segments import fit_segments, shared_covariance
from exodesign.simulate import simulate_trial


def test_shared_covariance_uses_the_samples_a_window_kept():
    # A cuff slip makes one window's fit leave an outlying time block out: its points are
    # fewer than the window's samples. The shared calibration's derivatives must be taken at
    # the samples it kept (the demo at seed 1 failed with a shape mismatch here).
    dev = Device.default()
    trial = simulate_trial(dev, "right", np.array([0.01, -0.005, 0.02]), protocol="spiral",
                           errors="cuff-slip", seed=6, n_samples=1000)
    segs = fit_segments(trial, dev)
    i = next(k for k, f in enumerate(segs.fits) if f.quality.rejected_spans)
    fit, (a, b) = segs.fits[i], segs.windows[i]
    part = dataclasses.replace(trial, time=trial.time[a:b], phi=trial.phi[a:b],
                               theta=trial.theta[a:b], d_l=trial.d_l[a:b], truth={})
    assert fit.points.shape[0] < part.n_samples
    overall = dataclasses.replace(segs.overall, calibration={"phi_offset": 0.0},
                                  calibration_sd={"phi_offset": 0.01})
    opts = {"fixed_calibration": {"phi_offset": 0.0}}
    cov = shared_covariance(fit, part, dev, overall, opts)
    # the same as on the window with the left-out samples removed by hand
    (t0, t1), = fit.quality.rejected_spans
    keep = (part.time < t0) | (part.time > t1)
    kept = dataclasses.replace(part, time=part.time[keep], phi=part.phi[keep],
                               theta=part.theta[keep], d_l=part.d_l[keep])
    assert kept.n_samples == fit.points.shape[0]
    np.testing.assert_allclose(cov, shared_covariance(fit, kept, dev, overall, opts),
                               rtol=1e-12, atol=0)
    w = np.linalg.eigvalsh(cov)
    assert np.all(np.isfinite(w)) and w.min() > -1e-18 and w.max() > 0
