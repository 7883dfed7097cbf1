"""The covariance the fit stands behind: valid for time-correlated residuals.

A trial's samples are a time series. Soft tissue, joint play and a slowly slipping cuff make
neighbouring residuals alike (lag-1 autocorrelation 0.8–0.9 in the ``field`` error model), so
the white-noise (Fisher) covariance ``s² H⁻¹`` counts every sample as new information and is
10–50× too small. The reported covariance (``docs/cor.md``) is one long-run estimate, a block
jackknife with a data-driven block length, scaled for its degrees of freedom:

1. **Block length from the data.** The residuals' integrated autocorrelation time ``τ``
   (samples, :func:`correlation_time`) sets the block length ``b = BLOCK_TIMES · τ``
   (:data:`BLOCK_TIMES`), and the trial is cut into ``K = n / b`` contiguous blocks, clipped
   to [:data:`MIN_BLOCKS`, :data:`MAX_BLOCKS`]. For the reported covariance the count is then
   halved while the blocks' sums of the centre's influence stay correlated from one block to
   the next (:func:`lengthen_blocks`, a blocking analysis): a slow error that is a small part
   of every residual but most of the centre's error (one drifting sensor) does not show in
   the residuals' ``τ``.
2. **Block jackknife.** ``Δ_k`` is how far the estimate moves when block ``k`` is left out,
   to first order ``Δ_k = (H − H_k)⁻¹ G_k`` with ``H = Σ w_i ∇e_i ∇e_iᵀ`` (Gauss–Newton
   Hessian), ``H_k`` its part from block ``k`` and ``G_k`` the block's score. Then
   ``V_J = (K−1)/K Σ_k (Δ_k − Δ̄)(Δ_k − Δ̄)ᵀ``. It assumes nothing about the correlation within
   a block, and it grows with every error the model does not describe in so far as it differs
   from one part of the motion to another (model discrepancy: soft tissue, leftover
   migration). Using ``H − H_k`` rather than ``H`` accounts for the leverage of each block.
   Blocks of finite length miss the correlation across their ends: to first order the
   estimate is low by ``τ / (2 b)`` for exponentially decaying correlations (the batch-means
   bias, ``2 Σ_k k ρ_k / (b Σ_k ρ_k)``), so ``V_J`` is divided by ``1 − (τ − 1) / (2 b)``
   (:func:`block_bias_factor`; ``τ − 1``: white noise has no bias term).
3. **Few blocks, wider ellipsoid.** ``eᵀ V_J⁻¹ e`` is not ``χ²(k)`` on few blocks. Hotelling's
   ``T²(k, K − 1)`` would be, were the blocks alike; on a spiral they are not (the rim informs
   the centre most, each block some directions more than others: an unbiased block covariance
   rests on about 3 degrees of freedom on 8 blocks, 20 on 100), and the jackknife's leverage
   makes ``V_J`` too large where the blocks are unequal. So the factor is simulated for the
   fit's own design (:func:`simulated_scale`): the 95 % quantile of ``eᵀ V_J⁻¹ e`` under white
   plus first-order Markov errors matched to the residuals' ``τ`` and lag-1
   autocorrelation, over ``χ²₀.₉₅(k)``. The reported centre covariance is that factor times
   ``V_J``, so that the χ² ellipsoid ``eᵀ C⁻¹ e ≤ 7.815`` (``k = 3``) holds 95 %. The fit's
   own checks (term selection, the discrepancy test) keep the residuals' block count and
   Hotelling's factor ``T²₀.₉₅ / χ²₀.₉₅``.

Under white noise the blocks could be a few samples long, ``K`` is :data:`MAX_BLOCKS` and
``C`` is the Fisher covariance to within the jackknife's own scatter and a few per cent.
Nothing else is stacked on it: an earlier floor at ``τ`` times the Fisher covariance
(Loewner maximum) double-counted the few blocks' uncertainty and made clean fits' SDs
1.3–1.5× too wide (issue 20).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from itertools import pairwise
from typing import NamedTuple

import numpy as np
from scipy.special import chdtri, fdtri

from exodesign.cor.problem import Evaluation
from exodesign.typing import FloatArray, IntArray

MIN_BLOCKS = 8
"""Fewest time blocks: fewer make the Hotelling factor explode (K = 8, k = 3 gives 2.9; K = 6,
5.6). A trial whose residuals stay correlated over more than an eighth of it is short against
its errors whatever the estimator, and its verdict says so (few effective samples)."""
MAX_BLOCKS = 100
"""Most time blocks: the Hotelling factor is then 1.04 (k = 3) and the jackknife's scatter
small; more blocks cost time and buy nothing a white-noise fit could use."""
BLOCK_TIMES = 6.0
"""Block length in correlation times: the blocks' first-order bias ``τ / (2 b)`` is then at most
1/12 before it is corrected (:func:`block_bias_factor`), so the correction stays small when
``τ`` is read short. Chosen on the tuning seeds among 3, 4, 5, 6 and 8 with Hotelling's factor,
and kept when re-measured with the simulated one
(``benchmarks/results/block_times_tuning.md``): under time-correlated noise 4 (the earlier
value) covers 94.0 % on the mock-up's ``correlated`` spirals and 91.0 % on independent AR(1)
trials, and 89.6 / 82.1 % in the third of the fits whose ``τ`` was read shortest; 6 covers 96.0
/ 92.0 % (94.0 / 86.6 %) at scale 0.85 / 0.95 (a right covariance's 0.83 / 0.84 on those
designs), for SDs 4 / 20 % wider; 8 covers 96.5 / 90.0 % at scale 0.79 / 0.93. 6 brings the
short-``τ̂`` third closest to 95 % before the scale falls further. White noise (100 blocks) and
the moving shoulder (8) do not reach the choice."""
COVERAGE = 0.95
"""The probability the reported ellipsoid is scaled for."""
BLOCKING_Z = 1.0
"""One-sided level (z) of the blocking analysis's lag-1 test (:func:`lengthen_blocks`): the
blocks are lengthened while their sums of the centre's influence stay correlated beyond
``BLOCKING_Z / √(k K)``. Chosen on the tuning seeds between 1 and 2, on the ``sensor-drift``
spirals (``benchmarks/results/correlated_diagnosis.md`` §5: with the simulated factor 91.0 %
covered at scale 1.01 against 89.0 % at 1.07); a low level, because a false alarm only halves
the blocks (under white noise 100 → 50)."""
SIMULATED_DRAWS = 1000
"""Draws of the working error model behind :func:`simulated_scale` (its 95 % quantile then
has a relative SE of about 3 %); the draws are seeded, so a fit is deterministic."""
PIVOT_PROBABILITIES = np.linspace(0.01, 0.99, 99)
"""Where :attr:`JackknifeCovariance.pivot_quantiles` reads the simulated reference."""
_RHO_STOP = 0.05


class JackknifeCovariance(NamedTuple):
    """The reported covariance of a fit and what it rests on.

    Attributes:
        centre: covariance (3, 3) of the centre in the frame, m², zero along unobservable
            directions (the block jackknife, Hotelling-scaled; module docstring).
        parameters: the unscaled block-jackknife covariance (p, p) of the solver's parameters
            ``[z, R, κ]`` (centre along the observable basis, radius unless fixed,
            calibration), SI.
        fisher: the white-noise covariance ``s² H⁻¹`` (p, p) of the same parameters, SI.
        scale: the Hotelling factor ``T²₀.₉₅(k, K−1) / χ²₀.₉₅(k)`` applied (≥ 1).
        n_blocks: number of time blocks ``K``.
        correlation_time: integrated autocorrelation time ``τ`` of the residuals, samples.
        lag1: lag-1 autocorrelation of the residuals.
        block_centres: how far each block moves the centre (K, 3), m (``Δ_k − Δ̄``, centre
            part, in the frame; mean-removed, as the jackknife uses them).
        n_samples: number of samples ``n``.
        block_scores: each block's centre shift against the spread its own information
            predicts (K,): ``Δ_kᵀ W_k⁻¹ Δ_k`` over the centre coordinates, ``W_k`` the centre
            part of ``(H − H_k)⁻¹ H_k (H − H_k)⁻¹`` (the shift's covariance under unit white
            noise); blocks of very different leverage (a spiral's first turns against its
            rim) become comparable (:func:`outlying_block`).
        pivot_quantiles: the 1st…99th percentiles (:data:`PIVOT_PROBABILITIES`) of ``eᵀ C⁻¹
            e`` for a right covariance of this design under the working error model
            (:func:`simulated_scale`): the reference a calibration check reads the fit against
            (``None``: Hotelling's factor, not simulated).
    """

    centre: FloatArray
    parameters: FloatArray
    fisher: FloatArray
    scale: float
    n_blocks: int
    correlation_time: float
    lag1: float
    block_centres: FloatArray
    n_samples: int
    block_scores: FloatArray | None = None
    pivot_quantiles: FloatArray | None = None

    @property
    def effective_samples(self) -> float:
        """``n / τ``: how many independent samples the trial is worth."""
        return self.n_samples / self.correlation_time


def autocorrelation(x: FloatArray, max_lag: int) -> FloatArray:
    """Sample autocorrelation ``ρ_0 … ρ_max_lag`` of a series (FFT, O(n log n))."""
    y = np.asarray(x, dtype=float) - float(np.mean(x))
    n = y.size
    size = 1 << math.ceil(math.log2(max(2 * n, 2)))
    f = np.fft.rfft(y, size)
    acov = np.fft.irfft(f * np.conj(f), size)[: max_lag + 1]
    return acov / acov[0] if acov[0] > 0 else np.zeros(max_lag + 1)


def windowed_autocorrelation(x: FloatArray) -> tuple[FloatArray, int]:
    """The autocorrelation ``ρ_0 … ρ_{n/2}`` of a series and the lag ``L`` its window stops at.

    ``L`` is the first lag where ``ρ`` falls below 0.05 (an initial-positive-sequence window):
    slow errors such as soft tissue count in full over ``ρ_0 … ρ_{L−1}``, and noise beyond
    them does not.
    """
    n = int(np.asarray(x).size)
    rho = autocorrelation(x, max(1, n // 2))
    below = np.nonzero(rho[1:] < _RHO_STOP)[0]
    return rho, int(below[0]) + 1 if below.size else rho.size


def correlation_time(x: FloatArray) -> tuple[float, float]:
    """Integrated autocorrelation time ``1 + 2 Σ ρ_l`` (samples, ≥ 1) and the lag-1 ``ρ_1``.

    The sum runs over :func:`windowed_autocorrelation`'s window.
    """
    if int(np.asarray(x).size) < 3:
        return 1.0, 0.0
    rho, stop = windowed_autocorrelation(x)
    tau = 1.0 + 2.0 * float(np.sum(rho[1:stop]))
    return max(tau, 1.0), float(rho[1])


def choose_blocks(n: int, tau: float, n_centre: int = 3) -> int:
    """Number of contiguous time blocks for ``n`` samples with correlation time ``tau``.

    As many as fit at ``BLOCK_TIMES · tau`` samples each, clipped to
    [:data:`MIN_BLOCKS`, :data:`MAX_BLOCKS`] and to ``n / 2`` (blocks of two samples at
    least), and never fewer than ``n_centre + 1`` (so that the centre's covariance can have
    full rank).
    """
    k = int(n // max(BLOCK_TIMES * tau, 1.0))
    k = min(max(k, MIN_BLOCKS), MAX_BLOCKS, n // 2)
    return max(k, n_centre + 1)


MAX_BIAS_CORRECTION = 2.0
"""Largest factor :func:`block_bias_factor` applies (blocks of one correlation time)."""


def block_bias_factor(n: int, n_blocks: int, tau: float) -> float:
    """``1 / (1 − (τ − 1) / (2 b))``, ``b = n / K``: the blocks' first-order bias correction.

    At most :data:`MAX_BIAS_CORRECTION`; 1 for uncorrelated residuals (``τ = 1``: the bias
    term of white noise is zero, and ``τ`` estimated a little above 1 is noise).
    """
    b = n / max(n_blocks, 1)
    excess = max(tau - 1.0, 0.0)
    return min(1.0 / max(1.0 - excess / (2.0 * b), 1e-12), MAX_BIAS_CORRECTION)


def lengthen_blocks(influence: FloatArray, n_blocks: int, n_centre: int,
                    z: float = BLOCKING_Z) -> int:
    """Fewer, longer blocks while the blocks' sums of the centre's influence are correlated.

    ``influence`` (n, k) is each sample's first-order contribution to the centre
    (``(H⁻¹ ∇e_i w_i e_i)`` over the centre coordinates). Starting from ``n_blocks``, the
    count is halved (down to :data:`MIN_BLOCKS`) while the whitened lag-1 autocorrelation
    ``tr(C₀⁻¹ C₁) / k`` of the block sums exceeds ``z / √(k K)``: a blocking analysis (after
    Flyvbjerg and Petersen) on the series whose sum the covariance is of. It sees a slow
    error that is a small part of every residual but most of the centre's error (one
    drifting sensor), which the residuals' correlation time does not.
    """
    psi = np.asarray(influence, dtype=float)
    n, k = psi.shape
    floor = max(MIN_BLOCKS, n_centre + 1)
    K = n_blocks
    while K > floor:
        S = np.add.reduceat(psi, block_edges(n, K)[:-1], axis=0)
        S -= S.mean(axis=0)
        lag = S[:-1].T @ S[1:]
        r = float(np.trace(np.linalg.pinv(S.T @ S, hermitian=True) @ (0.5 * (lag + lag.T))))
        if r / k <= z / math.sqrt(k * K):
            break
        K = max(K // 2, floor)
    return K


def working_model(tau: float, lag1: float) -> tuple[float, float]:
    """``(a, r)``: white plus first-order Markov errors matching ``τ`` and ``ρ₁``.

    The errors' autocorrelation is ``a r^l`` (``l ≥ 1``), so ``ρ₁ = a r`` and ``τ = 1 +
    2 a r / (1 − r)``; ``(0, 0)`` (white) when the residuals show no positive correlation.
    """
    if tau <= 1.0 or lag1 <= 0.0:
        return 0.0, 0.0
    r = 1.0 - 2.0 * lag1 / (tau - 1.0)
    if not 0.0 < r < 1.0:
        r = (tau - 1.0) / (tau + 1.0)
    return min(lag1 / r, 1.0), r


def markov_recursion(X: FloatArray, r: float) -> FloatArray:
    """``f_i = r f_{i−1} + X_i`` along the first axis (``f_{−1} = 0``), ``0 ≤ r < 1``.

    In closed form over chunks short enough that ``r^{−i}`` stays far from overflow (the
    cumulative sum is dominated by its latest terms, so it loses no precision).
    """
    X = np.asarray(X, dtype=float)
    if r <= 0.0:
        return X.copy()
    step = max(1, int(300.0 / -math.log(r)))
    out = np.empty_like(X)
    carry = np.zeros(X.shape[1:])
    for lo in range(0, X.shape[0], step):
        hi = min(lo + step, X.shape[0])
        i = np.arange(hi - lo, dtype=float)
        part = np.cumsum(X[lo:hi] * (r ** -i)[:, None], axis=0)
        out[lo:hi] = (r**i)[:, None] * part + (r ** (i + 1))[:, None] * carry
        carry = out[hi - 1]
    return out


_NORMALS: list[FloatArray] = [np.empty(0)]


def seeded_normals(shape: tuple[int, ...]) -> FloatArray:
    """The first ``prod(shape)`` values of ``numpy.random.default_rng(0)``'s standard normals.

    The same array as ``default_rng(0).standard_normal(shape)`` (a generator's normals come
    one after another whatever the shape asked for), from a read-only stream kept for the
    process and lengthened when a larger shape is asked for: drawing them took half of
    :func:`simulated_scale`'s time on a white-noise fit. Its size is that of the largest
    request (100 blocks × 20 parameters × 1000 draws: 16 MB).
    """
    size = math.prod(shape)
    if _NORMALS[0].size < size:
        stream = np.random.default_rng(0).standard_normal(size)
        stream.flags.writeable = False
        _NORMALS[0] = stream
    return _NORMALS[0][:size].reshape(shape)


def _stacked_root(M: FloatArray) -> FloatArray:
    """``R`` (K, p, p) with ``R_k R_kᵀ = M_k`` for each symmetric PSD ``M_k`` of ``M`` (K, p, p)."""
    vals, vecs = np.linalg.eigh(M)
    return vecs * np.sqrt(np.clip(vals, 0.0, None))[:, None, :]


def block_score_draws(Jw: FloatArray, edges: IntArray, a: float, r: float,
                      draws: int) -> FloatArray:
    """Draws (K, p, draws) of the blocks' scores ``Jw_kᵀ ε_k`` under :func:`working_model`.

    The white part is drawn block by block. The Markov part ``m_i = r m_{i−1} + √(1 − r²) u_i``
    is carried from block to block by its state: block ``k``'s score is ``β_k m₀ + w_k`` and
    its end state ``r^L m₀ + η_k``, ``m₀`` the state before it, where ``(w_k, η_k)`` is the
    block's own innovations' part, independent of every other block's, with covariance
    ``(1 − r²) Σ_j (g_j, r^{L−j})(g_j, r^{L−j})ᵀ`` (``g`` the block's backward recursion,
    ``β_k = r g_1``). Exact for the model, in ``O(n p² + K p² draws)``: the scores' joint
    ``Kp × Kp`` covariance is never formed (``tests/test_cor_covariance.py`` checks the draws
    against it). Seeded: the white part's
    normals are :func:`seeded_normals`, the Markov part's ``default_rng(1)``'s.
    """
    K, p = edges.size - 1, Jw.shape[1]
    z = seeded_normals((K, p, draws))
    white = np.stack([Jw[lo:hi].T @ Jw[lo:hi] for lo, hi in pairwise(edges)])
    g = np.einsum("kij,kjm->kim", _stacked_root(white), z)
    if a <= 0.0:
        return g
    g *= math.sqrt(1.0 - a)
    c2 = 1.0 - r * r
    joint = np.empty((K, p + 1, p + 1))
    beta = np.empty((K, p))
    carry = np.empty(K)
    for k, (lo, hi) in enumerate(pairwise(edges)):
        back = markov_recursion(Jw[lo:hi][::-1], r)[::-1]          # g_j = x_j + r g_{j+1}
        decay = r ** np.arange(hi - lo - 1, -1, -1, dtype=float)   # r^{L−j}
        ext = np.hstack([back, decay[:, None]])
        joint[k] = c2 * ext.T @ ext
        beta[k] = r * back[0]
        carry[k] = r ** (hi - lo)
    rng = np.random.default_rng(1)
    innov = np.einsum("kij,kjm->kim", _stacked_root(joint),
                      rng.standard_normal((K, p + 1, draws)))
    state = rng.standard_normal(draws)                              # stationary start
    scale = math.sqrt(a)
    for k in range(K):
        g[k] += scale * (beta[k][:, None] * state + innov[k, :p])
        state = carry[k] * state + innov[k, p]
    return g


def simulated_scale(Jw: FloatArray, Hk: FloatArray, k: int, edges: IntArray, A: FloatArray,
                    bias: float, tau: float, lag1: float,
                    draws: int = SIMULATED_DRAWS) -> tuple[float, FloatArray]:
    """The factor on ``V_J`` that makes the χ² ellipsoid hold :data:`COVERAGE` for this design.

    ``eᵀ V_J⁻¹ e`` for the fit's own Jacobian, weights and blocks is simulated under errors
    of the residuals' correlation (:func:`working_model`, through
    :func:`block_score_draws`), and its quantile over ``χ²_q(k)`` is returned. It stands
    in for Hotelling's factor, which assumes blocks of equal information: on a spiral the
    rim's blocks carry most of it, and a block covariance of the centre on 8 blocks rests on
    about 3 degrees of freedom, while the jackknife's leverage makes ``V_J`` about 1.7× too
    large there (``benchmarks/results/correlated_diagnosis.md`` §2, §4). Seeded: the same
    fit gives the same factor. Also returns the percentiles of ``eᵀ C⁻¹ e`` (the statistic
    over the factor) under the same model (:attr:`JackknifeCovariance.pivot_quantiles`).
    ``Jw`` (n, p) is the weighted Jacobian, ``Hk`` (K, p, p) the blocks' Hessian parts and
    ``A`` (K, p, p) the inverses of the Hessian without each block, as
    :func:`block_jackknife` has them.
    """
    K = edges.size - 1
    a, r = working_model(tau, lag1)
    g = block_score_draws(Jw, edges, a, r, draws)
    H = Hk.sum(axis=0)
    delta = np.linalg.pinv(0.5 * (H + H.T), rcond=1e-12, hermitian=True) @ g.sum(axis=0)
    G = g - np.einsum("kij,jm->kim", Hk, delta)
    D = np.einsum("kij,kjm->kim", A[:, :k, :], G)
    D -= D.mean(axis=0)
    V = (K - 1) / K * np.einsum("kim,kjm->mij", D, D) * bias
    d = delta[:k].T
    q = np.einsum("mi,mi->m", d, _solve_each(V, d))
    factor = float(np.quantile(q, COVERAGE) / chdtri(k, 1.0 - COVERAGE))
    return factor, np.quantile(q, PIVOT_PROBABILITIES) / factor


def _solve_each(V: FloatArray, d: FloatArray) -> FloatArray:
    """``V_m⁻¹ d_m`` for each draw (pseudo-inverse: a draw's few blocks may leave V singular)."""
    return np.einsum("mij,mj->mi", np.linalg.pinv(V, hermitian=True), d)


def block_edges(n: int, n_blocks: int) -> IntArray:
    """Edges (K + 1,) of ``n_blocks`` contiguous, nearly equal blocks of ``n`` samples."""
    return np.linspace(0, n, n_blocks + 1).round().astype(np.int64)


def hotelling_scale(k: int, dof: int, coverage: float = COVERAGE) -> float:
    """``T²_q(k, ν) / χ²_q(k)``: the factor that makes a χ² ellipsoid hold ``coverage``.

    ``T²_q(k, ν) = ν k / (ν − k + 1) · F_q(k, ν − k + 1)``; infinite when ``ν < k``.
    """
    if k <= 0:
        return 1.0
    if dof < k:
        return math.inf
    d2 = dof - k + 1
    t2 = dof * k / d2 * float(fdtri(k, d2, coverage))
    return t2 / float(chdtri(k, 1.0 - coverage))


def right_mean_statistic(k: int, n_blocks: int,
                         pivot_quantiles: Sequence[float] = ()) -> float:
    """Mean of ``eᵀ C⁻¹ e`` when the block jackknife is right and ``C`` is all it reports.

    With a fit's simulated percentiles of ``eᵀ C⁻¹ e`` (``pivot_quantiles``, from
    :func:`simulated_scale`), their mean: the reference of the fit's own design, the mean of
    the statistic's law trimmed to its 0.5–99.5 % range. Without them, Hotelling's: ``eᵀ V_J⁻¹
    e`` is ``T²(k, ν)``, ``ν = K − 1``, of mean ``k ν / (ν − k − 1)``, and ``C`` is ``V_J``
    times :func:`hotelling_scale`. Either way a right covariance on few blocks shows an
    error/SD scale ``√(mean eᵀC⁻¹e / k)`` below 1 (Hotelling's: 0.90 for ``K = 8``, ``k = 3``;
    0.99 for 100 blocks), the price of an ellipsoid scaled to hold 95 % rather than to be
    right on average. Infinite when ``ν ≤ k + 1`` and no percentiles are given.
    """
    if len(pivot_quantiles):
        return float(np.mean(pivot_quantiles))
    nu = n_blocks - 1
    if k <= 0:
        return 0.0
    if nu <= k + 1:
        return math.inf
    return k * nu / (nu - k - 1) / hotelling_scale(k, nu)


def loewner_max(A: FloatArray, B: FloatArray) -> FloatArray:
    """The covariance ``C ⪰ A`` and ``C ⪰ B`` that is ``max`` of the two in ``B``'s metric.

    In coordinates where ``B = I`` and ``A`` is diagonal, ``C`` takes the larger of the two on
    each axis: its ellipsoid holds both. ``B`` must be positive definite; else ``A + B``.
    """
    lam, U = np.linalg.eigh(0.5 * (B + B.T))
    if lam[0] <= 1e-14 * max(float(lam[-1]), np.finfo(float).tiny):
        return A + B
    W = U / np.sqrt(lam)
    mu, Q = np.linalg.eigh(W.T @ (0.5 * (A + A.T)) @ W)
    R = (U * np.sqrt(lam)) @ Q
    C = (R * np.maximum(mu, 1.0)) @ R.T
    return 0.5 * (C + C.T)


def residual_variance(e: FloatArray, n_params: int, weights: FloatArray | None = None) -> float:
    """``s² = Σ w e² / (Σ w − p)``: the variance factor of normalised residuals ``e`` (n,).

    The one owner of ``s²`` (:func:`exodesign.cor.engine.noise_variance` evaluates it at a
    fit's evaluation). ``weights`` are robust weights (``None``: least squares); the degrees
    of freedom are at least 1.
    """
    w = np.ones_like(e) if weights is None else weights
    dof = max(float(np.sum(w)) - n_params, 1.0)
    return float(np.sum(w * e**2) / dof)


def block_jackknife(jac: FloatArray, e: FloatArray, weights: FloatArray | None,
                    n_centre: int, n_blocks: int | None = None,
                    footprint: FloatArray | None = None,
                    simulate: bool = False) -> JackknifeCovariance:
    """The reported covariance of a least-squares fit (module docstring), centre first.

    Args:
        jac: ``∂e/∂x`` (n, p) at the solution, rows in time order; the first ``n_centre``
            columns are the centre's coordinates.
        e: normalised residuals (n,) at the solution.
        weights: robust weights (n,) (``None``: least squares).
        n_centre: number of centre coordinates ``k`` (the Hotelling dimension).
        n_blocks: use this many blocks (default: :func:`choose_blocks`).
        footprint: directions ``Z`` (n, m) taken out of ``e`` before (the part of the
            residuals that considered terms would explain,
            :func:`~exodesign.cor.extended.without_footprint`). What the random errors put
            along them went out too; what that takes from the blocks' spread is added back
            in expectation, from the residuals' autocovariance (:func:`_footprint_spread`).
        simulate: the reported covariance: the block count lowered by
            :func:`lengthen_blocks` (unless ``n_blocks`` is given) and the centre's covariance
            scaled by :func:`simulated_scale` rather than Hotelling's factor. The fit's own
            checks (term selection, the discrepancy test) keep the residuals' block count and
            Hotelling's factor.
    """
    J = np.asarray(jac, dtype=float)
    n, p = J.shape
    w = np.ones(n) if weights is None else np.asarray(weights, dtype=float)
    tau, lag1 = correlation_time(w * e)
    Jw = J * w[:, None]
    scores_t = Jw * e[:, None]
    k = n_centre
    H = Jw.T @ J
    H = 0.5 * (H + H.T)
    if n_blocks is None:
        K = choose_blocks(n, tau, n_centre)
        if simulate and k:
            influence = scores_t @ np.linalg.pinv(H, rcond=1e-14, hermitian=True)[:, :k]
            K = lengthen_blocks(influence, K, n_centre)
    else:
        K = int(n_blocks)
    K = max(2, min(K, n))
    edges = block_edges(n, K)
    G = np.add.reduceat(scores_t, edges[:-1], axis=0)
    # Each block's Hessian part, then every block's pseudo-inverse in one batched call.
    Hk = np.stack([Jw[lo:hi].T @ J[lo:hi] for lo, hi in pairwise(edges)])
    Hb = H - Hk
    A = np.linalg.pinv(0.5 * (Hb + Hb.transpose(0, 2, 1)), rcond=1e-12, hermitian=True)
    D = np.einsum("kij,kj->ki", A, G)
    extra = np.zeros((p, p))
    if footprint is not None and np.size(footprint):
        extra = _footprint_spread(np.asarray(footprint, dtype=float), w * e, Jw, A, edges)
    scores = np.empty(K)
    if k:
        W = (A @ Hk @ A)[:, :k, :k]
        Winv = np.linalg.pinv(0.5 * (W + W.transpose(0, 2, 1)), rcond=1e-12, hermitian=True)
        scores = np.einsum("ki,kij,kj->k", D[:, :k], Winv, D[:, :k])
    D -= D.mean(axis=0)
    bias = block_bias_factor(n, K, tau)
    V = (K - 1) / K * (D.T @ D + extra) * bias
    fisher = residual_variance(e, p, weights) * np.linalg.pinv(H, rcond=1e-14, hermitian=True)
    scale = hotelling_scale(n_centre, K - 1)
    pivot = None
    if simulate and k:
        scale, pivot = simulated_scale(Jw, Hk, k, edges, A, bias, tau, lag1)
    Cc = scale * V[:k, :k] if k else np.zeros((0, 0))
    return JackknifeCovariance(Cc, V, fisher, scale, K, tau, lag1, D[:, :k].copy(), n,
                               scores if k else None, pivot)


def _footprint_spread(Z: FloatArray, we: FloatArray, Jw: FloatArray, A: FloatArray,
                      edges: IntArray) -> FloatArray:
    """What the random errors' part along ``Z`` adds to ``Σ_b D_bᵀ D_b`` in expectation, (p, p).

    The pseudo-values are linear in the residuals, ``D_b = L_b e`` (centred over the blocks;
    ``L_b = A_b Jw_bᵀ`` on block ``b``, ``A`` the blocks' delete-one inverses, ``Jw`` the
    weighted Jacobian), so for random errors ``e`` of autocovariance ``Ω`` the jackknife of the
    whole residuals exceeds that of ``M e`` (``M = I − P``, ``P = Z (ZᵀZ)⁻¹ Zᵀ`` the footprint's
    projection) by ``Σ_b L_b (Ω − M Ω M) L_bᵀ = Σ_b (L_b P Ω L_bᵀ + its transpose − L_b P Ω P
    L_bᵀ)`` in expectation. ``Ω`` is the residuals' autocovariance, read from the residuals
    left ``we`` over :func:`windowed_autocorrelation`'s window, as :func:`correlation_time` reads
    it (taking a few directions out of the residuals hardly changes it, while it empties their
    scores along ``Z``). Its part that would subtract (the
    difference need not be semidefinite under correlated errors) is left out.
    """
    n = we.size
    rho, stop = windowed_autocorrelation(we)
    acov = rho[:stop] * float(np.mean((we - we.mean()) ** 2))
    kernel = np.concatenate([acov[:0:-1], acov])                 # lags −(stop−1) … stop−1
    size = 1 << math.ceil(math.log2(n + kernel.size - 1))
    full = np.fft.irfft(np.fft.rfft(Z, size, axis=0) * np.fft.rfft(kernel, size)[:, None],
                        size, axis=0)
    OZ = full[stop - 1:stop - 1 + n]                               # Ω Z
    ZtZ = Z.T @ Z
    G = np.linalg.pinv(0.5 * (ZtZ + ZtZ.T), rcond=1e-12, hermitian=True)

    def through_blocks(X: FloatArray) -> FloatArray:
        S = np.add.reduceat(Jw[:, :, None] * X[:, None, :], edges[:-1], axis=0)
        F = np.einsum("kij,kjm->kim", A, S)
        return np.asarray(F - F.mean(axis=0))

    FZ, FOZ = through_blocks(Z), through_blocks(OZ)
    ZOZ = Z.T @ OZ
    cross = np.einsum("kim,mn,kjn->ij", FZ, G, FOZ)
    inner = np.einsum("kim,mn,kjn->ij", FZ, G @ (0.5 * (ZOZ + ZOZ.T)) @ G, FZ)
    added = cross + cross.T - inner
    vals, vecs = np.linalg.eigh(0.5 * (added + added.T))
    return np.asarray((vecs * np.clip(vals, 0.0, None)) @ vecs.T)     # it only adds back


def parameter_sd(cov: JackknifeCovariance, row: int) -> float:
    """The reported SD of one solver parameter (row of ``[z, R, κ]``), SI.

    The block-jackknife SD scaled by the Student factor of its ``K − 1`` degrees of freedom
    (:func:`hotelling_scale` with ``k = 1``): the one rule for the radius and every
    calibration term, as the centre's covariance is scaled by Hotelling's.
    """
    return math.sqrt(hotelling_scale(1, cov.n_blocks - 1) * max(float(cov.parameters[row, row]),
                                                                0.0))


class BlockOutlier(NamedTuple):
    """A time block whose COR disagrees with the others' (:func:`outlying_block`).

    Attributes:
        block: the block (0-based, in time order).
        statistic: its F statistic.
        threshold: the F quantile it exceeds (Bonferroni over the blocks).
    """

    block: int
    statistic: float
    threshold: float


OUTLIER_LEVEL = 1e-3
"""Family-wise false-alarm rate of the outlying-block test (over all blocks of a trial)."""


def outlying_block(scores: FloatArray, k: int, level: float = OUTLIER_LEVEL
                   ) -> BlockOutlier | None:
    """The one time block whose COR stands apart from the rest of the trial's, if any.

    ``scores`` (K,) are the blocks' standardised squared centre shifts
    (:attr:`JackknifeCovariance.block_scores`, ``k`` centre coordinates): under the fitted model
    each is ``c χ²(k)`` with a common factor ``c`` (1 for white noise, larger for correlated
    errors). For each block, ``F = score / mean(scores of the blocks not next to it)`` follows
    ``F(k, m k)`` approximately, ``m`` the number of those blocks (the neighbours are left out
    of the reference: a slip across a block boundary spoils both). The most outlying block is
    returned when its ``F`` exceeds the ``1 − level / K`` quantile (Bonferroni) and its score
    exceeds the ``χ²(k)`` quantile of the same level (more than the assumed sensor noise could
    do: nearly exact data, whose blocks differ by less than the noise, are left alone): one
    block in which the cuff slipped, the wearer shifted or a sensor glitched, while the rest of
    the trial agrees. ``None`` when no block stands out, or with fewer than 6 blocks.
    """
    s = np.asarray(scores, dtype=float)
    K = s.size
    if k == 0 or K < 6 or not np.all(np.isfinite(s)):
        return None
    near = s + np.concatenate([[0.0], s[:-1]]) + np.concatenate([s[1:], [0.0]])
    idx = np.arange(K)
    n_ref = K - 1 - (idx > 0).astype(int) - (idx < K - 1).astype(int)
    others = (s.sum() - near) / n_ref
    f = np.divide(s, others, out=np.zeros(K), where=others > 0)
    j = int(np.argmax(f))
    threshold = float(fdtri(k, int(n_ref[j]) * k, 1.0 - level / K))
    if f[j] <= threshold or s[j] <= float(chdtri(k, level / K)):
        return None
    return BlockOutlier(j, float(f[j]), threshold)


def jackknife_covariance(ev: Evaluation, weights: FloatArray | None, basis: FloatArray,
                         fixed_radius: bool, footprint: FloatArray | None = None
                         ) -> JackknifeCovariance:
    """:func:`block_jackknife` of a fit, the centre restricted to ``basis`` (3, k).

    Args:
        ev: the evaluation at the solution (rows in time order).
        weights: robust weights (n,) or ``None``.
        basis: orthonormal observable centre directions (3, k).
        fixed_radius: whether the radius was held fixed (no radius column).
        footprint: directions taken out of ``ev.e`` (:func:`block_jackknife`).
    """
    cols = [ev.jac_full[:, :3] @ basis]
    if not fixed_radius:
        cols.append(ev.jac_full[:, 3:4])
    cols.append(ev.jac_full[:, 4:])
    out = block_jackknife(np.hstack(cols), ev.e, weights, basis.shape[1], footprint=footprint,
                          simulate=True)
    return out._replace(centre=basis @ out.centre @ basis.T,
                        block_centres=out.block_centres @ basis.T)
