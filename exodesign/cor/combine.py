r"""Repeated trials: one COR from several fits, with a test that they agree.

A single trial's uncertainty rests on its own residuals; a second trial is the independent
check. :func:`combine` takes fits of the same arm at the same setting (same frame).

**Agreeing trials** (fixed effect): the inverse-covariance weighted mean

    ĉ = (Σ W_i)⁻¹ Σ W_i c_i,    W_i = C_i⁻¹,    C = (Σ W_i)⁻¹,

with the consistency statistic ``Q = Σ (c_i − ĉ)ᵀ W_i (c_i − ĉ)`` (χ² with ``ν = 3 (m − 1)``
degrees of freedom when the covariances are right). The trials agree when ``Q`` is below its
95 % quantile. Here ``C_i`` is the part of a fit's covariance a repeat averages down; the
systematic terms (below) the trials share by value, not by shift: each motion turns the same
stated tolerance or the same shoulder migration into a shift ``g_ik`` of its own. ``Q`` is
therefore the generalised-least-squares residual ``cᵀ P c`` of the stacked CORs ``c`` (3m),
``P = V⁻¹ − V⁻¹X (XᵀV⁻¹X)⁻¹XᵀV⁻¹``, ``X = 1_m ⊗ I₃``, with ``V = diag(C_i) + Σ_k G_k G_kᵀ``
and ``G_k`` the term's shifts stacked: what a term shifts alike cancels (``P X = 0``), what it
shifts differently counts; without such terms ``Q`` is the weighted scatter above. Counting
only each trial's own part, as before, the test fired on that difference: on the `field`
repeats of ``benchmarks/results/combine_coverage.md`` it finds 8.0 % of the triples and 6.0 %
of the pairs to disagree, where it found 13.5 and 7.0 % (the same table at commit 42c9d85,
with blocks of four correlation times). The rest is the cuff's slip, a random walk of the
contact radius whose effect on the COR a trial's block jackknife under-reads on a one-way
spiral (without the slip 0.5 %, out and back 4.0 %; docs/cor.md).

**Disagreeing trials** (``Q`` above it): something moved between them that no single trial's
covariance holds (the cuff put on again, soft tissue, the arm held differently). Either the
combination is refused (``on_disagreement="refuse"``: each trial's COR and ``Q`` named) or, by
default, the between-trial spread enters the covariance as a random effect: each trial's COR is
``μ + b_i + ε_i`` with ``b_i ~ N(0, T)``. ``T`` is estimated by the method of moments in two
parts: an isotropic part ``τ̂² I`` (``ν`` degrees of freedom for one parameter; the
DerSimonian–Laird estimate, ``E Q = ν + τ² tr P``)

    τ̂² = max(0, (Q − ν) / tr P)    (= (Q − ν) / (tr S − tr(S⁻¹ Σ W_i²)), S = Σ W_i, without
                                      systematic terms),

and whatever the sample covariance of the trials' CORs holds beyond it in some direction,
``T = τ̂² I + [cov(c_i) − mean(C_i) − D − τ̂² I]₊`` (``[·]₊`` the positive semidefinite part;
``D = Σ_k Σ_i (g_ik − ḡ_k)(g_ik − ḡ_k)ᵀ / (m − 1)``, what the systematic terms' differing
shifts add to it): a spread along one direction is not averaged away over three. The trials
are re-weighted with ``W_i* = (C_i + T)⁻¹``. ``T`` rests on ``ν`` degrees of freedom only (3
for two trials), so the covariance is scaled like a Hotelling T²: by ``3 F₃,ν(0.95) /
χ²₃(0.95)`` (3.56 for two trials, 1.83 for three). Two trials 20 mm apart come back with SDs
of several millimetres, each trial's COR inside the 95 % ellipsoid.

Coverage of the true mean COR by the 95 % ellipsoid, measured by Monte Carlo
(``benchmarks/bench_combine_coverage.py``, 1000 repetitions per cell; trial SDs 0.5–1.5 mm): no
spread 95.3–95.9 %; a between-trial SD of 10 mm, isotropic → 96.1 % (two trials), 97.3 %
(three); mostly along one axis → 90.7 % and 93.4 %. A spread about twice the trials' own SDs is
the hard case: the test often cannot see it with two trials and the trials are then taken as
agreeing (76.5 % coverage; 90.2 % with three trials, 95.9 % with five). A third trial is the
remedy.

What a repeat cannot average down is left out of ``C_i`` above and added back whole: the
systematic part of each fit (``CorFit.systematic``: a stated sensor zero or timing tolerance,
the same device in every trial; the shoulder's migration, the same person) is one value for
every trial, which moves each trial's centre by its own ``g_ik`` per SD. With ``A_i = C W_i``
(the weights used) the combined shift per SD is ``g_k = Σ A_i g_ik`` and ``C + Σ g_k g_kᵀ`` is
reported: the covariance of this estimator (not the GLS mean of the stacked CORs, which the
test's ``P`` would give; the weights stay those of the parts a repeat averages down). The GLS
mean, tried on 40 `field` triples (a prototype, in no results file), reported SDs 9 % smaller
for the same errors (mean ``eᵀC⁻¹e`` 4.4 against 2.3): it leans on each trial's shifts being
exactly the first-order ones, which a shoulder's migration is only roughly.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from scipy import stats

from exodesign.cor.quality import DOUBTFUL_SD, UNUSABLE_SD, repeat_gain, repeat_would_narrow
from exodesign.cor.result import CorFit
from exodesign.exceptions import FitError
from exodesign.typing import FloatArray

LEVEL = 0.95
"""Level of the consistency test and of the small-sample scale."""

Disagreement = Literal["widen", "refuse"]


@dataclass(frozen=True)
class Consistency:
    """The test that repeated trials agree, and what was done when they did not (SI).

    Attributes:
        chi2: ``Q``, the generalised-least-squares scatter of the trials' CORs about their
            common mean, the shared terms' differing shifts counted (module docstring).
        dof: its degrees of freedom ``3 (m − 1)``.
        p_value: ``P(χ²_dof ≥ Q)``.
        consistent: ``Q`` below its :data:`LEVEL` quantile.
        between: ``T``, the between-trial covariance (3, 3), m² (0 when consistent).
        scale: the small-sample factor on the random-effects covariance (1 when consistent).
        trial_centres: (m, 3) each trial's COR, m.
    """

    chi2: float
    dof: int
    p_value: float
    consistent: bool
    between: FloatArray
    scale: float
    trial_centres: FloatArray

    def describe_trials(self) -> str:
        """``trial 1 COR [10.0, 0.1, 5.0] mm, trial 2 COR [30.0, 0.0, 5.1] mm``."""
        return ", ".join(f"trial {j + 1} COR [" + ", ".join(f"{v * 1e3:.1f}" for v in c)
                         + "] mm" for j, c in enumerate(self.trial_centres))

    def to_json(self) -> dict[str, Any]:
        """The ``consistency`` object of ``fit --repeat --json`` (mm)."""
        return {
            "chi2": round(self.chi2, 6), "dof": self.dof,
            "p_value": float(f"{self.p_value:.6g}"), "level": LEVEL,
            "consistent": self.consistent,
            "model": "fixed effect" if self.consistent else "random effects",
            "between_trial_sd_mm": [round(float(v) * 1e3, 6) for v in
                                    np.sqrt(np.clip(np.diag(self.between), 0.0, None))],
            "between_trial_cov_mm2": [[round(float(v) * 1e6, 6) for v in r]
                                      for r in self.between],
            "small_sample_scale": round(self.scale, 6),
            "trial_cor_mm": [[round(float(v) * 1e3, 6) for v in c] for c in self.trial_centres],
        }


def _check(fits: Sequence[CorFit]) -> None:
    if len(fits) < 2:
        raise FitError(f"combining needs at least two fits, got {len(fits)}")
    for j, f in enumerate(fits):
        if not f.fully_observable or not np.all(np.isfinite(f.covariance)):
            raise FitError(f"fit {j + 1} does not determine all three COR components: it "
                           f"cannot be combined")


def _pool(covs: Sequence[FloatArray], centres: FloatArray
          ) -> tuple[FloatArray, FloatArray, list[FloatArray], list[FloatArray]]:
    """Inverse-covariance pooling: ``(centre, covariance, weights W_i, A_i = C W_i)``."""
    infos = [np.asarray(np.linalg.pinv(c, hermitian=True), dtype=float) for c in covs]
    cov = np.asarray(np.linalg.pinv(sum(infos, np.zeros((3, 3))), hermitian=True), dtype=float)
    weights = [np.asarray(cov @ w) for w in infos]
    centre = np.asarray(sum((a @ c for a, c in zip(weights, centres, strict=True)),
                            np.zeros(3)), dtype=float)
    return centre, cov, infos, weights


def shared_shifts(fits: Sequence[CorFit]) -> dict[str, FloatArray]:
    """Each systematic term's shifts stacked over the fits, name → ``(3 m,)`` m per stated SD.

    A term a fit lacks shifts it by nothing. The trials share the term's value (one device,
    one shoulder) but not its shift: each motion turns the same tolerance or migration into a
    shift of its own.
    """
    names = sorted({name for f in fits for name in f.systematic})
    return {name: np.concatenate([np.asarray(f.systematic.get(name, np.zeros(3)), dtype=float)
                                  for f in fits]) for name in names}


def _residual_projector(covs: Sequence[FloatArray], shared: Sequence[FloatArray]
                        ) -> FloatArray:
    """``P = V⁻¹ − V⁻¹X (XᵀV⁻¹X)⁻¹ XᵀV⁻¹`` (3m, 3m) of the stacked CORs' covariance ``V``."""
    m = len(covs)
    v = np.zeros((3 * m, 3 * m))
    for j, c in enumerate(covs):
        v[3 * j:3 * j + 3, 3 * j:3 * j + 3] = c
    for g in shared:
        v += np.outer(g, g)
    vi = np.linalg.pinv(0.5 * (v + v.T), hermitian=True)
    x = np.tile(np.eye(3), (m, 1))
    vx = vi @ x
    return np.asarray(vi - vx @ np.linalg.pinv(x.T @ vx, hermitian=True) @ vx.T)


def between_trial_variance(covs: Sequence[FloatArray], centres: FloatArray,
                           shared: Sequence[FloatArray] = ()) -> tuple[float, float]:
    """``(Q, τ̂²)``: the consistency statistic and the isotropic DerSimonian–Laird spread, m².

    Args:
        covs: each trial's covariance (3, 3), m² (the part a repeat averages down).
        centres: (m, 3) each trial's COR, m.
        shared: the systematic terms' stacked shifts (:func:`shared_shifts`); what they shift
            alike cancels, what they shift differently counts.
    """
    p = _residual_projector(covs, shared)
    c = np.asarray(centres, dtype=float).reshape(-1)
    q = float(c @ p @ c)
    dof = 3 * (len(covs) - 1)
    denom = float(np.trace(p))
    return q, max(0.0, (q - dof) / denom) if denom > 0 else 0.0


def between_trial_covariance(covs: Sequence[FloatArray], centres: FloatArray,
                             shared: Sequence[FloatArray] = ()) -> FloatArray:
    """``T = τ̂² I + [cov(c_i) − mean(C_i) − D − τ̂² I]₊`` (3, 3), m² (module docstring)."""
    _, tau2 = between_trial_variance(covs, centres, shared)
    m = len(covs)
    differ = np.zeros((3, 3))
    for g in shared:
        d = g.reshape(m, 3) - g.reshape(m, 3).mean(axis=0)
        differ += d.T @ d / (m - 1)
    excess = (np.cov(np.asarray(centres).T, ddof=1) - np.mean(covs, axis=0) - differ
              - tau2 * np.eye(3))
    w, u = np.linalg.eigh(0.5 * (excess + excess.T))
    return np.asarray(tau2 * np.eye(3) + (u * np.clip(w, 0.0, None)) @ u.T)


def small_sample_scale(dof: int) -> float:
    """``3 F₃,dof(LEVEL) / χ²₃(LEVEL)``: the covariance scale for a spread on ``dof`` dof."""
    return float(3.0 * stats.f.ppf(LEVEL, 3, dof) / stats.chi2.ppf(LEVEL, 3))


def combine(fits: Sequence[CorFit], *, on_disagreement: Disagreement = "widen"
            ) -> tuple[CorFit, Consistency]:
    """One COR from fits of repeated trials (same arm, same setting, same frame), and the test.

    The fits cannot say which arm or setting they were measured at: the caller makes sure they
    are the same (``exodesign fit --repeat`` checks both, and that no file is counted twice).

    Args:
        fits: two or more fits.
        on_disagreement: ``widen`` (default): trials that disagree are combined with the
            between-trial spread in the covariance (random effects); ``refuse``: an error.

    Returns:
        ``(fit, consistency)``: a :class:`CorFit` with method ``combined`` (``n_points`` summed,
        radius the weighted mean, residuals and points concatenated; its ``warnings`` carry
        each trial's and the test's), and the :class:`Consistency` test.

    Raises:
        FitError: fewer than two fits, a fit with an undetermined component, or (``refuse``)
            trials that disagree: the message names each trial's COR and the χ².
    """
    if on_disagreement not in ("widen", "refuse"):
        raise FitError(f"on_disagreement must be 'widen' or 'refuse', got {on_disagreement!r}")
    _check(fits)
    covs = [_random_part(f) for f in fits]
    by_name = shared_shifts(fits)
    shared = list(by_name.values())
    centres = np.stack([np.asarray(f.centre, dtype=float) for f in fits])
    q, _ = between_trial_variance(covs, centres, shared)
    dof = 3 * (len(fits) - 1)
    p_value = float(stats.chi2.sf(q, dof))
    consistent = q <= float(stats.chi2.ppf(LEVEL, dof))
    notes = [f"trial {j + 1}: {w}" for j, f in enumerate(fits) for w in f.warnings]
    scale = 1.0
    between = np.zeros((3, 3))
    if consistent:
        centre, cov, _, weights = _pool(covs, centres)
    else:
        between = between_trial_covariance(covs, centres, shared)
        test = Consistency(q, dof, p_value, False, between, 1.0, centres)
        if on_disagreement == "refuse":
            raise FitError(f"the {len(fits)} trials disagree by more than their uncertainty "
                           f"allows (chi-squared {q:.1f} on {dof} degrees of freedom, p = "
                           f"{p_value:.2g}): {test.describe_trials()}; check the setting and "
                           f"the cuff between trials")
        scale = small_sample_scale(dof)
        centre, cov, _, weights = _pool([c + between for c in covs], centres)
        cov = cov * scale
        sd_text = ", ".join(f"{a} {v * 1e3:.2f}" for a, v in
                            zip("xyz", np.sqrt(np.clip(np.diag(between), 0.0, None)),
                                strict=True))
        notes.append(f"the {len(fits)} trials disagree by more than their uncertainty allows "
                     f"(chi-squared {q:.1f} on {dof} degrees of freedom): "
                     f"{test.describe_trials()}; the covariance holds the spread between "
                     f"them (between-trial SD {sd_text} mm, scaled by {scale:.2f} for {dof} "
                     f"degrees of freedom); check the setting and the cuff between trials")
    systematic = {name: sum((a @ gi for a, gi in zip(weights, g.reshape(len(fits), 3),
                                                     strict=True)), np.zeros(3))
                  for name, g in by_name.items()}
    for g in systematic.values():
        cov = cov + np.outer(g, g)
    radii = np.array([f.radius for f in fits])
    sds = np.array([f.radius_sd for f in fits])
    if np.all(np.isfinite(sds) & (sds > 0)):
        w = 1.0 / sds**2
        radius, radius_sd = float(np.sum(w * radii) / np.sum(w)), float(1 / math.sqrt(np.sum(w)))
    else:  # a radius without an SD: no weights to speak of
        radius, radius_sd = float(np.mean(radii)), math.nan
    first = fits[0]
    fit = dataclasses.replace(
        first, centre=centre, radius=radius, covariance=0.5 * (cov + cov.T),
        residuals=np.concatenate([f.residuals for f in fits]),
        points=np.vstack([f.points for f in fits]),
        n_points=int(sum(f.n_points for f in fits)), method="combined",
        warnings=tuple(notes), radius_sd=radius_sd,
        calibration={}, calibration_sd={}, calibration_dropped={},
        information=sum((f.information for f in fits), np.zeros_like(first.information))
        if all(f.information.shape == first.information.shape for f in fits)
        else first.information,
        noise_scale=math.nan, n_iter=0, observable=np.ones(3, dtype=bool),
        observable_basis=np.eye(3), covariance_fisher=None, quality=None,
        gauge_centre=centre.copy(), is_trial=all(f.is_trial for f in fits),
        converged=all(f.converged for f in fits), systematic=systematic)
    return fit, Consistency(q, dof, p_value, bool(consistent), between, scale, centres)


def combine_fits(fits: Sequence[CorFit], *, on_disagreement: Disagreement = "widen"
                 ) -> CorFit:
    """The combined fit of :func:`combine` (without the test)."""
    return combine(fits, on_disagreement=on_disagreement)[0]


def combined_verdict(fit: CorFit, consistency: Consistency, trial_verdicts: Sequence[str]
                     ) -> tuple[str, str]:
    """``(verdict, reason)`` of a combined fit, by the thresholds of :mod:`~.quality`.

    ``unusable`` when a combined SD exceeds :data:`~.quality.UNUSABLE_SD`; ``doubtful`` when
    the trials disagree, a trial was ``unusable``, or the combined SD of the part more trials
    average down (without what they share: the shoulder migration's, stated tolerances')
    exceeds :data:`~.quality.DOUBTFUL_SD` and one more trial would narrow the largest SD by
    :data:`~.quality.REPEAT_GAIN` (:func:`~.quality.repeat_gain` of as many trials as
    ``trial_verdicts``);
    ``good`` otherwise. A ``doubtful`` trial does not make the combination doubtful: a second
    trial that agrees with it is the check its verdict asked for.
    """
    max_sd = float(np.sqrt(np.max(np.diag(fit.covariance))))
    if max_sd > UNUSABLE_SD:
        return "unusable", (f"SD {max_sd * 1e3:.1f} mm exceeds {UNUSABLE_SD * 1e3:.0f} mm: too "
                            f"uncertain to adjust on")
    repeatable = float(np.sqrt(max(float(np.max(np.diag(_random_part(fit)))), 0.0)))
    migration = any(name.startswith("migration") for name in fit.systematic)
    why = []
    if not consistency.consistent:
        why.append(f"the trials disagree (chi-squared {consistency.chi2:.1f} on "
                   f"{consistency.dof} degrees of freedom)")
    more = repeat_gain(max_sd, repeatable, len(trial_verdicts))
    if repeat_would_narrow(max_sd, repeatable, len(trial_verdicts)):
        why.append(f"SD up to {repeatable * 1e3:.1f} mm"
                   + (" in the part more trials average down" if repeatable < max_sd else ""))
    bad = [f"trial {j + 1} {v}" for j, v in enumerate(trial_verdicts) if v == "unusable"]
    if bad:
        why.append(", ".join(bad))
    if why:
        return "doubtful", "; ".join(why)
    if max_sd > DOUBTFUL_SD:
        return "good", (f"the trials agree; SD up to {max_sd * 1e3:.1f} mm, which one more trial "
                        f"would narrow by {more * 1e3:.1f} mm at most"
                        + (" (the shoulder's migration, which the trials share, is part of it)"
                           if migration else ""))
    return "good", "the trials agree and the combined COR is well determined"


def _random_part(fit: CorFit) -> FloatArray:
    """The part (3, 3), m², of a fit's covariance that a repeated trial averages down."""
    shared = sum((np.outer(g, g) for g in fit.systematic.values()), np.zeros((3, 3)))
    return np.asarray(fit.covariance - shared)
