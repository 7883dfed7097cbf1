"""Why the mock-up's ``correlated`` spirals are covered in less than 95 % (issue 20): a diagnosis.

Nothing of the estimator is chosen here; it measures what the block jackknife
(:mod:`exodesign.cor.covariance`) does under time-correlated noise. Two parts:

1. **By the correlation time read.** The tuning draw's first ``min(N, 200)`` ``correlated``
   spirals (:func:`bench_cor_coverage.sources`, tuning set) in thirds by ``τ̂``: its median, the mean
   squared error, the mean trace of the covariance and the coverage of the 95 % ellipsoid; and
   the correlation of log ``τ̂`` with the log squared error and with the log trace.
2. **One design.** A 50° spiral of 2000 samples to the COR (12, −5, 20) mm under the
   ``correlated`` errors, simulator seeds from 50 000 (apart from the coverage benchmark's
   sets), ``N`` noise draws: each block's share of the jackknife's variance ``V_J`` along the
   errors' main direction (over the fits of the most common block count ``K``, 8 here), the
   degrees of freedom ``V_J`` rests on (from the shares, ``1 / Σ share² − 1``, and from its
   spread, ``2 mean² / var``, against Hotelling's ``K − 1``), ``V_J``'s mean over the
   errors' variance; the coverage with Hotelling's factor and with the reported one
   (:func:`~exodesign.cor.covariance.simulated_scale`), the factor 95 % would take, and a
   factor simulated sample by sample for each fit's own design (:func:`simulated_factor`,
   the check of the reported one: 1000 draws of white plus first-order Markov errors matched
   to its ``τ̂`` and lag-1 autocorrelation) and for all of them at their median ``τ̂``.
3. **One design, one drifting sensor.** The same under ``sensor-drift`` (the drift on theta
   alone, over white noise on every channel): the slow error is a small part of each
   residual and most of the centre's error.
4. **The degrees of freedom a design gives.** For the fit's own Jacobian of one trial per
   motion (the §2 COR, simulator seed 50 000, ``correlated`` errors), the degrees of freedom
   of an unbiased block covariance of the centre cut into ``K`` equal time blocks
   (:func:`design_dof`: the leverage-corrected "CR2" block covariance of
   :func:`leverage_corrected`, whose mean is exact under white noise, and Satterthwaite's
   match of its whitened trace to a Wishart's, as in Bell and McCaffrey's small-sample
   correction), against Hotelling's ``K − 1``; for
   ``K = 8`` checked by simulation (2000 white-noise draws of the linearised fit).
5. **Sensor drift: block count alone.** The tuning draw's first ``min(N, 200)``
   ``sensor-drift`` spirals fitted as before (the residuals' block count, Hotelling's
   factor), with the count forced to 8, 12, 16 and 25 under Hotelling's factor and to 8 and
   16 under the simulated one (by replacing :mod:`exodesign.cor.covariance`'s functions for
   the run), and with the blocking analysis (:func:`~exodesign.cor.covariance.lengthen_blocks`)
   at ``z = 1`` and 2.
6. **Both together.** Tuning-set rows fitted as before, with the simulated factor alone, and
   as the fit is (the blocking analysis and the simulated factor).

The fit's own Jacobian and residuals are read by wrapping
:func:`exodesign.cor.engine.jackknife_covariance` for the run (the call that made the reported
covariance: a fit that left a time block out made more than one).

Run: ``python benchmarks/diagnose_correlated.py [--mc N] [--out FILE]`` (N = 300 by default);
results in ``benchmarks/results/correlated_diagnosis.md``.
"""

from __future__ import annotations

import math
import time
from itertools import pairwise
from typing import Any, NamedTuple

import numpy as np
from bench_cor_coverage import CHI2_95_3, sources
from environment import environment_lines
from monte_carlo_cli import main_mc
from scipy.signal import lfilter
from scipy.special import chdtri

import exodesign.cor.covariance as covariance
import exodesign.cor.engine as engine
from exodesign import Device
from exodesign.cor import fit_trial
from exodesign.simulate import simulate_trial
from exodesign.typing import FloatArray

COR_M = np.array([0.012, -0.005, 0.020])
FIRST_SEED = 50_000
N_DRAWS = 1000


class Captured(NamedTuple):
    """What the reported covariance was made from: the Jacobian (n, p) with the centre's
    ``k`` columns first, the residuals and robust weights (n,), and the jackknife."""

    jac: FloatArray
    e: FloatArray
    w: FloatArray
    k: int
    jackknife: covariance.JackknifeCovariance


def fit_captured(trial: Any, device: Device) -> tuple[Any, Captured]:
    """The default fit of ``trial`` and what its reported covariance was made from."""
    seen: list[Captured] = []
    original = engine.jackknife_covariance

    def spy(ev: Any, weights: Any, basis: FloatArray, fixed_radius: bool,
            footprint: Any = None) -> covariance.JackknifeCovariance:
        out = original(ev, weights, basis, fixed_radius, footprint=footprint)
        cols = [ev.jac_full[:, :3] @ basis]
        if not fixed_radius:
            cols.append(ev.jac_full[:, 3:4])
        cols.append(ev.jac_full[:, 4:])
        w = np.ones(ev.e.size) if weights is None else np.asarray(weights, float)
        seen.append(Captured(np.hstack(cols), np.asarray(ev.e, float), w, basis.shape[1], out))
        return out

    engine.jackknife_covariance = spy  # type: ignore[assignment]
    try:
        fit = fit_trial(trial, device)
    finally:
        engine.jackknife_covariance = original  # type: ignore[assignment]
    # A fit that left a time block out made more than one; the reported one is the fit's.
    mine = [c for c in seen if c.jackknife.correlation_time == fit.quality.correlation_time
            and c.jackknife.n_blocks == fit.quality.n_blocks]
    return fit, mine[-1]


def simulated_factor(c: Captured, tau: float, lag1: float, seed: int = 0) -> float:
    """The factor on the bias-corrected ``V_J`` that makes the χ² ellipsoid hold 95 % for this
    design under white plus first-order Markov errors of integrated correlation time ``tau``
    (samples) and lag-1 autocorrelation ``lag1`` (the Markov share ``a`` and its ``r`` from
    ``ρ₁ = a r``, ``τ = 1 + 2 a r / (1 − r)``)."""
    rng = np.random.default_rng(seed)
    J, w, k, K = c.jac, c.w, c.k, c.jackknife.n_blocks
    n = J.shape[0]
    eps = rng.standard_normal((n, N_DRAWS))
    if tau > 1.0 and lag1 > 0.0:
        r = 1.0 - 2.0 * lag1 / (tau - 1.0)
        if not 0.0 < r < 1.0:
            r = (tau - 1.0) / (tau + 1.0)
        a = min(lag1 / r, 1.0)
        slow = lfilter([math.sqrt(1 - r * r)], [1.0, -r], rng.standard_normal((n, N_DRAWS)),
                       axis=0)
        eps = math.sqrt(1 - a) * eps + math.sqrt(a) * slow
    Jw = J * w[:, None]
    H = Jw.T @ J
    edges = covariance.block_edges(n, K)
    Hk = np.stack([Jw[lo:hi].T @ J[lo:hi] for lo, hi in pairwise(edges)])
    Hb = H - Hk
    A = np.linalg.pinv(0.5 * (Hb + Hb.transpose(0, 2, 1)), rcond=1e-12, hermitian=True)
    delta = np.linalg.pinv(H, rcond=1e-12, hermitian=True) @ (Jw.T @ eps)
    res = eps - J @ delta
    D = np.stack([A[j, :k] @ (Jw[lo:hi].T @ res[lo:hi])
                  for j, (lo, hi) in enumerate(pairwise(edges))])
    D -= D.mean(axis=0)
    V = (K - 1) / K * np.einsum("kim,kjm->mij", D, D) * covariance.block_bias_factor(n, K, tau)
    d = delta[:k].T
    q = np.einsum("mi,mi->m", d, np.linalg.solve(V, d[:, :, None])[:, :, 0])
    return float(np.quantile(q, 0.95) / chdtri(k, 0.05))


class LeverageCorrected(NamedTuple):
    """The CR2 block correction of a design: ``X = √w J`` (n, p), the blocks' ``edges``, their
    information ``Hb`` (K, p, p), ``Hs = H^{-1/2}`` and ``T_b = H^{-1/2} (I − M_b)^{-1/2}
    H^{-1/2}`` (K, p, p) with ``M_b = H^{-1/2} H_b H^{-1/2}``."""

    X: FloatArray
    edges: Any
    Hb: FloatArray
    Hs: FloatArray
    T: FloatArray


def leverage_corrected(J: FloatArray, w: FloatArray, n_blocks: int) -> LeverageCorrected:
    """:class:`LeverageCorrected` of ``J`` and weights ``w`` on ``n_blocks`` equal time blocks."""
    X = J * np.sqrt(w)[:, None]
    edges = covariance.block_edges(J.shape[0], n_blocks)
    Hb = np.stack([X[lo:hi].T @ X[lo:hi] for lo, hi in pairwise(edges)])
    vals, vecs = np.linalg.eigh(X.T @ X)
    Hs = (vecs / np.sqrt(vals)) @ vecs.T
    mv, mV = np.linalg.eigh(Hs @ Hb @ Hs)
    f = 1.0 / np.sqrt(np.clip(1.0 - mv, 1e-9, None))
    return LeverageCorrected(X, edges, Hb, Hs, Hs @ np.einsum("bij,bj,blj->bil", mV, f, mV) @ Hs)


def design_dof(J: FloatArray, w: FloatArray, k: int, n_blocks: int) -> float:
    """Degrees of freedom of an unbiased block covariance of the first ``k`` parameters.

    The blocks' scores ``G_b`` are corrected for their leverage, ``d_b = T_b G_b``
    (:func:`leverage_corrected`; "CR2": ``Σ d_b d_bᵀ`` has mean ``H⁻¹`` under unit white noise,
    where the jackknife's ``(H − H_b)⁻¹ G_b`` is biased up), and the whitened trace
    ``Q = tr(Σ⁻¹ Σ_b d_b d_bᵀ)`` over the first ``k`` coordinates (``Σ`` their part of
    ``H⁻¹``) is matched to a Wishart's: ``ν = 2 E[Q]² / (k var Q)``, ``E`` and ``var`` exact for
    Gaussian white noise through the residual maker (what Bell and McCaffrey's correction
    does for one coefficient)."""
    c = leverage_corrected(J, w, n_blocks)
    sv, sV = np.linalg.eigh((c.Hs @ c.Hs)[:k, :k])
    F = np.einsum("ij,bjl->bil", (sV / np.sqrt(sv)) @ sV.T, c.T[:, :k, :])   # Σ^{-1/2} T_b
    FH = F @ c.Hb
    own = np.einsum("bij,blj->bil", FH, F)            # cov(y_b) before the residual maker
    U = FH @ c.Hs                                     # cross terms: cov(y_b, y_c) −= U_b U_cᵀ
    flat = U.reshape(-1, U.shape[-1])
    mean = float(np.einsum("bii->", own)) - float(np.sum(flat * flat))
    cross = np.einsum("bij,blj->bil", U, U)
    var = 2.0 * (float(np.sum(own * own)) - 2.0 * float(np.einsum("bij,bji->", own, cross))
                 + float(np.sum((flat.T @ flat) ** 2)))
    return 2.0 * mean * mean / (k * var)


def simulated_dof(J: FloatArray, w: FloatArray, k: int, n_blocks: int, seed: int = 0) -> float:
    """:func:`design_dof` by simulation: ``2 mean² / (k var)`` of ``Q`` over 2000 draws."""
    rng = np.random.default_rng(seed)
    c = leverage_corrected(J, w, n_blocks)
    Hinv = c.Hs @ c.Hs
    Sinv = np.linalg.inv(Hinv[:k, :k])
    eps = rng.standard_normal((J.shape[0], 2000))
    res = eps - c.X @ (Hinv @ (c.X.T @ eps))
    G = np.add.reduceat(c.X[:, :, None] * res[:, None, :], c.edges[:-1], axis=0)  # (K, p, m)
    d = np.einsum("bij,bjm->bim", c.T[:, :k, :], G)
    q = np.einsum("bim,ij,bjm->m", d, Sinv, d)
    return float(2.0 * q.mean() ** 2 / (k * q.var()))


MOTIONS: tuple[tuple[str, dict[str, Any]], ...] = (
    ("spiral, 5 turns (the default)", {"protocol": "spiral", "half_angle_deg": 50.0}),
    ("spiral, 20 turns", {"protocol": "spiral", "half_angle_deg": 50.0, "turns": 20.0}),
    ("spiral out and back", {"protocol": "spiral-return", "half_angle_deg": 50.0}),
    ("paper circles", {"protocol": "paper-circle"}),
)
DOF_BLOCKS = (8, 16, 25, 50, 100)


def degrees_of_freedom(device: Device) -> list[str]:
    """Part 4's lines."""
    lines = ["## 4. The degrees of freedom a design gives", "",
             "One trial per motion to the COR (12, −5, 20) mm, 2000 samples, `correlated` "
             "errors, simulator seed 50000; the fit's own Jacobian. Degrees of freedom of an "
             "unbiased (CR2) block covariance of the centre on K equal time blocks "
             "(`design_dof`), Hotelling's K − 1 in brackets; for K = 8, the same by simulation "
             "of white noise through the linearised fit.", "",
             "| motion | " + " | ".join(f"K = {K}" for K in DOF_BLOCKS)
             + " | K = 8, simulated |", "|---|" + "---|" * (len(DOF_BLOCKS) + 1)]
    for name, motion in MOTIONS:
        trial = simulate_trial(device, "right", COR_M, errors="correlated", seed=FIRST_SEED,
                               n_samples=2000, **motion)
        _, c = fit_captured(trial, device)
        cells = [f"{design_dof(c.jac, c.w, c.k, K):.1f} ({K - 1})" for K in DOF_BLOCKS]
        lines.append(f"| {name} | " + " | ".join(cells)
                     + f" | {simulated_dof(c.jac, c.w, c.k, 8):.1f} |")
    return [*lines, ""]


def measured(trials: Any, mc: int, device: Device, patches: dict[str, Any] | None = None
             ) -> str:
    """Median K, coverage, error/SD scale, a right covariance's scale (Hotelling's, on the
    fits' blocks) and the median SD over the white-noise SD of ``mc`` default fits, with the
    attributes ``patches`` of :mod:`exodesign.cor.covariance` replaced for the run (cells)."""
    patches = patches or {}
    saved = {name: getattr(covariance, name) for name in patches}
    for name, value in patches.items():
        setattr(covariance, name, value)
    try:
        q, blocks, ratio = [], [], []
        for _ in range(mc):
            trial, truth = next(trials)
            fit = fit_trial(trial, device)
            if fit.quality.verdict()[0] == "unusable":
                continue
            e = fit.centre - truth
            q.append(float(e @ np.linalg.solve(fit.covariance, e)))
            blocks.append(fit.quality.n_blocks)
            ratio.append(math.sqrt(float(np.trace(fit.covariance))
                                   / float(np.trace(fit.covariance_fisher))))
    finally:
        for name, value in saved.items():
            setattr(covariance, name, value)
    qa = np.asarray(q)
    right = math.sqrt(float(np.mean([covariance.right_mean_statistic(3, K)
                                     for K in blocks])) / 3)
    return (f"{np.median(blocks):.0f} | {100 * float(np.mean(qa <= CHI2_95_3)):.1f} % | "
            f"{math.sqrt(float(qa.mean()) / 3):.2f} | {right:.2f} | {np.median(ratio):.2f}")


HEADER = ("median K | coverage | error/SD scale | a right covariance's scale (Hotelling's) | "
          "median SD / white-noise SD |")


def unlengthened(influence: FloatArray, n_blocks: int, n_centre: int, z: float = 0.0) -> int:
    """:func:`~exodesign.cor.covariance.lengthen_blocks` left out: the residuals' count."""
    return n_blocks


def with_blocking_at(z: float) -> Any:
    """:func:`~exodesign.cor.covariance.lengthen_blocks` at the level ``z``."""
    lengthen = covariance.lengthen_blocks
    return lambda influence, n_blocks, n_centre, z_=z: lengthen(influence, n_blocks,
                                                                n_centre, z_)


def before(original: Any) -> Any:
    """:func:`~exodesign.cor.covariance.block_jackknife` as it was: the residuals' block
    count and Hotelling's factor for the reported covariance too."""
    def jackknife(jac: FloatArray, e: FloatArray, weights: Any, n_centre: int,
                  n_blocks: int | None = None, footprint: Any = None,
                  simulate: bool = False) -> Any:
        return original(jac, e, weights, n_centre, n_blocks, footprint, simulate=False)
    return jackknife


def block_count_alone(device: Device, mc: int) -> list[str]:
    """Part 5's lines."""
    make = {label: m for label, m, _ in sources(device, "tuning")}[
        "mock-up `sensor-drift`, spiral"]
    original = covariance.block_jackknife

    def forced(K: int) -> Any:
        return lambda n, tau, n_centre=3: K

    variants: list[tuple[str, dict[str, Any]]] = [
        ("before (the residuals' count, Hotelling's factor)",
         {"block_jackknife": before(original)})]
    variants += [(f"forced to {K}, Hotelling's factor",
                  {"block_jackknife": before(original), "choose_blocks": forced(K)})
                 for K in (8, 12, 16, 25)]
    variants += [(f"forced to {K}, the simulated factor",
                  {"choose_blocks": forced(K), "lengthen_blocks": unlengthened})
                 for K in (8, 16)]
    variants += [(f"blocking analysis, z = {z:g}, the simulated factor",
                  {"lengthen_blocks": with_blocking_at(z)}) for z in (1.0, 2.0)]
    lines = ["## 5. Sensor drift: block count alone", "",
             f"The first {mc} spirals of the tuning set's `sensor-drift` row; z = "
             f"{covariance.BLOCKING_Z:g} is the fit's.", "",
             "| block count | " + HEADER, "|---|---|---|---|---|---|"]
    for name, patches in variants:
        lines.append(f"| {name} | {measured(make(), mc, device, patches)} |")
    return [*lines, ""]


COMBINED_ROWS = ("mock-up `noise`, spiral", "mock-up `correlated`, spiral",
                 "mock-up `sensor-drift`, spiral", "mock-up `field`, spiral",
                 "independent: white, Lissajous ±40°",
                 "independent: AR(1) 0.3°/0.3 mm, τ 0.5 s, Lissajous")


def both_together(device: Device, mc: int) -> list[str]:
    """Part 6's lines."""
    made = {label: m for label, m, _ in sources(device, "tuning")}
    original = covariance.block_jackknife
    variants: tuple[tuple[str, dict[str, Any]], ...] = (
        ("before: the residuals' blocks, Hotelling's factor",
         {"block_jackknife": before(original)}),
        ("the simulated factor alone", {"lengthen_blocks": unlengthened}),
        ("as the fit is: the blocking analysis and the simulated factor", {}))
    lines = ["## 6. The simulated factor and the blocking analysis together", "",
             f"The first {mc} trials of tuning-set rows of `bench_cor_coverage`: the estimator "
             "as it was, with the simulated factor (`covariance.simulated_scale`) alone, and as "
             "it is.", "",
             "| trials | covariance | " + HEADER, "|---|---|---|---|---|---|---|"]
    for label in COMBINED_ROWS:
        for name, patches in variants:
            lines.append(f"| {label} | {name} | {measured(made[label](), mc, device, patches)} |")
    return [*lines, ""]


def by_correlation_time(device: Device, mc: int) -> list[str]:
    """Part 1's lines."""
    make = {label: m for label, m, _ in sources(device, "tuning")}["mock-up `correlated`, spiral"]
    trials = make()
    err2, trace, tau, q = [], [], [], []
    for _ in range(mc):
        trial, truth = next(trials)
        fit = fit_trial(trial, device)
        e = fit.centre - truth
        err2.append(float(e @ e) * 1e6)
        trace.append(float(np.trace(fit.covariance)) * 1e6)
        tau.append(fit.quality.correlation_time)
        q.append(float(e @ np.linalg.solve(fit.covariance, e)))
    e2, tr, t, qa = map(np.asarray, (err2, trace, tau, q))
    cut = np.quantile(t, [1 / 3, 2 / 3])
    lines = ["## 1. By the correlation time read (tuning draw)", "",
             f"The first {mc} spirals of the tuning set's `correlated` row.", "",
             "| third by τ̂ | median τ̂, samples | mean squared error mm² | mean trace of the "
             "covariance mm² | coverage |", "|---|---|---|---|---|"]
    for name, sel in (("shortest", t <= cut[0]), ("middle", (t > cut[0]) & (t <= cut[1])),
                      ("longest", t > cut[1])):
        lines.append(f"| {name} | {np.median(t[sel]):.0f} | {e2[sel].mean():.2f} | "
                     f"{tr[sel].mean():.2f} | {100 * np.mean(qa[sel] <= CHI2_95_3):.1f} % |")
    lt = np.log(t)
    lines += ["", f"Correlation of log τ̂ with the log squared error "
              f"{np.corrcoef(lt, np.log(e2))[0, 1]:.2f}, with the log trace of the covariance "
              f"{np.corrcoef(lt, np.log(tr))[0, 1]:.2f}.", ""]
    return lines


def one_design(device: Device, mc: int, heading: str, errors_model: str) -> list[str]:
    """Part 2's (or 3's) lines under ``heading``, for the error preset ``errors_model``."""
    errors, caps = [], []
    for s in range(mc):
        trial = simulate_trial(device, "right", COR_M, protocol="spiral", errors=errors_model,
                               seed=FIRST_SEED + s, n_samples=2000, half_angle_deg=50.0)
        fit, cap = fit_captured(trial, device)
        errors.append(fit.centre - COR_M)
        caps.append(cap)
    E = np.asarray(errors)
    lam, U = np.linalg.eigh(np.cov(E.T))
    u, var = U[:, -1], float(lam[-1])
    counts = np.array([c.jackknife.n_blocks for c in caps])
    K = int(np.bincount(counts).argmax())                  # the most common block count
    alike = [c for c in caps if c.jackknife.n_blocks == K]
    d = np.array([c.jackknife.block_centres @ u for c in alike])         # (m, K), mean-removed
    v = (K - 1) / K * np.sum(d**2, axis=1) * np.array([
        covariance.block_bias_factor(c.jackknife.n_samples, K, c.jackknife.correlation_time)
        for c in alike])
    share = np.mean(d**2, axis=0)
    share /= share.sum()
    scale = np.array([c.jackknife.scale for c in caps])
    hotelling = np.array([covariance.hotelling_scale(3, c.jackknife.n_blocks - 1) for c in caps])
    V = np.array([c.jackknife.centre / c.jackknife.scale for c in caps])  # bias-corrected V_J
    q0 = np.einsum("mi,mi->m", E, np.linalg.solve(V, E[:, :, None])[:, :, 0])
    tau = np.array([c.jackknife.correlation_time for c in caps])
    lag1 = np.array([c.jackknife.lag1 for c in caps])
    own = np.array([simulated_factor(c, c.jackknife.correlation_time, c.jackknife.lag1)
                    for c in caps])
    one = np.array([simulated_factor(c, float(np.median(tau)), float(np.median(lag1)))
                    for c in caps])
    need = float(np.quantile(q0, 0.95)) / CHI2_95_3

    def cover(factor: FloatArray | float) -> str:
        return f"{100 * float(np.mean(q0 / factor <= CHI2_95_3)):.1f} %"

    shares = " / ".join(f"{100 * x:.0f}" for x in share)
    return [heading, "",
            f"{mc} noise draws of one 50° spiral to the COR (12, −5, 20) mm, 2000 samples, "
            f"`{errors_model}` errors (simulator seeds "
            f"{FIRST_SEED} on); the shares from the {len(alike)} fits of {K} blocks.", "",
            "| quantity | value |", "|---|---|",
            f"| blocks' shares of V_J along the errors' main direction, in time order | "
            f"{shares} % |",
            f"| degrees of freedom of V_J: from the shares / from its spread / Hotelling's | "
            f"{1 / np.sum(share**2) - 1:.1f} / {2 * v.mean()**2 / v.var():.1f} / {K - 1} |",
            f"| V_J's mean over the errors' variance, main direction | {v.mean() / var:.2f} |",
            f"| V_J times Hotelling's factor: the factor (median), coverage | "
            f"{np.median(hotelling):.2f}, {cover(hotelling)} |",
            f"| V_J times the reported factor (simulated for the design): median, coverage | "
            f"{np.median(scale):.2f}, {cover(scale)} |",
            f"| the factor that would hold 95 % | {need:.2f} |",
            f"| simulated for each fit's design at its τ̂: median factor, coverage | "
            f"{np.median(own):.2f}, {cover(own)} |",
            f"| simulated at the median τ̂ ({np.median(tau):.0f} samples) for all: median "
            f"factor, coverage | {np.median(one):.2f}, {cover(one)} |",
            "| τ̂ of the same noise process: 10 / 25 / 50 / 75 / 90 % quantiles, samples | "
            + " / ".join(f"{x:.0f}" for x in np.quantile(tau, [0.1, 0.25, 0.5, 0.75, 0.9]))
            + " |", ""]


def run(mc: int) -> str:
    device = Device.default()
    t0 = time.perf_counter()
    lines = [f"# The `correlated` row's misses, diagnosed ({mc} trials per part)", "",
             "`benchmarks/diagnose_correlated.py`: nothing is chosen here.", "",
             *by_correlation_time(device, min(mc, 200)),
             *one_design(device, mc, "## 2. One design", "correlated"),
             *one_design(device, mc, "## 3. One design, one drifting sensor", "sensor-drift"),
             *degrees_of_freedom(device), *block_count_alone(device, min(mc, 200)),
             *both_together(device, min(mc, 200)),
             f"Run time {time.perf_counter() - t0:.0f} s.", "", *environment_lines()]
    return "\n".join(lines) + "\n"


def main() -> None:
    main_mc(__doc__, run, 300, "correlated_diagnosis.md")


if __name__ == "__main__":
    main()
