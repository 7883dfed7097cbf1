"""The seed paper's pipeline, as a baseline: a Kasa fit through the raw contact points.

Ott et al. (2025) fit a Kasa sphere (3D mock-up) or a Kasa circle in the best plane of the
points (2D mock-up, a planar motion) to the contact points as the device computes them, with
no sensor model. Its error on the 2D mock-up is measured in the plane of motion (the motion
cannot see the out-of-plane component). The benchmarks (``bench_cor_accuracy.py``,
``calibrate_paper_presets.py``) and the mock-up studies (``studies/mockup_2d.py``,
``mockup_3d.py``) all measure it here, so that they measure the same thing.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from exodesign.cor.algebraic import circle_in_plane, kasa
from exodesign.typing import FloatArray

if TYPE_CHECKING:
    from exodesign.device import Device
    from exodesign.trial import Trial


class PaperEstimate(NamedTuple):
    """The pipeline's COR (3,) m in the trial's KCF and its error ``|estimate − truth|``, m.

    For a planar fit the estimate is the truth plus the in-plane error.
    """

    centre: FloatArray
    error: float


def paper_pipeline(device: Device, trial: Trial, truth: FloatArray, *,
                   planar: bool) -> PaperEstimate:
    """The paper's estimate of ``trial``'s COR and its error against ``truth`` (3,) m.

    Args:
        device: the device whose chain gives the contact points.
        trial: the trial (its side, readings and ``l_init``).
        truth: the true COR in the KCF, m.
        planar: a circle in the points' best plane (the 2D mock-up), else a sphere.
    """
    P = device.contact_points(trial.side, trial.phi, trial.theta, trial.d_l, trial.l_init)
    if planar:
        est, plane = circle_in_plane(P, "kasa")
        e = est.centre - truth
        e = e - (e @ plane.normal) * plane.normal
        return PaperEstimate(truth + e, float(np.linalg.norm(e)))
    c = kasa(P).centre
    return PaperEstimate(c, float(np.linalg.norm(c - truth)))
