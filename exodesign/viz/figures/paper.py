"""Figures a paper would show (matplotlib, Agg backend, no display).

* :func:`error_grid_figure` — the COR error over a grid of preset misalignments, one panel per
  level of the remaining axis (the seed paper's figures 5 and 6).
* :func:`adjustment_space_figure` — the adjustment space of one arm: the range box of the KCF
  origin, the segment CORs of one or more trials, their mean COR and the KCF origin at each
  trial's setting (the paper's figure 8: (a) centred setting, (b) adjusted setting).

Figures are built on ``matplotlib.figure.Figure`` directly (never ``pyplot``), so nothing
opens a window and no global state is touched. Inside SI; the axes are in millimetres.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from matplotlib.figure import Figure
from matplotlib.patches import Polygon
from scipy.spatial import ConvexHull, QhullError

from exodesign.device import Device, Setting, Side
from exodesign.exceptions import VisualisationError
from exodesign.files import write_atomic
from exodesign.typing import FloatArray
from exodesign.viz.boxes import AdjustmentBox, adjustment_box
from exodesign.viz.palette import AFTER, BOX, COR, KCF, POINTS, REDESIGN, unit

_AXES = {"x": 0, "y": 1, "z": 2}
#: Axis titles of the KCF / torso directions (mm at the boundary).
AXIS_LABELS = {"x": "anterior X (mm)", "y": "superior Y (mm)", "z": "lateral Z (mm)"}


def _axis(name: str) -> int:
    if name not in _AXES:
        raise VisualisationError(f"axis must be one of x, y, z, got {name!r}")
    return _AXES[name]


def _array3(a: npt.ArrayLike, what: str) -> FloatArray:
    A = np.asarray(a, dtype=float)
    if A.ndim != 2 or A.shape[1] != 3:
        raise VisualisationError(f"{what} must be an (n, 3) array of metres, got shape {A.shape}")
    return A


# ----------------------------------------------------------------------------- error grid
def error_grid_figure(presets: npt.ArrayLike, estimates: npt.ArrayLike, *,
                      plane: tuple[str, str] = ("x", "z"), level: str | None = "y",
                      title: str | None = None, note: str | None = None) -> Figure:
    """The COR error over a grid of preset misalignments (as the paper's figures 5 and 6).

    Each preset is one square at its position in ``plane``, coloured by the mean error of its
    repetitions and labelled with it (mm); one panel per value of the ``level`` axis.

    Args:
        presets: the true CORs (n, 3) in the KCF, m (repetitions repeat a row).
        estimates: the estimated CORs (n, 3), m, row for row; rows with a non-finite value
            (an unobservable component) are left out, and a footnote says how many.
        plane: the two axes of each panel, ``("x", "z")`` for the 3D grid, ``("x", "y")`` for
            the 2D one.
        level: the axis whose values split the panels; ``None`` for one panel.
        title: the figure title (default: mean, SD and number of measurements).
        note: a second title line (what was simulated or measured, say).

    Raises:
        VisualisationError: malformed arrays or axes, or no finite estimate.
    """
    T = _array3(presets, "presets")
    E = _array3(estimates, "estimates")
    if T.shape != E.shape or not np.all(np.isfinite(T)):
        raise VisualisationError(f"presets {T.shape} and estimates {E.shape} must match, "
                                 f"presets finite")
    i, j = _axis(plane[0]), _axis(plane[1])
    k = None if level is None else _axis(level)
    ok = np.all(np.isfinite(E), axis=1)
    if not ok.any():
        raise VisualisationError("no estimate has a finite COR")
    T, E = T[ok], E[ok]
    err = np.linalg.norm(E - T, axis=1) * 1e3
    key = np.round(T * 1e4).astype(np.int64)          # 0.1 mm bins
    levels = [None] if k is None else sorted(set(key[:, k].tolist()), reverse=True)

    fig = Figure(figsize=(5.2 * len(levels) + 1.2, 5.0), layout="constrained")
    axes = fig.subplots(1, len(levels), sharex=True, sharey=True, squeeze=False)[0]
    vmax = 0.0
    cells = []
    for lv in levels:
        sel = np.ones(len(T), bool) if lv is None or k is None else key[:, k] == lv
        uniq, inv = np.unique(key[sel], axis=0, return_inverse=True)
        inv = inv.reshape(-1)
        mean = np.bincount(inv, weights=err[sel]) / np.bincount(inv)
        cells.append((lv, uniq * 1e-1, mean, int(sel.sum())))   # mm
        vmax = max(vmax, float(mean.max()))
    scatter = None
    digits = 2 if vmax < 1.0 else 1
    for ax, (lv, pos_mm, mean, n) in zip(axes, cells, strict=True):
        scatter = ax.scatter(pos_mm[:, i], pos_mm[:, j], c=mean, cmap="viridis", vmin=0.0,
                             vmax=max(vmax, 1e-9), marker="s", s=260, edgecolors="white",
                             linewidths=0.6)
        for (x, y), m in zip(pos_mm[:, [i, j]], mean, strict=True):
            ax.annotate(f"{m:.{digits}f}", (x, y), ha="center", va="center", fontsize=6.5,
                        color="white" if m < 0.6 * vmax else "black")
        ax.set_xticks(np.unique(pos_mm[:, i]))
        ax.set_yticks(np.unique(pos_mm[:, j]))
        ax.tick_params(labelsize=8)
        ax.set_xlabel(f"preset {AXIS_LABELS[plane[0]]}")
        name = "" if lv is None or level is None else \
            f"{level.upper()} = {lv * 1e-1:g} mm, "
        ax.set_title(f"{name}{len(mean)} presets, {n} measurements", fontsize=10)
        ax.set_aspect("equal", adjustable="box")
        ax.grid(True, color="0.9", zorder=0)
        ax.set_axisbelow(True)
    axes[0].set_ylabel(f"preset {AXIS_LABELS[plane[1]]}")
    assert scatter is not None
    fig.colorbar(scatter, ax=list(axes), label="error (mm)", shrink=0.85)
    head = title or (f"COR error over the preset grid: mean {err.mean():.2f} mm, "
                     f"SD {err.std(ddof=1) if len(err) > 1 else 0.0:.2f} mm, n = {len(err)}")
    fig.suptitle(head if note is None else f"{head}\n{note}")
    dropped = int((~ok).sum())
    if dropped:
        fig.text(0.01, 0.01, f"{dropped} fit(s) without a fully observable COR left out",
                 fontsize=8, color="0.35")
    return fig


# ----------------------------------------------------------------------- adjustment space
@dataclass(frozen=True)
class TrialCors:
    """The segment CORs of one trial, for :func:`adjustment_space_figure`.

    Attributes:
        label: the panel title (``"(a) first trial: centred setting"``).
        cors_kcf: segment CORs (n, 3) in the arm's KCF at ``setting``, m.
        setting: the adjustment setting of the trial (SI; ``None``: centred).
        fitted_kcf: the trial's fitted COR (3,) in the same KCF, m (the whole-trial fit a
            report tabulates), or ``None``. When given it is drawn beside the segments' mean
            (they differ: the mean of plain per-segment sphere fits is not the
            self-calibrated fit) and distances are measured to it.
    """

    label: str
    cors_kcf: FloatArray
    setting: Mapping[str, float] | None = None
    fitted_kcf: FloatArray | None = None


def box_outline(box: AdjustmentBox, origin: FloatArray, plane: tuple[int, int]) -> FloatArray:
    """The outline (m, 2) of a box projected on a plane, mm, relative to ``origin`` (m)."""
    P = (box.corners - origin)[:, list(plane)] * 1e3
    try:
        hull = ConvexHull(P)
    except (QhullError, ValueError):          # a flat box: its extreme points
        order = np.lexsort((P[:, 1], P[:, 0]))
        return P[order[[0, -1]]]
    return P[hull.vertices]


def adjustment_space_figure(device: Device, side: Side, trials: Sequence[TrialCors], *,
                            planes: Sequence[tuple[str, str]] = (("z", "x"),),
                            recommended_setting: Setting | None = None,
                            ranges: Mapping[str, tuple[float, float]] | Any = None,
                            title: str | None = None) -> Figure:
    """The adjustment space of one arm with the segment CORs of trials (as the paper's fig. 8).

    Coordinates are relative to the KCF origin at the centred setting, in the torso's axes:
    the human COR stays put when the device is adjusted and the KCF origin moves inside the
    range box. One column per trial, one row per plane.

    Args:
        device: the device.
        side: the arm.
        trials: the trials to show (segment CORs in the KCF at each trial's setting).
        planes: pairs of axes (horizontal, vertical) to project on.
        recommended_setting: adds the KCF origin there, and an arrow to it from the last
            trial's KCF origin.
        ranges: redesigned ranges ``{axis: (lo, hi)}`` (SI) or a redesign's ``Ranges``: adds
            their box, dashed.
        title: the figure title.

    Raises:
        VisualisationError: no trial, malformed arrays or axes, a trial without finite CORs.
        DeviceError: a setting or range the device rejects.
    """
    if not trials:
        raise VisualisationError("an adjustment-space figure needs at least one trial")
    dims = [(_axis(a), _axis(b)) for a, b in planes]
    centred = device.kcf_origin()[side]
    box = adjustment_box(device, side)
    new_box = adjustment_box(device, side, ranges) if ranges else None
    rec_o = None if recommended_setting is None else device.kcf_pose(recommended_setting)[side]

    data = []
    for trial in trials:
        C = _array3(trial.cors_kcf, f"segment CORs of {trial.label!r}")
        C = C[np.all(np.isfinite(C), axis=1)]
        if not len(C):
            raise VisualisationError(f"trial {trial.label!r} has no finite segment COR")
        pose = device.kcf_pose(trial.setting)[side]
        cors = (C @ pose.rotation.T + pose.translation - centred) * 1e3    # mm
        fitted = None
        if trial.fitted_kcf is not None:
            f = _array3(np.reshape(trial.fitted_kcf, (1, 3)), f"fitted COR of {trial.label!r}")
            if np.all(np.isfinite(f)):
                fitted = (f[0] @ pose.rotation.T + pose.translation - centred) * 1e3
        data.append((trial.label, cors, (pose.translation - centred) * 1e3, cors.mean(axis=0),
                     fitted))
    ro = None if rec_o is None else (rec_o.translation - centred) * 1e3

    fig = Figure(figsize=(4.4 * len(trials) + 0.6, 4.0 * len(planes) + 1.1),
                 layout="constrained")
    grid = fig.subplots(len(planes), len(trials), squeeze=False)
    for r, (pi, pj) in enumerate(dims):
        outline = box_outline(box, centred, (pi, pj))
        new_outline = None if new_box is None else box_outline(new_box, centred, (pi, pj))
        every = [outline] + ([] if new_outline is None else [new_outline])
        every += [np.vstack([d[1], d[2], d[3]] + ([] if d[4] is None else [d[4]]))[:, [pi, pj]]
                  for d in data]
        if ro is not None:
            every.append(ro[None, [pi, pj]])
        allp = np.vstack(every)
        lo, hi = allp.min(axis=0), allp.max(axis=0)
        pad = 0.08 * float(np.max(hi - lo)) + 2.0
        for c, (label, cors, kcf, mean, fitted) in enumerate(data):
            ax = grid[r, c]
            ax.add_patch(Polygon(outline, closed=True, facecolor=(*unit(BOX), 0.12),
                                 edgecolor=unit(BOX), linewidth=1.6, label="adjustment range"))
            if new_outline is not None:
                ax.add_patch(Polygon(new_outline, closed=True, fill=False,
                                     edgecolor=unit(REDESIGN), linewidth=1.4, linestyle="--",
                                     label="redesigned range"))
            ax.scatter(cors[:, pi], cors[:, pj], s=16, color=unit(POINTS), alpha=0.75,
                       linewidths=0, label="segment CORs", zorder=3)
            ax.scatter([mean[pi]], [mean[pj]], marker="^", s=110, color=unit(COR),
                       edgecolors="black", linewidths=0.6, zorder=5,
                       label="mean of the segment CORs")
            if fitted is not None:
                ax.scatter([fitted[pi]], [fitted[pj]], marker="*", s=190, color="white",
                           edgecolors="black", linewidths=0.9, zorder=6,
                           label="fitted COR (whole trial, as in the report)")
            target, what = (mean, "mean COR") if fitted is None else (fitted, "fitted COR")
            ax.scatter([kcf[pi]], [kcf[pj]], marker="P", s=110, color=unit(KCF),
                       edgecolors="black", linewidths=0.6, zorder=5,
                       label="KCF origin at the trial setting")
            extra = ""
            if ro is not None and c == len(data) - 1:
                ax.annotate("", xy=(ro[pi], ro[pj]), xytext=(kcf[pi], kcf[pj]),
                            arrowprops={"arrowstyle": "->", "color": unit(AFTER), "lw": 1.5},
                            zorder=4)
                ax.scatter([ro[pi]], [ro[pj]], marker="D", s=60, color=unit(AFTER),
                           edgecolors="black", linewidths=0.6, zorder=5,
                           label="KCF origin at the recommended setting")
                extra = (f"\nrecommended setting: {np.linalg.norm(target - ro):.1f} mm to the "
                         f"{what}")
            ax.set_xlim(lo[0] - pad, hi[0] + pad)
            ax.set_ylim(lo[1] - pad, hi[1] + pad)
            ax.set_aspect("equal", adjustable="box")
            ax.set_xlabel(AXIS_LABELS["xyz"[pi]])
            ax.set_ylabel(AXIS_LABELS["xyz"[pj]])
            ax.grid(True, color="0.9")
            ax.set_axisbelow(True)
            ax.axhline(0.0, color="0.75", lw=0.6, zorder=0)
            ax.axvline(0.0, color="0.75", lw=0.6, zorder=0)
            if r == 0:
                apart = ("" if fitted is None else
                         f"\nfitted COR {np.linalg.norm(fitted - kcf):.1f} mm from it, "
                         f"{np.linalg.norm(fitted - mean):.1f} mm from the mean")
                ax.set_title(f"{label}\n{len(cors)} segment CORs; mean COR "
                             f"{np.linalg.norm(mean - kcf):.1f} mm from the KCF origin"
                             f"{apart}{extra}", fontsize=9)
    handles, labels = grid[0, -1].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncols=min(len(labels), 3),
               fontsize=8.5, frameon=False)
    head = title or f"Adjustment space, {side} arm (relative to the centred KCF origin)"
    if len(data) > 1:
        head += f"; mean CORs {np.linalg.norm(data[-1][3] - data[0][3]):.1f} mm apart"
    fig.suptitle(head, fontsize=11)
    return fig


def save_figure(fig: Figure, path: str | Path, *, dpi: int = 150) -> Path:
    """Write ``fig`` as a PNG at ``path`` (through a temporary file, then a rename)."""
    # No software version in the metadata: the same figure gives the same bytes everywhere.
    return write_atomic(path, lambda tmp: fig.savefig(tmp, dpi=dpi, format="png",
                                                      metadata={"Software": None}))
