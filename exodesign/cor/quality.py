"""Fit quality a person can read: residual structure, effective samples, and a verdict.

The verdict is one word with its reason, and it answers what a person should do with the fit:

- ``unusable`` (do not adjust on it): part of the COR is not determined, the solver did not
  converge, or the reported SD of some component exceeds :data:`UNUSABLE_SD` (20 mm, the
  default device's whole width/depth slider half-range: an adjustment cannot act on it);
- ``doubtful`` (check it first: a second trial, or a better motion): something happened in the
  trial that a second one checks (a time block that disagrees with the rest or was left out),
  the data cannot show their own noise (exact data, too few samples, zero residual degrees of
  freedom), or the part of the SD a repeat averages down exceeds :data:`DOUBTFUL_SD` and one
  repeat would narrow the largest SD by at least :data:`REPEAT_GAIN`;
- ``good`` otherwise: adjust on it, with its SDs.

What the covariance already holds does not make a fit doubtful: time-correlated or structured
residuals, residuals above the assumed sensor noise (the long-run covariance is built from the
residuals themselves), a model discrepancy (its shift is in the covariance,
:mod:`exodesign.cor.discrepancy`) and a human shoulder's migration (its consider covariance). On the
tuning seeds the fits they were found in were still covered in at least 91 % within the
literature's ranges (they were found in 10–100 % of the worn-device fits, whose ellipsoids
cover 97.0 %), so as doubts they were
mostly false alarms; a ``good`` reason names them (``benchmarks/bench_cor_coverage.py``, the
findings table of ``benchmarks/results/cor_coverage_tuning.md``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

UNUSABLE_SD = 0.020
"""SD (m) above which a COR component is of no use for adjusting the device."""
DOUBTFUL_SD = 0.005
"""SD (m), of the part a repeat averages down, above which the fit is doubtful (the default
device's notch pitch)."""
ACTIONABLE_SHIFT = DOUBTFUL_SD / 10
"""Least COR shift (m) worth a warning or a doubt: a tenth of the notch pitch, below which a
shift changes the nearest notch of a recommendation in fewer than one case in ten; smaller
effects stay in the covariance and in ``quality``, not in the verdict (issue 20)."""
UNSEEN_LAG_PROBE = 0.01
"""Slide lag, s, whose unseen effect on the COR a fit keeps (``unseen_lag_shift``): a lag a
DAQ or a stiff cuff could have (``exodesign.cor.sensor_ml._unseen_lag``,
:mod:`exodesign.adjust.unseen_lag`)."""
MIN_EFFECTIVE = 30.0
"""Fewer effective samples than this: residuals too correlated to trust the fit blindly."""
NOISE_FACTOR = 3.0
"""Residuals this many times the assumed sensor noise: errors the model does not describe."""
PRIOR_ADVICE = "adjust with the sizing as a prior (adjust --prior-sd-mm)"
"""The advice for a fit limited by the shoulder's migration (``adjust`` drops it when a prior
is already given)."""
REPEAT_GAIN = 0.001
"""Least narrowing, m, of the largest SD by one repeat that makes an SD above
:data:`DOUBTFUL_SD` a doubt: ``adjust``'s least gain (1 mm). On a human shoulder most of the SD
is the migration a repeat shares: a repeat that buys less is not worth asking for."""
DOUBTS = frozenset({"exact", "few-samples", "sd", "outlying-block", "rejected"})
"""Findings that make a fit doubtful: what a second trial or a better motion checks."""
HELD = frozenset({"time-correlated", "structured", "noise", "discrepancy"})
"""Findings the covariance holds (named in a ``good`` reason; the migration is named apart)."""
INFLATION_FACTOR = 3.0
"""Reported SDs this many times the white-noise ones: structured residuals (time-correlated
errors, soft tissue) the model does not describe; the SDs cover them, the estimate may not."""


def repeat_gain(max_sd: float, random_sd: float, n_trials: int = 1) -> float:
    """How much one more trial would narrow the largest SD ``max_sd``, m (an upper bound).

    ``max_sd`` and ``random_sd`` (the largest SD of the part trials average down) are those of
    ``n_trials`` trials combined; one more takes that part's variance from ``r²`` to
    ``r² n / (n + 1)``. The part is taken on the largest SD's axis, which can only overstate
    the gain. NaN if either SD is not finite.
    """
    if not (math.isfinite(max_sd) and math.isfinite(random_sd)):
        return math.nan
    r = min(random_sd, max_sd)
    return max_sd - math.sqrt(max_sd**2 - r**2 / (n_trials + 1))


def repeat_would_narrow(max_sd: float, random_sd: float, n_trials: int = 1) -> bool:
    """Whether an SD is a doubt: one more trial would narrow it enough to ask for.

    True when the part ``n_trials`` trials average down, ``random_sd`` (m), exceeds
    :data:`DOUBTFUL_SD` and one more trial would narrow the largest SD ``max_sd`` by at least
    :data:`REPEAT_GAIN` (:func:`repeat_gain`). The rule of a trial's verdict, of its SD
    warning and of a combination's verdict.
    """
    return math.isfinite(random_sd) and random_sd > DOUBTFUL_SD and \
        repeat_gain(max_sd, random_sd, n_trials) >= REPEAT_GAIN


@dataclass(frozen=True)
class FitQuality:
    """How far to trust a fit (SI).

    Attributes:
        lag1: lag-1 autocorrelation of the normalised residuals.
        correlation_time: their integrated autocorrelation time, samples.
        effective_samples: ``n / correlation_time``.
        n_blocks: time blocks of the jackknife.
        hotelling_scale: the small-sample factor on the block jackknife's centre covariance
            (simulated for the design, :func:`~exodesign.cor.covariance.simulated_scale`;
            the JSON key keeps Hotelling's name).
        block_scatter: RMS shift of the centre when one block is left out, m.
        sd_inflation: ``sqrt(trace C / trace C_fisher)``: reported over white-noise SD.
        discrepancy_shift: how far the COR moved with more error terms, m (0 if not tested).
        discrepancy_significant: whether that shift was significant and at least
            :data:`ACTIONABLE_SHIFT` (what the verdict counts).
        discrepancy_detected: whether it was statistically significant (the covariance then
            includes it; listed last among the attributes).
        noise_scale: RMS normalised residual (1 when the assumed noise is right; for point
            fits, against the assumed isotropic point noise; NaN for combined fits).
        max_sd: largest reported SD of a determined component, m (NaN if none).
        random_max_sd: the same for the part a repeated trial averages down (without the
            migration's and the stated tolerances' shares, which repeats share), m (NaN: not
            known, ``max_sd`` stands for it). It keeps what the residuals show, including the
            structure a shoulder's migration or a model discrepancy leaves, which a repeat of
            the same shoulder may share: an upper bound on what a repeat narrows.
        fully_observable: whether all three components are determined.
        converged: whether the solver converged.
        residual_dof: residual degrees of freedom (samples minus parameters).
        outlying_block: the time block whose COR disagrees with the rest of the trial's
            (:func:`~exodesign.cor.covariance.outlying_block`; 0-based), −1 if none.
        rejected_spans: ``(first, last)`` sample times, s, of each block the fit left out
            because it was outlying (:func:`~exodesign.cor.fit.fit_trial`).
        zero_sd: the sensor zero tolerance that entered the covariance, rad (0: none).
        lag_sd: the slide timing tolerance that entered the covariance, s (0: none).
        lag_form: what a slide lag was taken to be (``either``, ``first-order``, ``delay``;
            :data:`~exodesign.cor.options.LAG_FORMS`; ``None``: a fit with no lag model).
        lag_curvature: the second-order lag coefficient the slide readings were corrected
            by, s² (0: none; :func:`~exodesign.cor.sensor_ml.fit_ml`).
        tolerance_sd: ``sqrt(trace)`` of the covariance those tolerances added, m.
        migration_sd: ``sqrt(trace)`` of the covariance the shoulder migration's unknown form
            (or unknown rate) added, m (:func:`~exodesign.cor.migration.migration_considered`).
        migration_fitted: whether the fit estimated a migration rate.
        migration_scale: the factor the trial put on the migration's consider covariance
            (:func:`~exodesign.cor.prior_check.migration_prior_check`: 1 within the
            literature's spread, ``T / 3`` when the trial contradicts it).
        migration_unlike: whether the trial's migration is unlike the literature's at 95 %.
        unseen_lag_vector: how far 10 ms of slide lag the motion cannot show would move the
            COR (3,), m, in the fit's frame (zeros: not assessed;
            ``exodesign.cor.sensor_ml._unseen_lag``); :mod:`exodesign.adjust.unseen_lag`
            plans with it, and :attr:`unseen_lag_shift` is its length.
        pivot_quantiles: the 1st…99th percentiles of ``eᵀ C⁻¹ e`` a right block-jackknife
            covariance of this design gives under the residuals' own correlation
            (:attr:`~exodesign.cor.covariance.JackknifeCovariance.pivot_quantiles`; empty:
            not simulated): the per-fit reference of a calibration check.
    """

    lag1: float
    correlation_time: float
    effective_samples: float
    n_blocks: int
    hotelling_scale: float
    block_scatter: float
    sd_inflation: float
    discrepancy_shift: float
    discrepancy_significant: bool
    noise_scale: float
    max_sd: float
    fully_observable: bool
    converged: bool
    residual_dof: int = 1
    outlying_block: int = -1
    rejected_spans: tuple[tuple[float, float], ...] = ()
    zero_sd: float = 0.0
    lag_sd: float = 0.0
    lag_form: str | None = None
    lag_curvature: float = 0.0
    tolerance_sd: float = 0.0
    migration_sd: float = 0.0
    migration_fitted: bool = False
    migration_scale: float = 1.0
    migration_unlike: bool = False
    unseen_lag_vector: tuple[float, float, float] = (0.0, 0.0, 0.0)
    discrepancy_detected: bool = False
    random_max_sd: float = math.nan
    pivot_quantiles: tuple[float, ...] = ()

    def _migration_reason(self) -> str:
        what = ("the shoulder's migration is not linear in the elevation, and on this motion "
                "its form" if self.migration_fitted else "the shoulder's migration")
        unlike = (f" (it migrates unlike the literature's shoulders: the ± is "
                  f"{math.sqrt(self.migration_scale):.1f}x the literature's spread)"
                  if self.migration_unlike else "")
        return (f"{what} cannot be told from its centre{unlike}: "
                f"± {self.migration_sd * 1e3:.1f} mm")

    # The median migration SDs of studies/results/migration_motions.md (spirals 30/50/70°).
    _WIDER = "a wider spiral narrows it a little (median 12.5 / 11.2 / 9.2 mm at 30 / 50 / 70°)"
    _PRIOR = f"or {PRIOR_ADVICE}"

    @property
    def unseen_lag_shift(self) -> float:
        """How far 10 ms of unseen slide lag would move the COR, m (0: not assessed)."""
        return math.hypot(*self.unseen_lag_vector)

    @property
    def migration_limited(self) -> bool:
        """Whether the shoulder's migration adds more than :data:`DOUBTFUL_SD` to the SD."""
        return self.migration_sd > DOUBTFUL_SD

    @property
    def repeatable_sd(self) -> float:
        """Largest SD, m, of the part a repeated trial averages down (``max_sd`` if unknown)."""
        return self.max_sd if math.isnan(self.random_max_sd) else self.random_max_sd

    @property
    def repeat_gain(self) -> float:
        """How much one repeated trial would narrow the largest SD, m (:func:`repeat_gain`)."""
        return repeat_gain(self.max_sd, self.repeatable_sd)

    def findings(self) -> list[tuple[str, str]]:
        """``(key, text)`` of what the residuals and the covariance show, in the verdict's order.

        Keys in :data:`DOUBTS` make a fit doubtful; the others (:data:`HELD` and
        ``migration``) are held by the covariance and only named.
        """
        why = []
        if math.isfinite(self.noise_scale) and self.noise_scale < 1e-6:
            why.append(("exact", "residuals are zero (exact data): the SDs rest on no measured "
                                 "noise"))
        if self.effective_samples < MIN_EFFECTIVE and self.correlation_time < 1.5:
            why.append(("few-samples", f"only {self.effective_samples:.0f} samples"))
        elif self.effective_samples < MIN_EFFECTIVE:
            why.append(("time-correlated", f"residuals time-correlated (lag-1 {self.lag1:.2f}, "
                        f"{self.effective_samples:.0f} effective samples)"))
        if math.isfinite(self.sd_inflation) and self.sd_inflation > INFLATION_FACTOR and \
                self.effective_samples >= MIN_EFFECTIVE:
            why.append(("structured", f"structured residuals: SDs {self.sd_inflation:.1f}x the "
                                      f"white-noise ones"))
        if self.discrepancy_significant:
            why.append(("discrepancy", f"COR moves {self.discrepancy_shift * 1e3:.2f} mm with "
                                       f"more error terms"))
        if math.isfinite(self.noise_scale) and self.noise_scale > NOISE_FACTOR:
            why.append(("noise", f"residuals {self.noise_scale:.1f}x the assumed noise"))
        sd = self.repeatable_sd
        if repeat_would_narrow(self.max_sd, sd):
            shared = math.isfinite(self.max_sd) and self.max_sd > sd
            why.append(("sd", f"SD up to {sd * 1e3:.1f} mm"
                        + (" in the part a repeat averages down" if shared else "")))
        if self.outlying_block >= 0:
            why.append(("outlying-block", f"time block {self.outlying_block + 1} of "
                                          f"{self.n_blocks} disagrees with the rest"))
        if self.rejected_spans:
            spans = ", ".join(f"{a:.2f}–{b:.2f} s" for a, b in self.rejected_spans)
            why.append(("rejected", f"samples left out as outlying ({spans})"))
        if self.migration_limited:
            why.append(("migration", self._migration_reason()))
        return why

    def verdict(self) -> tuple[str, str]:
        """``(word, reason)``: ``good``, ``doubtful`` or ``unusable`` and why."""
        if not self.fully_observable:
            return "unusable", "part of the COR is not determined by this motion"
        if not self.converged:
            return "unusable", "the solver did not converge"
        if self.migration_sd > UNUSABLE_SD:
            linear = ("; if this shoulder is known to migrate linearly, fit it with "
                      "--migration fit" if self.migration_unlike else "")
            return "unusable", (f"{self._migration_reason()}: use a motion that covers more "
                                f"elevation in more planes; {self._WIDER}{linear}")
        if math.isfinite(self.max_sd) and self.max_sd > UNUSABLE_SD:
            return "unusable", (f"SD {self.max_sd * 1e3:.1f} mm exceeds "
                                f"{UNUSABLE_SD * 1e3:.0f} mm: too uncertain to adjust on")
        if self.residual_dof <= 0:
            return "doubtful", ("exactly determined (zero residual degrees of freedom): the "
                                "data cannot show their own noise; measure more points")
        found = self.findings()
        doubts = [text for key, text in found if key in DOUBTS]
        held = [text for key, text in found if key in HELD]
        if doubts:
            reason = "; ".join(doubts) + ": repeat the trial (a second trial's COR checks " \
                "this one) or use a motion that revisits poses"
            if self.migration_limited:
                reason += (f"; {self._migration_reason()}, which a repeat shares: "
                           f"{self._WIDER}; {self._PRIOR}")
            return "doubtful", reason
        if held:
            good = f"the SDs hold what the residuals show ({', '.join(held)})"
        else:
            good = "residuals consistent with the sensor noise"
        if self.migration_limited:
            good += (f"; {self._migration_reason()}, which a repeat shares and adjust weighs; "
                     f"{self._WIDER}; {self._PRIOR}")
        elif math.isfinite(self.max_sd) and self.max_sd <= DOUBTFUL_SD:
            good += ", COR well determined"
        elif math.isfinite(self.max_sd):
            good += (f"; SD up to {self.max_sd * 1e3:.1f} mm, which one repeat would narrow "
                     f"by {self.repeat_gain * 1e3:.1f} mm at most and adjust weighs")
        if math.isfinite(self.max_sd) and self.unseen_lag_shift > self.max_sd:
            # A claim with its condition: on a one-way motion a slide lag is a centre shift
            # (larger than the SD here), which the residuals cannot show.
            good += (f", if the slide does not lag the arm (this motion cannot show a lag: "
                     f"10 ms would move the COR by {self.unseen_lag_shift * 1e3:.2f} mm; a "
                     f"motion that turns back, such as spiral-return, measures it)")
        return "good", good

    def to_json(self) -> dict[str, Any]:
        """The JSON ``quality`` object (mm where a length)."""
        def num(v: float, nd: int = 6) -> float | None:
            return None if not math.isfinite(v) else round(float(v), nd) + 0.0
        word, reason = self.verdict()
        return {
            "verdict": word,
            "reason": reason,
            "residual_lag1": num(self.lag1),
            "correlation_time_samples": num(self.correlation_time, 3),
            "effective_samples": num(self.effective_samples, 1),
            "n_blocks": int(self.n_blocks),
            "hotelling_scale": num(self.hotelling_scale),
            "block_scatter_mm": num(self.block_scatter * 1e3),
            "sd_inflation": num(self.sd_inflation, 3),
            "discrepancy_shift_mm": num(self.discrepancy_shift * 1e3),
            "discrepancy_significant": bool(self.discrepancy_significant),
            "discrepancy_detected": bool(self.discrepancy_detected),
            "noise_scale": num(self.noise_scale),
            "max_sd_mm": num(self.max_sd * 1e3),
            "random_max_sd_mm": num(self.repeatable_sd * 1e3),
            "residual_dof": int(self.residual_dof),
            "outlying_block": None if self.outlying_block < 0 else int(self.outlying_block),
            "rejected_spans_s": [[round(float(a), 6), round(float(b), 6)]
                                 for a, b in self.rejected_spans],
            "zero_sd_deg": num(math.degrees(self.zero_sd)),
            "lag_sd_ms": num(self.lag_sd * 1e3),
            "lag_form": self.lag_form,
            "lag_curvature_ms2": num(self.lag_curvature * 1e6),
            "tolerance_sd_mm": num(self.tolerance_sd * 1e3),
            "migration_sd_mm": num(self.migration_sd * 1e3),
            "migration_scale": num(self.migration_scale, 3),
            "migration_unlike": bool(self.migration_unlike),
            "unseen_lag_shift_mm": num(self.unseen_lag_shift * 1e3),
            "unseen_lag_shift_vector_mm": [num(v * 1e3) for v in self.unseen_lag_vector],
        }
