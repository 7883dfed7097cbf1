"""The fit-quality figure: residuals against time, and the part of the sphere the motion covered.

Left: the radial residuals ``|p_i − c| − R`` (mm) against the sample index, with the time
blocks of the jackknife (:mod:`exodesign.cor.covariance`) shaded alternately and a moving
mean, so that slow, time-correlated errors (soft tissue, drift) show as waves rather than as
noise. Right: the unit directions of the points from the fitted centre on an equal-area polar
map about their mean direction, coloured by time: the covered cap, its gaps, and the path.
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from exodesign.cor.result import CorFit
from exodesign.exceptions import VisualisationError
from exodesign.typing import FloatArray
from exodesign.viz.palette import COR, POINTS, unit


def _moving_mean(x: FloatArray, width: int) -> FloatArray:
    width = max(1, min(width, x.size))
    kernel = np.ones(width) / width
    return np.convolve(x, kernel, mode="same")


def cap_map(points: FloatArray, centre: FloatArray) -> tuple[FloatArray, FloatArray, float]:
    """Equal-area polar coordinates (x, y) of the point directions about their mean direction.

    Returns ``x``, ``y`` (n,) with ``√(x² + y²) = 2 sin(α / 2)`` for the angle ``α`` from the
    mean direction, and the largest ``α`` in degrees (the cap's half-angle).
    """
    d = points - centre
    u = d / np.linalg.norm(d, axis=1)[:, None]
    axis = u.mean(axis=0)
    axis /= np.linalg.norm(axis)
    helper = np.eye(3)[int(np.argmin(np.abs(axis)))]
    e1 = np.cross(axis, helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(axis, e1)
    alpha = np.arccos(np.clip(u @ axis, -1.0, 1.0))
    az = np.arctan2(u @ e2, u @ e1)
    rho = 2.0 * np.sin(alpha / 2.0)
    return rho * np.cos(az), rho * np.sin(az), float(np.degrees(alpha.max()))


def fit_quality_figure(fit: CorFit, title: str = "") -> Figure:
    """The two-panel fit-quality figure of a fit with all three COR components determined.

    Raises:
        VisualisationError: the fit leaves part of the COR undetermined (no centre to map the
            points about), or has no quality record.
    """
    if not fit.fully_observable or fit.quality is None:
        raise VisualisationError("the fit-quality figure needs a fit that determines all "
                                 "three COR components")
    q = fit.quality
    fig = Figure(figsize=(10.0, 4.2))
    ax, cap = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1.6, 1.0]})
    r = fit.residuals * 1e3
    i = np.arange(r.size)
    edges = np.linspace(0, r.size, q.n_blocks + 1)
    for b in range(0, q.n_blocks, 2):
        ax.axvspan(edges[b], edges[b + 1], color="0.92", lw=0)
    ax.plot(i, r, ".", ms=2, color=unit(POINTS), alpha=0.5, label="residual")
    ax.plot(i, _moving_mean(r, max(int(q.correlation_time), 5)), color=unit(COR), lw=1.5,
            label=f"moving mean ({max(int(q.correlation_time), 5)} samples)")
    ax.axhline(0.0, color="0.3", lw=0.8)
    ax.set_xlabel("sample")
    ax.set_ylabel("radial residual (mm)")
    word, _ = q.verdict()
    ax.set_title(f"{word}: lag-1 {q.lag1:.2f}, {q.effective_samples:.0f} effective samples, "
                 f"{q.n_blocks} blocks", fontsize=10)
    ax.legend(loc="upper right", fontsize=8)
    x, y, half = cap_map(fit.points, fit.centre)
    sc = cap.scatter(x, y, c=i, s=3, cmap="viridis")
    cap.set_aspect("equal")
    lim = max(float(np.abs(np.concatenate([x, y])).max()) * 1.1, 1e-3)
    cap.set_xlim(-lim, lim)
    cap.set_ylim(-lim, lim)
    cap.set_title(f"covered cap (half-angle {half:.0f}°), equal-area", fontsize=10)
    cap.set_xticks([])
    cap.set_yticks([])
    fig.colorbar(sc, ax=cap, label="sample")
    sd = np.sqrt(np.diag(fit.covariance)) * 1e3
    fig.suptitle(title or f"COR [{', '.join(f'{v * 1e3:.1f}' for v in fit.centre)}] mm, "
                 f"SD [{', '.join(f'{v:.2f}' for v in sd)}] mm ({fit.method})", fontsize=11)
    fig.tight_layout()
    return fig
