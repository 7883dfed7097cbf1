"""The planned COR uncertainty of a protocol under an error model: what the fit would report.

The KCR bound (:mod:`exodesign.cor.bounds`) is the white-noise limit: it counts the sensors'
noise and nothing else, so under systematic errors, soft tissue or a moving shoulder it
promises far less than any fit can give (issue 20: 0.067 mm RMS for a ``field`` spiral whose
fits report 3–7 mm). :func:`planned_uncertainty` answers instead with the fit itself: it
simulates the planned trial ``n_trials`` times with the error model (seeds 1 … n) and fits
each as ``exodesign fit`` would, so the plan's uncertainty holds every term the reported
covariance holds (systematic terms, stated tolerances, the discrepancy, the migration's
unknown form). It is a Monte-Carlo estimate of the *reported* SD, not a bound.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np
import numpy.typing as npt

from exodesign.device import Device, Side
from exodesign.exceptions import FitError
from exodesign.typing import FloatArray

PLAN_TRIALS = 8
"""Simulated trials of a plan (their median SD is stable to about 10 %)."""


class PlannedUncertainty(NamedTuple):
    """What fits of a planned trial report (SI).

    Attributes:
        sd: median reported SD per KCF axis (3,), m (NaN where a fit left it undetermined).
        rms: median ``√trace C``, m.
        error_rms: RMS error of the fits against the simulated truth, m (the check).
        verdicts: how many fits were judged ``good``, ``doubtful`` and ``unusable``.
        n_trials: trials simulated.
    """

    sd: FloatArray
    rms: float
    error_rms: float
    verdicts: dict[str, int]
    n_trials: int

    def to_json(self) -> dict[str, Any]:
        """The ``planned`` object of ``bounds --json`` (mm)."""
        def mm(v: float) -> float | None:
            return None if not math.isfinite(v) else round(float(v) * 1e3, 6)
        return {"cor_sd_mm": [mm(v) for v in self.sd], "rms_mm": mm(self.rms),
                "error_rms_mm": mm(self.error_rms), "verdicts": dict(self.verdicts),
                "n_trials": self.n_trials}


def planned_uncertainty(device: Device, side: Side, cor_kcf: npt.ArrayLike, *,
                        protocol: Any = "spiral", errors: Any = "noise", n_samples: int = 1000,
                        n_trials: int = PLAN_TRIALS, **protocol_options: Any
                        ) -> PlannedUncertainty:
    """Simulate the plan ``n_trials`` times with ``errors`` and fit each (module docstring).

    Raises:
        FitError: no simulated trial of the plan could be fitted.
        SimulationError: the plan cannot be simulated (a slide out of range, a bad protocol).
    """
    from exodesign.cor.fit import fit_trial
    from exodesign.simulate import simulate_trial

    sds, rms, err2 = [], [], []
    verdicts = {"good": 0, "doubtful": 0, "unusable": 0}
    for seed in range(1, n_trials + 1):
        trial = simulate_trial(device, side, cor_kcf, protocol=protocol, errors=errors,
                               seed=seed, n_samples=n_samples, **protocol_options)
        try:
            fit = fit_trial(trial, device)
        except FitError:
            continue
        truth = np.asarray(trial.truth["cor_path_m"]).mean(axis=0)
        if fit.quality is not None:
            verdicts[fit.quality.verdict()[0]] += 1
        with np.errstate(invalid="ignore"):
            sds.append(np.sqrt(np.clip(np.diag(fit.covariance), 0.0, None)))
        rms.append(math.sqrt(float(np.nansum(np.diag(fit.covariance)))))
        err2.append(float(np.nansum((fit.centre - truth) ** 2)))
    if not sds:
        raise FitError(f"none of {n_trials} simulated trials of this plan could be fitted")
    return PlannedUncertainty(np.median(np.asarray(sds), axis=0), float(np.median(rms)),
                              math.sqrt(float(np.mean(err2))), verdicts, len(sds))

